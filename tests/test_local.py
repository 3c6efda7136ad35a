"""Local linear models refitted around a point (dkrc_lib.control.local)."""

import numpy as np
import pytest

from dkrc_lib import envs
from dkrc_lib.control import local
from dkrc_lib.learn.transitions import Transitions, collect_transitions

X_STAR = envs.GOAL_OBS
A_AFF = np.array([[1.0, 0.0, 0.0], [0.0, 1.02, 0.05], [0.0, 0.75, 1.0]])
B_AFF = np.array([0.0, 0.004, 0.15])


def _affine_data(n=400, seed=0):
    rng = np.random.default_rng(seed)
    th = rng.uniform(-np.pi, np.pi, n)
    x0 = np.stack([np.cos(th), np.sin(th), rng.uniform(-8, 8, n)], 1)
    u = rng.uniform(-2, 2, (n, 1))
    x1 = (x0 - X_STAR) @ A_AFF.T + u @ B_AFF[None] + X_STAR
    return Transitions(np.stack([x0, x1], 1), u[:, None, :]), x0


def test_local_model_recovers_an_affine_system():
    # transitions of an exactly affine system: every local fit must return it
    data, x0 = _affine_data()
    lm = local.LocalModel(data, k=64, sigma=0.3, ridge=1e-9, goal_weight=0.0)
    As, Bs, cs = lm.fit(x0[:5])
    assert As.shape == (5, 3, 3) and Bs.shape == (5, 3, 1) and cs.shape == (5, 3)
    np.testing.assert_allclose(As, np.repeat(A_AFF[None], 5, 0), atol=1e-5)
    np.testing.assert_allclose(Bs[:, :, 0], np.repeat(B_AFF[None], 5, 0), atol=1e-5)
    np.testing.assert_allclose(cs, 0, atol=1e-5)
    np.testing.assert_allclose(lm.M_global[:, :3], A_AFF, atol=1e-9)  # the global fit too
    assert lm.n_samples == 400


def test_local_model_is_local():
    # two affine systems, one on each half of the circle: a local fit returns the one around it
    data, x0 = _affine_data(800, seed=1)
    x1 = data.obs[:, 1].copy()
    right = x0[:, 1] > 0
    x1[right] = X_STAR + 0.5 * (x0[right] - X_STAR)  # another system where sin th > 0
    lm = local.LocalModel(Transitions(np.stack([x0, x1], 1), data.u), k=32, sigma=0.1, ridge=1e-9, goal_weight=0.0)
    query = envs.state_to_obs(np.array([-np.pi / 2, np.pi / 2]), np.zeros(2))
    As, _, _ = lm.fit(query)
    np.testing.assert_allclose(As[0], A_AFF, atol=1e-5)
    np.testing.assert_allclose(As[1], 0.5 * np.eye(3), atol=1e-5)


def test_goal_weight_removes_the_affine_term_at_the_goal():
    # data with a constant drift c: without the goal prior the fit keeps it, with it c(x*) -> 0
    data, x0 = _affine_data()
    drift = Transitions(data.obs + np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.2]]), data.u)
    free = local.LocalModel(drift, k=64, sigma=0.3, ridge=1e-9, goal_weight=0.0).fit(X_STAR[None])[2]
    pinned = local.LocalModel(drift, k=64, sigma=0.3, ridge=1e-9, goal_weight=1e6).fit(X_STAR[None])[2]
    assert free[0, 2] == pytest.approx(0.2, abs=1e-4)
    assert abs(pinned[0, 2]) < 1e-3


def test_local_model_refuses_bad_arguments():
    data, _ = _affine_data(10)
    with pytest.raises(ValueError, match=r"k must be an integer in \[4, 10\], got 11"):
        local.LocalModel(data, k=11)
    with pytest.raises(ValueError, match="k must be an integer >= 4"):
        local.LocalModel(data, k=2)
    with pytest.raises(ValueError, match="sigma must be a finite number > 0"):
        local.LocalModel(data, k=4, sigma=0.0)
    with pytest.raises(TypeError, match="data must be Transitions, got tuple"):
        local.LocalModel((data.obs, data.u), k=4)


def test_rollout_refits_at_every_step():
    data, x0 = _affine_data()
    lm = local.LocalModel(data, k=64, sigma=0.3, ridge=1e-9, goal_weight=0.0)
    us = np.array([0.5, -1.0, 0.0])
    xs = lm.rollout(x0[0], us)
    assert xs.shape == (4, 3)
    x = x0[0]
    for k, u in enumerate(us):
        x = envs.unit_circle((x - X_STAR) @ A_AFF.T + B_AFF * u + X_STAR)
        np.testing.assert_allclose(xs[k + 1], x, atol=1e-4)


def test_true_local_model_is_the_environment_linearised():
    tm = local.TrueLocalModel()
    A, B, c = tm.fit(X_STAR[None])
    # at the goal the exact model has no affine term and the torque enters thetadot with 3 dt
    np.testing.assert_allclose(c[0], 0, atol=1e-9)
    assert B[0, 2, 0] == pytest.approx(0.15, rel=1e-6)
    # anywhere, one step of its affine model from the query point is the environment's step
    x = envs.state_to_obs(np.array([0.7, -2.5]), np.array([1.0, -3.0]))
    A, B, c = tm.fit(x)
    for i in range(2):
        th, thd = envs.obs_to_state(x[i])
        np.testing.assert_allclose(A[i] @ (x[i] - X_STAR) + c[i] + X_STAR, envs.state_to_obs(*envs.pendulum_step(th, thd, 0.0)),
                                   atol=1e-8)


def test_true_local_model_rollout_is_the_environment():
    data = collect_transitions(20, 20, seed=0)
    xs = local.TrueLocalModel().rollout(data.obs[0, 0], data.u[0, :, 0])
    np.testing.assert_allclose(xs, data.obs[0], atol=1e-9)
