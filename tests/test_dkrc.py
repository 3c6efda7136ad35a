import numpy as np
import pytest
import torch

from dkrc_lib import artifacts, controllers, dkrc, local, rollouts


def test_least_squares_recovers_a_linear_system():
    rng = np.random.default_rng(0)
    A = np.array([[0.9, 0.1, 0.0], [0.0, 0.95, 0.2], [0.05, 0.0, 0.8]])
    B = np.array([[0.0], [0.3], [1.0]])
    Z0 = rng.normal(size=(500, 3))
    U = rng.normal(size=(500, 1))
    Z1 = Z0 @ A.T + U @ B.T
    A_hat, B_hat = dkrc.fit_lifted_model(Z0, U, Z1)
    np.testing.assert_allclose(A_hat, A, atol=1e-10)
    np.testing.assert_allclose(B_hat, B, atol=1e-10)
    # and differentiably, in torch, to the same values
    A_t, B_t = dkrc.fit_lifted_model(*(torch.as_tensor(a) for a in (Z0, U, Z1)))
    np.testing.assert_allclose(A_t.numpy(), A, atol=1e-8)


def test_collected_data_follow_the_environment():
    data = dkrc.collect_transitions(40, 20, seed=3)
    assert data.obs.shape == (2, 21, 3) and data.u.shape == (2, 20, 1)
    from dkrc_lib import envs

    th, thd = envs.obs_to_state(data.obs[:, :-1])
    th1, thd1 = envs.pendulum_step(th, thd, data.u[..., 0])
    np.testing.assert_allclose(envs.state_to_obs(th1, thd1), data.obs[:, 1:], atol=1e-12)
    assert np.abs(data.u).max() <= 2.0
    again = dkrc.collect_transitions(40, 20, seed=3)
    np.testing.assert_array_equal(again.obs, data.obs)  # same seed, same data
    with pytest.raises(ValueError, match="multiple"):
        dkrc.collect_transitions(45, 20, seed=0)
    with pytest.raises(ValueError, match="starts"):
        dkrc.collect_transitions(40, 20, seed=0, starts="everywhere")


@pytest.mark.parametrize("field, value", [("lift_dim", 0), ("epochs", -1), ("batch_size", 2.5), ("val_fraction", 1.0), ("lr", 0.0), ("starts", "x")])
def test_config_refuses_bad_values(field, value):
    with pytest.raises(ValueError):
        dkrc.DKRCConfig(**{field: value})


def test_tiny_training_is_deterministic_and_round_trips(tmp_path):
    cfg = dkrc.DKRCConfig(n_transitions=200, episode_steps=20, epochs=2, batch_size=32, keep_state=True, pred_steps=3, pred_weight=1.0)
    m1 = dkrc.train_dkrc(cfg, seed=1)
    m2 = dkrc.train_dkrc(cfg, seed=1)
    np.testing.assert_array_equal(m1.A, m2.A)  # same seed, same numbers
    assert m1.A.shape == (11, 11) and m1.B.shape == (11, 1) and m1.C.shape == (3, 8)
    obs = np.array([0.6, 0.8, 1.5])
    z = m1.lift_obs(obs)
    np.testing.assert_allclose(z[:3], obs - dkrc.X_STAR)  # the state is kept in the lift
    np.testing.assert_allclose(m1.lift_obs(dkrc.X_STAR), 0.0, atol=1e-12)  # z(x*) = 0
    stem = m1.save(tmp_path / "m")
    back = dkrc.DKRCModel.load(stem, cfg=cfg, seed=1)
    np.testing.assert_array_equal(back.lift_obs(obs), z)
    np.testing.assert_array_equal(back.A, m1.A)
    with pytest.raises(artifacts.ArtifactError, match="config"):
        dkrc.DKRCModel.load(stem, cfg=cfg.replace(epochs=3))
    with pytest.raises(artifacts.ArtifactError, match="seed"):
        dkrc.DKRCModel.load(stem, cfg=cfg, seed=2)


def test_prediction_error_horizons():
    data = dkrc.collect_transitions(40, 20, seed=0)
    cfg = dkrc.DKRCConfig(n_transitions=40, episode_steps=20, epochs=1, keep_state=True)
    with pytest.raises(ValueError, match="fewer than one batch"):
        dkrc.train_dkrc(cfg, seed=0, data=data)
    model = dkrc.train_dkrc(cfg.replace(batch_size=8), seed=0, data=data)
    errs = dkrc.prediction_error(model, data, [1, 5])
    assert errs[1] >= 0 and set(errs) == {1, 5}
    with pytest.raises(ValueError, match="exceeds"):
        dkrc.prediction_error(model, data, [50])


