"""The DKRC lift, its losses and its training (dkrc_lib.learn.dkrc)."""

import numpy as np
import pytest
import torch

from dkrc_lib import artifacts, envs
from dkrc_lib.learn import dkrc
from dkrc_lib.learn.dkrc import DKRCConfig, Lift
from dkrc_lib.learn.transitions import Transitions, collect_transitions

X_STAR = envs.GOAL_OBS


def _num(t: torch.Tensor) -> float:
    return float(t.detach())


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
    np.testing.assert_allclose(B_t.numpy(), B, atol=1e-8)


def test_ctrb_rank_of_known_pairs():
    A = np.diag([0.9, 0.8, 0.7])
    assert dkrc.ctrb_rank(A, np.array([[1.0], [0.0], [0.0]])) == 1  # only the first mode is reached
    assert dkrc.ctrb_rank(A, np.ones((3, 1))) == 3  # distinct modes, all reached
    assert dkrc.ctrb_rank(np.eye(3), np.ones((3, 1))) == 1  # repeated eigenvalue: one input reaches one direction


# -- the losses on an exactly linear lifted system ---------------------------------------------------

def _identity_lift(cfg: DKRCConfig) -> Lift:
    """A lift whose psi is linear and the identity on x: z = x - x* (lift_dim 3, no hidden layer)."""
    assert cfg.hidden == () and cfg.lift_dim == 3
    lift = Lift(cfg).double()
    with torch.no_grad():
        lift.psi[0].weight.copy_(torch.diag(1 / lift.scale))  # psi(x * scale) = x
        lift.psi[0].bias.zero_()
    return lift


def _linear_windows(A, B, n, steps, u_scale, seed=0):
    """Windows of the linear system e' = A e + B u in e = x - x*: obs (n, steps+1, 3), u (n, steps, 1)."""
    rng = np.random.default_rng(seed)
    e = rng.normal(size=(n, 3))
    u = u_scale * rng.uniform(-2, 2, size=(n, steps, 1))
    obs = [e]
    for k in range(steps):
        obs.append(obs[-1] @ A.T + u[:, k] @ B.T)
    obs = np.stack(obs, axis=1) + X_STAR
    return torch.as_tensor(obs), torch.as_tensor(u)


A_LIN = np.array([[0.9, 0.0, 0.0], [0.0, 0.8, 0.0], [0.0, 0.0, 0.7]])
B_ONE_MODE = np.array([[1.0], [0.0], [0.0]])  # ctrb rank 1


def test_lift_with_identity_psi_is_x_minus_the_goal():
    cfg = DKRCConfig(lift_dim=3, hidden=())
    lift = _identity_lift(cfg)
    x = torch.tensor([[0.6, 0.8, 2.0], [1.0, 0.0, 0.0]], dtype=torch.float64)
    torch.testing.assert_close(lift(x), x - lift.x_star)


def test_l1_is_zero_on_autonomous_linear_data_and_not_with_inputs():
    cfg = DKRCConfig(lift_dim=3, hidden=())
    lift = _identity_lift(cfg)
    obs, u = _linear_windows(A_LIN, B_ONE_MODE, 64, 1, u_scale=0.0)
    out = dkrc.dkrc_losses(lift, obs, u, cfg)
    assert _num(out["L1"]) == pytest.approx(0.0, abs=1e-10)
    # K = Z1 Z0^+ has no input: torques the data do not explain by z0 leave a residual
    obs, u = _linear_windows(A_LIN, B_ONE_MODE, 64, 1, u_scale=1.0)
    assert _num(dkrc.dkrc_losses(lift, obs, u, cfg)["L1"]) > 0.1


def test_l2_is_the_rank_deficit_plus_the_norms():
    cfg = DKRCConfig(lift_dim=3, hidden=(), rank_weight=0.5, norm_weight=2.0)
    lift = _identity_lift(cfg)
    obs, u = _linear_windows(A_LIN, B_ONE_MODE, 64, 1, u_scale=1.0)
    out = dkrc.dkrc_losses(lift, obs, u, cfg)
    # the batch's [A, B] is the true one, ctrb rank 1, so N - rank = 2; ||A||_1 = 0.9, ||B||_1 = 1
    assert _num(out["rank_deficit"]) == 2.0
    assert _num(out["norm_AB"]) == pytest.approx(1.9, abs=1e-9)
    assert _num(out["L2"]) == pytest.approx(0.5 * 2 + 2.0 * 1.9, abs=1e-9)
    # a controllable pair has no deficit
    obs, u = _linear_windows(A_LIN, np.ones((3, 1)), 64, 1, u_scale=1.0)
    assert _num(dkrc.dkrc_losses(lift, obs, u, cfg)["rank_deficit"]) == 0.0


