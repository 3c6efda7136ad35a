"""The bilinear lifted model of dkrc-mpc (dkrc_lib.learn.bilinear) and its MPC (BilinearRTI)."""

import numpy as np
import pytest
import torch

from dkrc_lib import artifacts, envs
from dkrc_lib.control import policies
from dkrc_lib.evaluate import rollouts
from dkrc_lib.learn import bilinear
from dkrc_lib.learn.transitions import Transitions


def _bilinear_system(rng, n=4, m=2):
    A = np.eye(n) + 0.1 * rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    N = 0.2 * rng.standard_normal((m, n, n))
    return A, B, N


@pytest.mark.parametrize("m", [1, 2])
def test_a_bilinear_system_is_recovered_exactly_from_its_own_data(m):
    rng = np.random.default_rng(0)
    A, B, N = _bilinear_system(rng, m=m)
    z0, u = rng.standard_normal((200, 4)), rng.uniform(-1, 1, (200, m))
    z1 = z0 @ A.T + u @ B.T + sum(u[:, j:j + 1] * (z0 @ N[j].T) for j in range(m))
    A_fit, B_fit, N_fit = bilinear.fit_bilinear(z0, u, z1)
    for fit, true in ((A_fit, A), (B_fit, B), (N_fit, N)):
        np.testing.assert_allclose(fit, true, atol=1e-10)
    # the linear form cannot represent it, and says so by its residual
    A_lin, B_lin, N_lin = bilinear.fit_bilinear(z0, u, z1, form="linear")
    assert np.all(N_lin == 0)
    assert np.abs(z0 @ A_lin.T + u @ B_lin.T - z1).max() > 1e-2
    # the torch path gives the same numbers, with gradients
    zt = torch.tensor(z0, requires_grad=True)
    At, _, _ = bilinear.fit_bilinear(zt, torch.as_tensor(u), torch.as_tensor(z1))
    At.sum().backward()
    np.testing.assert_allclose(At.detach().numpy(), A, atol=1e-10)
    assert zt.grad is not None
    with pytest.raises(ValueError, match="unknown form 'cubic'"):
        bilinear.fit_bilinear(z0, u, z1, form="cubic")


def _tiny_model(seed=0, **kw):
    kw = {"lift_dim": 4, "hidden": (8,), "steps": 5, "n_transitions": 200, "episode_steps": 20, "pred_steps": 5,
          **kw}
    cfg = bilinear.BilinearConfig(**kw)
    return bilinear.train_bilinear(cfg, seed)


def test_training_is_deterministic_and_the_lift_keeps_the_state():
    a, b = _tiny_model(), _tiny_model()
    np.testing.assert_array_equal(a.A, b.A)
    np.testing.assert_array_equal(a.N, b.N)
    x = envs.state_to_obs(np.array([0.3, -2.0]), np.array([1.0, 4.0]))
    z = a.lift_obs(x)
    assert z.shape == (2, 7)
    np.testing.assert_allclose(a.state_of(z), x, atol=1e-12)  # x is read off z exactly
    np.testing.assert_allclose(a.lift_obs(envs.GOAL_OBS), 0.0, atol=1e-12)  # the goal lifts to the origin
    with torch.no_grad():  # the NumPy lift is the torch lift
        np.testing.assert_allclose(a.lift(torch.as_tensor(x)).numpy(), z, atol=1e-12)
    np.testing.assert_allclose(a.C_z @ z[0], x[0] - envs.GOAL_OBS, atol=1e-12)
    assert a.n_samples == 200 and a.train_seconds > 0
    assert a.history["val_loss"] and a.history["train_loss"]
    # early stopping keeps the lift of the smallest validation loss
    h = a.history
    assert h["kept_step"] == h["val_step"][int(np.argmin(h["val_loss"]))]
    assert "kept_step" not in _tiny_model(early_stopping=False).history
    # and stops once `patience` checks bring no improvement
    impatient = _tiny_model(steps=200, patience=1, lr=0.05)
    checks = impatient.history["val_step"]
    assert checks[-1] <= 199 and (checks[-1] == 199 or checks.index(impatient.history["kept_step"]) == len(checks) - 2)
    with pytest.raises(TypeError, match="early_stopping must be a bool"):
        bilinear.BilinearConfig(early_stopping="yes")


def test_linearisation_is_exact_at_its_point_and_the_rollout_is_the_model():
    model = _tiny_model()
    rng = np.random.default_rng(1)
    z_bar, u_bar = rng.standard_normal((6, model.n)), rng.uniform(-2, 2, (6, 1))
    As, Bs, cs = model.linearise(z_bar, u_bar)
    for k in range(6):
        np.testing.assert_allclose(As[k] @ z_bar[k] + Bs[k] @ u_bar[k] + cs[k], model.step(z_bar[k], u_bar[k]),
                                   atol=1e-12)
    # the fast path gives the rollout and the linearisation along it
    z_fast, *lin_fast = model.linearise_along(z_bar[0], u_bar)
    np.testing.assert_allclose(z_fast, model.rollout(z_bar[0], u_bar[:-1]), atol=1e-12)
    for got, expected in zip(lin_fast, model.linearise(z_fast, u_bar)):
        np.testing.assert_allclose(got, expected, atol=1e-12)
    zs = model.rollout(z_bar[0], u_bar[:3])
    assert zs.shape == (4, model.n)
    np.testing.assert_allclose(zs[1], model.step(z_bar[0], u_bar[0]))