def test_local_model_recovers_an_affine_system():
    # transitions of an exactly affine system: every local fit must return it
    rng = np.random.default_rng(0)
    A = np.array([[1.0, 0.0, 0.0], [0.0, 1.02, 0.05], [0.0, 0.75, 1.0]])
    B = np.array([0.0, 0.004, 0.15])
    th = rng.uniform(-np.pi, np.pi, 400)
    x0 = np.stack([np.cos(th), np.sin(th), rng.uniform(-8, 8, 400)], 1)
    u = rng.uniform(-2, 2, (400, 1))
    x1 = (x0 - dkrc.X_STAR) @ A.T + u @ B[None] + dkrc.X_STAR
    data = dkrc.Transitions(np.stack([x0, x1], 1), u[:, None, :])
    lm = local.LocalModel(data, k=64, sigma=0.3, ridge=1e-9, goal_weight=0.0)
    As, Bs, cs = lm.fit(x0[:5])
    np.testing.assert_allclose(As, np.repeat(A[None], 5, 0), atol=1e-5)
    np.testing.assert_allclose(Bs[:, :, 0], np.repeat(B[None], 5, 0), atol=1e-5)
    np.testing.assert_allclose(cs, 0, atol=1e-5)
    with pytest.raises(ValueError, match="k must be"):
        local.LocalModel(data, k=2)


def test_true_local_model_is_the_environment_linearised():
    tm = local.TrueLocalModel()
    A, B, c = tm.fit(dkrc.X_STAR[None])
    # at the goal the exact model has no affine term and the torque enters thetadot with 3 dt
    np.testing.assert_allclose(c[0], 0, atol=1e-9)
    assert B[0, 2, 0] == pytest.approx(0.15, rel=1e-6)


def test_controllers_refuse_unknown_names_and_bad_seeds():
    with pytest.raises(ValueError, match="unknown controller"):
        controllers.load("dkrc-magic")
    with pytest.raises(ValueError, match="unknown profile"):
        controllers.load("el-mpc", profile="huge")
    with pytest.raises(ValueError, match="seed"):
        controllers.load("el-mpc", seed=-1)
    with pytest.raises(ValueError, match="variant"):
        controllers.dkrc_config("bilinear", "quick")


def test_controllers_return_a_bounded_torque(data_dir):
    obs = np.array([-1.0, 0.0, 0.5], dtype=np.float32)
    for name in ("el-mpc", "el-lqr", "dkrc-mpc", "dkrc-global-mpc"):
        c = controllers.load(name, "quick", 0)
        c.reset()
        u = c.act(obs)
        assert u.shape == (1,) and np.isfinite(u).all() and abs(u[0]) <= 2.0 + 1e-6


def test_a_corrupt_artifact_is_refused(data_dir):
    controllers.load_dkrc_model("faithful", "quick", 0)
    stem = data_dir / "artifacts" / "quick" / "dkrc-faithful-seed0"
    stem.with_suffix(".safetensors").write_bytes(b"\x00" * 16)
    with pytest.raises(artifacts.ArtifactError, match="corrupt"):
        controllers.load_dkrc_model("faithful", "quick", 0)


def test_the_optimum_upright_game_costs_nothing():
    from dkrc_lib import optimal

    grid = optimal.solve_dp(31, 21, n_actions=9, steps=20)
    c = optimal.DPController(grid)
    tr = rollouts.rollout(c, 0.0, 0.0, steps=20)
    assert tr.ret == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(ValueError):
        optimal.solve_dp(1, 21)


def test_evaluate_uses_the_same_games_for_every_controller():
    assert rollouts.random_starts(5, 7) == rollouts.random_starts(5, 7)
    assert rollouts.random_starts(5, 7) != rollouts.random_starts(5, 8)
    res = rollouts.evaluate(controllers.load("el-lqr", "quick"), 3, seed=7)
    again = rollouts.evaluate(controllers.load("el-lqr", "quick"), 3, seed=7)
    np.testing.assert_array_equal(res["returns"], again["returns"])
    with pytest.raises(ValueError):
        rollouts.rollout(controllers.load("el-lqr", "quick"), 0.0, 0.0, steps=0)