def test_total_loss_adds_its_terms_with_their_weights():
    cfg = DKRCConfig(lift_dim=3, hidden=(), recon_weight=3.0)
    lift = _identity_lift(cfg)
    obs, u = _linear_windows(A_LIN, B_ONE_MODE, 64, 1, u_scale=1.0)
    out = dkrc.dkrc_losses(lift, obs, u, cfg)
    assert "pred" not in out  # pred_weight 0: the paper's losses only
    assert _num(out["total"]) == pytest.approx(_num(out["L1"] + out["L2"] + 3.0 * out["recon"]), rel=1e-12)
    # the reconstruction loss is the decoder's squared error, by hand
    z = lift(obs.reshape(-1, 3))
    recon = ((lift.decode(z) - obs.reshape(-1, 3)) ** 2).sum(-1).mean()
    assert _num(out["recon"]) == pytest.approx(_num(recon), rel=1e-12)


def test_multi_step_prediction_loss_is_zero_on_linear_data_with_the_state_kept():
    cfg = DKRCConfig(lift_dim=3, hidden=(), keep_state=True, pred_steps=5, pred_weight=1.0)
    lift = Lift(cfg).double()
    with torch.no_grad():  # psi linear: z = [e, W e] is a linear lift of a linear system
        lift.psi[0].bias.zero_()
    obs, u = _linear_windows(A_LIN, np.ones((3, 1)), 64, 5, u_scale=1.0)
    out = dkrc.dkrc_losses(lift, obs, u, cfg)
    assert _num(out["pred"]) == pytest.approx(0.0, abs=1e-12)
    # a nonlinear system is not predicted exactly by the same lift
    data = collect_transitions(320, 20, seed=0)
    w_obs = torch.as_tensor(np.stack([data.obs[:, i:i + 6] for i in range(15)], 1).reshape(-1, 6, 3))
    w_u = torch.as_tensor(np.stack([data.u[:, i:i + 5] for i in range(15)], 1).reshape(-1, 5, 1))
    assert _num(dkrc.dkrc_losses(lift, w_obs, w_u, cfg)["pred"]) > 1e-3


def test_the_losses_have_gradients_for_the_lift():
    cfg = DKRCConfig(lift_dim=4, hidden=(8,))
    lift = Lift(cfg).double()
    data = collect_transitions(128, 2, seed=0)
    obs, u = torch.as_tensor(data.obs[:, :2]), torch.as_tensor(data.u[:, :1])
    dkrc.dkrc_losses(lift, obs, u, cfg)["total"].backward()
    grads = [p.grad for p in lift.psi.parameters()]
    assert all(g is not None and torch.isfinite(g).all() for g in grads)
    assert any(float(g.abs().max()) > 0 for g in grads)


# -- training ----------------------------------------------------------------------------------------

def test_c_recovers_x_exactly_from_a_linear_lift():
    # psi(x) = W s x + b with N = 4: X = C psi(X) has an exact solution, which C = X psi^+ must find
    cfg = DKRCConfig(lift_dim=4, hidden=(), n_transitions=200, episode_steps=20, epochs=1, batch_size=32)
    model = dkrc.train_dkrc(cfg, seed=0)
    x = envs.state_to_obs(np.linspace(-3, 3, 7), np.linspace(-8, 8, 7))  # not training data
    np.testing.assert_allclose(model.lift_obs(x) @ model.C_z.T, x - X_STAR, atol=1e-8)
    # and C is X psi^+ on the training transitions
    x0, _, _ = model.train.pairs()
    with torch.no_grad():
        psi = model.lift.features(torch.as_tensor(x0)).numpy()
    np.testing.assert_allclose(model.C, x0.T @ np.linalg.pinv(psi.T), atol=1e-10)


def test_final_model_is_the_least_squares_fit_on_the_training_data():
    cfg = DKRCConfig(n_transitions=200, episode_steps=20, epochs=1, batch_size=32)
    model = dkrc.train_dkrc(cfg, seed=0)
    x0, u, x1 = model.train.pairs()
    A, B = dkrc.fit_lifted_model(model.lift_obs(x0), u, model.lift_obs(x1))
    np.testing.assert_allclose(model.A, A, atol=1e-12)
    np.testing.assert_allclose(model.B, B, atol=1e-12)
    assert model.history["ctrb_rank"] == dkrc.ctrb_rank(model.A, model.B)
    assert model.history["n_train"] == 160 and model.history["n_val"] == 40 and model.n_samples == 200
    assert len(model.history["train_total"]) == len(model.history["val_total"]) == 1
    np.testing.assert_allclose(model.lift_obs(X_STAR), 0.0, atol=1e-12)  # z(x*) = 0


