"""A value beyond the horizon (dkrc_lib.control.value) and the planner that ends its plan on it."""

import numpy as np
import pytest
from test_ilqr import _Linear

from dkrc_lib import envs
from dkrc_lib.control import ilqr, local, lqr, optimal, policies, value
from dkrc_lib.evaluate import rollouts


@pytest.mark.parametrize("H", [1, 3, 25])
def test_with_the_riccati_value_as_terminal_cost_a_plan_of_any_horizon_is_the_infinite_horizon_lqr(H):
    dt = 0.1
    A, B = np.array([[1.0, dt], [0.0, 1.0]]), np.array([[0.5 * dt**2], [dt]])
    Q, R = np.diag([1.0, 0.1]), np.array([0.01])
    K, P, _ = lqr.dlqr(A, B, Q, np.diag(R))
    terminal = ilqr.QuadraticValue(P)
    stage = lambda z: (np.repeat(Q[None], len(z), 0), np.zeros((len(z), 2)))  # noqa: E731

    def cost(z, u):  # the stage cost of z_0 is a constant, left out as the planner does
        return float(np.einsum("hi,ij,hj->", z[1:H], Q, z[1:H]) + terminal.value(z[H]) + np.sum(R * u**2))

    z0 = np.array([1.0, -0.5])
    plan = ilqr.ilqr(_Linear(A, B), z0, np.zeros((H, 1)), cost, stage, np.zeros((2, 2)), R, [1e6], np.eye(2),
                     iterations=5, terminal=terminal)
    # P is the infinite-horizon value: the plan's inputs are the LQR's, u_k = -K z_k, at any horizon
    np.testing.assert_allclose(plan.u[:, 0], -(plan.z[:H] @ K.T)[:, 0], rtol=1e-6, atol=1e-9)
    # a terminal cost that is not the value (zero) gives another first input at a short horizon
    short = ilqr.ilqr(_Linear(A, B), z0, np.zeros((H, 1)), cost, stage, np.zeros((2, 2)), R, [1e6], np.eye(2),
                      iterations=5)
    assert (short.u[0, 0] != pytest.approx(plan.u[0, 0], rel=1e-3)) == (H < 25)


def test_value_iteration_on_the_exact_pendulum_through_its_model_is_the_dynamic_programming_optimum():
    shape, actions, steps = (31, 21), 11, 30
    through_model = value.value_iteration(value.model_transition(local.ExactPendulum()), *shape, actions, steps)
    optimum = optimal.solve_dp(*shape, n_actions=actions, steps=steps)
    np.testing.assert_allclose(through_model.V, optimum.V, rtol=1e-5, atol=1e-4)
    assert optimum.V[0].max() > 10 * optimum.V[0].min() + 1  # the values vary: the check says something


def test_a_learned_model_is_stepped_as_a_batch_as_it_steps_one_state():
    model = _tiny_bilinear()
    predict = value.model_transition(model)
    th, thd, u = np.array([0.3, -2.0]), np.array([1.0, -4.0]), np.array([0.5, -2.0])
    batch = predict(th, thd, u)
    for i in range(2):
        z1 = model.step(model.lift_obs(envs.state_to_obs(th[i], thd[i])), [u[i]])
        one = envs.obs_to_state(model.state_of(z1))
        assert batch[0][i] == pytest.approx(one[0]) and batch[1][i] == pytest.approx(np.clip(one[1], -8, 8))


def _tiny_bilinear():
    """A BilinearModel of lift 2 with random weights: what model_transition steps."""
    import torch

    from dkrc_lib.learn import bilinear

    cfg = bilinear.BilinearConfig(lift_dim=2, hidden=(4,))
    torch.manual_seed(0)
    lift = bilinear._Lift(cfg, envs.GOAL_OBS, 1.0)
    rng = np.random.default_rng(0)
    n = 3 + cfg.lift_dim
    return bilinear.BilinearModel(A=np.eye(n) + 0.01 * rng.standard_normal((n, n)), B=0.1 * rng.standard_normal((n, 1)),
                                  N=0.01 * rng.standard_normal((1, n, n)), lift=lift, cfg=cfg)


def test_model_transition_refuses_a_model_it_cannot_step_as_a_batch():
    with pytest.raises(ValueError, match="one input"):
        value.model_transition(_Linear(np.eye(2), np.zeros((2, 2))))
    two = _Linear(np.eye(2), np.zeros((2, 1)))
    two.m = 1
    with pytest.raises(ValueError, match="cannot step"):
        value.model_transition(two)


def test_the_terminal_value_is_the_grid_at_its_points_and_its_gradient_is_the_values():
    grid = optimal.solve_dp(41, 31, n_actions=11, steps=20)
    model = local.ExactPendulum()
    tv = value.TerminalValue(grid, model.state_of, model.n)
    i, j = 7, 11
    z = model.lift_obs(envs.state_to_obs(grid.theta[i], grid.thetadot[j]))
    assert tv.value(z) == pytest.approx(float(grid.V[0, i, j]), rel=1e-4, abs=1e-4)
    z = model.lift_obs(envs.state_to_obs(2.0, 1.3))  # between grid points, on the circle
    g, h = tv.derivatives(z)
    eps = 1e-5
    numeric = [(tv.value(z + eps * e) - tv.value(z - eps * e)) / (2 * eps) for e in np.eye(3)]
    np.testing.assert_allclose(g, numeric, rtol=1e-3, atol=1e-3)
    assert np.all(np.linalg.eigvalsh(h) >= -1e-9)  # Gauss-Newton: never concave at the plan's end
    # periodic in theta: the same value either side of the wrap
    a, b = (model.lift_obs(envs.state_to_obs(th, 0.5)) for th in (np.pi - 1e-6, -np.pi + 1e-6))
    assert tv.value(a) == pytest.approx(tv.value(b), abs=1e-3)
    with pytest.raises(ValueError, match="at most"):
        value.TerminalValue(grid, model.state_of, model.n, t=21)


def test_ending_the_plan_on_the_exact_value_plays_the_exact_pendulum_as_the_optimum_does():
    grid = optimal.solve_dp(121, 81, n_actions=21, steps=100)
    model = local.ExactPendulum()
    dp = optimal.DPController(grid, n_actions=81)
    planned = policies.BilinearILQR(model, horizon=5, directions=True,
                                    terminal_value=value.TerminalValue(grid, model.state_of, model.n))
    plain = policies.BilinearILQR(model, horizon=5, directions=True)
    returns = {name: rollouts.rollout(c, np.pi - 0.3, 0.0, steps=100).ret
               for name, c in (("dp", dp), ("value", planned), ("plain", plain))}
    assert returns["value"] >= returns["dp"] * 1.03  # returns are negative: within 3% of the optimum
    assert returns["plain"] < returns["dp"] * 1.03  # five steps without it are not


def test_a_model_that_predicts_non_finite_states_is_refused_before_any_backward_step():
    with pytest.raises(ValueError, match="non-finite"):
        value.value_iteration(lambda th, thd, u: (th * np.nan, thd), 5, 5, n_actions=3, steps=2)