def test_artifact_round_trip_and_mismatch(tmp_path):
    model = _tiny_model()
    model.save(tmp_path / "m")
    back = bilinear.BilinearModel.load(tmp_path / "m", cfg=model.cfg, seed=0)
    np.testing.assert_array_equal(back.N, model.N)
    x = envs.state_to_obs(1.0, 2.0)
    np.testing.assert_array_equal(back.lift_obs(x), model.lift_obs(x))
    with pytest.raises(artifacts.ArtifactError):
        bilinear.BilinearModel.load(tmp_path / "m", cfg=model.cfg.replace(lift_dim=5))
    with pytest.raises(artifacts.ArtifactError):
        bilinear.BilinearModel.load(tmp_path / "m", seed=1)


def test_config_refuses_bad_values():
    with pytest.raises(ValueError, match="unknown form"):
        bilinear.BilinearConfig(form="quadratic")
    with pytest.raises(ValueError, match="pred_steps"):
        bilinear.BilinearConfig(pred_steps=30, episode_steps=20)
    with pytest.raises(ValueError, match="lift_dim"):
        bilinear.BilinearConfig(lift_dim=0)


def test_training_on_another_systems_data():
    # a 2-input system with 5 observations: the same code, other dimensions
    rng = np.random.default_rng(2)
    A, B, _ = _bilinear_system(rng, n=5, m=2)
    u = rng.uniform(-1, 1, (10, 20, 2))
    obs = np.zeros((10, 21, 5))
    obs[:, 0] = rng.standard_normal((10, 5))
    for t in range(20):
        obs[:, t + 1] = obs[:, t] @ A.T + u[:, t] @ B.T
    cfg = bilinear.BilinearConfig(lift_dim=3, hidden=(8,), steps=3, n_transitions=200, pred_steps=5)
    model = bilinear.train_bilinear(cfg, 0, data=Transitions(obs, u), goal=np.zeros(5), scale=np.ones(5))
    assert (model.d, model.n, model.m) == (5, 8, 2)
    with pytest.raises(ValueError, match="must fit the observations"):
        bilinear.train_bilinear(cfg, 0, data=Transitions(obs, u))


def test_bilinear_mpc_keeps_the_torque_within_its_limit_and_plans_in_the_lifted_space():
    model = _tiny_model()
    policy = policies.BilinearRTI(model, horizon=10)
    assert policy.planned_obs() is None
    tr = rollouts.rollout(policy, 2.5, 3.0, steps=40)
    assert np.all(np.abs(tr.u) <= envs.MAX_TORQUE)
    assert np.all(np.abs(policy.mpc.plan_u) <= envs.MAX_TORQUE + 1e-12)
    plan = policy.planned_obs()
    assert plan.shape == (11, 3)
    # the plan shown is the bilinear model's own prediction under the planned torques, from z(x)
    z = policy.planned_z()
    np.testing.assert_allclose(z, model.rollout(model.lift_obs(tr.obs[-1]), policy.mpc.plan_u), atol=1e-12)
    np.testing.assert_allclose(plan[0], tr.obs[-1], atol=1e-12)
    # the next QP linearises along the shifted plan
    np.testing.assert_allclose(policy.nominal_inputs()[:-1], policy.mpc.plan_u[1:])
    with pytest.raises(ValueError, match="shape \\(3,\\)"):
        policy.act(np.zeros(4))


def test_bilinear_mpc_osqp_and_cvxpy_give_the_same_torques():
    model = _tiny_model()
    fast = policies.BilinearRTI(model, horizon=8, backend="osqp")
    ref = policies.BilinearRTI(model, horizon=8, backend="cvxpy")
    env = envs.make_pendulum()
    obs = envs.set_state(env, 2.8, -1.0)
    for _ in range(15):
        u_fast, u_ref = fast.act(obs), ref.act(obs)
        np.testing.assert_allclose(u_fast, u_ref, atol=1e-3)
        obs, *_ = env.step(u_ref)


def test_prediction_error_rolls_in_the_lifted_space_and_grows_with_the_horizon():
    model = _tiny_model()
    from dkrc_lib.learn.transitions import collect_transitions

    test = collect_transitions(120, 30, 77)
    err = bilinear.prediction_error(model, test, [1, 5, 20])
    assert list(err) == [1, 5, 20] and err[1] < err[20]
    # one step from every start: the model's step from z(x_t), read off
    x0, u, x1 = test.pairs()
    err1 = bilinear.prediction_error(model, test, [1])[1]
    one = np.linalg.norm(model.state_of(np.array([model.step(z, v) for z, v in zip(model.lift_obs(x0), u)]))
                         - x1, axis=1).mean()
    assert err1 == pytest.approx(one, rel=1e-9)
    with pytest.raises(ValueError, match="exceeds the episode length"):
        bilinear.prediction_error(model, test, [31])