def test_tiny_training_is_deterministic_and_round_trips(tmp_path):
    cfg = DKRCConfig(n_transitions=200, episode_steps=20, epochs=2, batch_size=32, keep_state=True, pred_steps=3,
                     pred_weight=1.0)
    m1 = dkrc.train_dkrc(cfg, seed=1)
    m2 = dkrc.train_dkrc(cfg, seed=1)
    np.testing.assert_array_equal(m1.A, m2.A)  # same seed, same numbers
    assert not np.array_equal(dkrc.train_dkrc(cfg, seed=2).A, m1.A)
    assert m1.A.shape == (11, 11) and m1.B.shape == (11, 1) and m1.C.shape == (3, 8)
    obs = np.array([0.6, 0.8, 1.5])
    z = m1.lift_obs(obs)
    np.testing.assert_allclose(z[:3], obs - X_STAR)  # the state is kept in the lift
    np.testing.assert_array_equal(m1.C_z, np.hstack([np.eye(3), np.zeros((3, 8))]))
    np.testing.assert_allclose(m1.lift_obs(X_STAR), 0.0, atol=1e-12)  # z(x*) = 0
    stem = m1.save(tmp_path / "m")
    back = dkrc.DKRCModel.load(stem, cfg=cfg, seed=1)
    np.testing.assert_array_equal(back.lift_obs(obs), z)
    np.testing.assert_array_equal(back.decode(z), m1.decode(z))
    np.testing.assert_array_equal(back.A, m1.A)
    np.testing.assert_array_equal(back.train.obs, m1.train.obs)
    with pytest.raises(artifacts.ArtifactError, match="config"):
        dkrc.DKRCModel.load(stem, cfg=cfg.replace(epochs=3))
    with pytest.raises(artifacts.ArtifactError, match="seed is 1, expected 2"):
        dkrc.DKRCModel.load(stem, cfg=cfg, seed=2)


def test_training_refuses_too_little_data():
    data = collect_transitions(40, 20, seed=0)
    cfg = DKRCConfig(n_transitions=40, episode_steps=20, epochs=1, keep_state=True)
    with pytest.raises(ValueError, match="training windows are fewer than one batch of 64"):
        dkrc.train_dkrc(cfg, seed=0, data=data)
    with pytest.raises(ValueError, match=r"pred_steps \(30\) exceeds the episode length \(20\)"):
        dkrc.train_dkrc(cfg.replace(pred_steps=30, batch_size=8), seed=0, data=data)


# -- prediction error ------------------------------------------------------------------------------

class _LinearModel:
    """A model object with the lift the identity on x - x* (what prediction_error uses)."""

    def __init__(self, A, B):
        self.A, self.B, self.C_z = A, B, np.eye(3)

    @staticmethod
    def lift_obs(obs):
        return np.asarray(obs) - X_STAR


def _linear_data(A, B, episodes=6, steps=8, seed=0):
    obs, u = _linear_windows(A, B, episodes, steps, u_scale=1.0, seed=seed)
    return Transitions(obs.numpy(), u.numpy())


def test_prediction_error_is_zero_for_the_exact_model_and_exact_for_a_wrong_one():
    A, B = A_LIN, np.ones((3, 1))
    data = _linear_data(A, B)
    errs = dkrc.prediction_error(_LinearModel(A, B), data, [5, 1, 8])
    assert list(errs) == [1, 5, 8]
    assert max(errs.values()) < 1e-12
    # B off by d: the one-step error is |d u| averaged over every transition
    d = np.array([[0.0], [0.0], [0.5]])
    errs = dkrc.prediction_error(_LinearModel(A, B + d), data, [1])
    assert errs[1] == pytest.approx(0.5 * np.abs(data.u).mean(), rel=1e-12)


def test_prediction_error_refuses_bad_horizons():
    data = _linear_data(A_LIN, np.ones((3, 1)))
    model = _LinearModel(A_LIN, np.ones((3, 1)))
    with pytest.raises(ValueError, match="horizon 50 exceeds the episode length 8"):
        dkrc.prediction_error(model, data, [50])
    with pytest.raises(ValueError, match="horizon must be an integer >= 1"):
        dkrc.prediction_error(model, data, [0])
    with pytest.raises(ValueError, match="horizons must name at least one horizon"):
        dkrc.prediction_error(model, data, [])
