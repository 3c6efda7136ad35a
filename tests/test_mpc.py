"""Model predictive control (dkrc_lib.control.mpc) and the LQR (dkrc_lib.control.lqr)."""

import numpy as np
import pytest

from dkrc_lib import models
from dkrc_lib.control import lqr, mpc
from dkrc_lib.models.costs import STATE_Q, TORQUE_R


def _double_integrator():
    dt = 0.1
    A = np.array([[1.0, dt], [0.0, 1.0]])
    B = np.array([[0.5 * dt**2], [dt]])
    return A, B


def test_unconstrained_long_horizon_mpc_equals_lqr():
    A, B = _double_integrator()
    Q, R = np.diag([1.0, 0.1]), 0.01
    K, S, _ = lqr.dlqr(A, B, Q, [[R]])
    # a terminal weight equal to the Riccati solution makes the finite horizon exact
    controller = mpc.MPC(A, B, np.eye(2), Q, R, horizon=20, umax=1e6, terminal="riccati")
    np.testing.assert_allclose(controller.P, S, rtol=1e-6)
    for z0 in ([1.0, 0.0], [-0.3, 0.7], [0.05, -0.2]):
        u = controller.solve(np.array(z0))
        assert u == pytest.approx((-K @ np.array(z0)).item(), rel=1e-3, abs=1e-4)


def test_mpc_respects_the_torque_limit_and_keeps_a_plan():
    A, B = _double_integrator()
    controller = mpc.MPC(A, B, np.eye(2), np.eye(2), 0.001, horizon=15, umax=2.0)
    u = controller.solve(np.array([10.0, 0.0]))
    assert abs(u) <= 2.0 + 1e-6 and u < 0 and u == pytest.approx(-2.0, abs=1e-4)  # far away: saturated
    assert controller.plan_z.shape == (16, 2) and np.all(np.abs(controller.plan_u) <= 2.0 + 1e-6)
    assert controller.solves == 1 and controller.fallbacks == 0
    # the plan is the model's own prediction under the planned torques
    z = np.array([10.0, 0.0])
    np.testing.assert_allclose(controller.plan_z[0], z)
    for k in range(15):
        z = A @ z + B[:, 0] * controller.plan_u[k]
    np.testing.assert_allclose(controller.plan_z[-1], z, atol=1e-6)


def test_time_varying_model_with_constant_matrices_equals_lti():
    A, B = _double_integrator()
    controller = mpc.MPC(A, B, np.eye(2), np.eye(2), 0.01, horizon=10)
    z0 = np.array([0.05, -0.01])
    u_lti = controller.solve(z0)
    controller.reset()
    u_ltv = controller.solve_ltv(z0, np.repeat(A[None], 10, 0), np.repeat(B[None], 10, 0), np.zeros((10, 2)))
    assert abs(u_lti) < 1.5 and u_ltv == pytest.approx(u_lti, abs=1e-3)


def test_affine_term_shifts_the_plan():
    # z' = z + u + c with c = -1: the plan must cancel the drift (u = +1 keeps z = 0 at no state cost)
    A, B = np.eye(1), np.ones((1, 1))
    c = mpc.MPC(A, B, np.eye(1), np.eye(1), 1e-6, horizon=5, umax=5.0, terminal="none")
    u = c.solve_ltv(np.zeros(1), np.ones((5, 1, 1)), np.ones((5, 1, 1)), -np.ones((5, 1)))
    assert u == pytest.approx(1.0, abs=1e-3)
    np.testing.assert_allclose(c.plan_z[:-1, 0], 0.0, atol=1e-3)


def test_time_varying_stage_cost_replaces_the_fixed_one():
    # with q pushing z up (cost -q z) and no state weight, the plan drives z to the torque limit
    A, B = np.eye(1), np.ones((1, 1))
    c = mpc.MPC(A, B, np.eye(1), np.eye(1), 0.1, horizon=3, umax=1.0, terminal="none")
    Ws, qs = np.zeros((3, 1, 1)), -np.ones((3, 1))
    u = c.solve_ltv(np.zeros(1), np.ones((3, 1, 1)), np.ones((3, 1, 1)), np.zeros((3, 1)), stage=(Ws, qs))
    assert u == pytest.approx(1.0, abs=1e-4)
    with pytest.raises(ValueError, match="a time-varying cost needs a time-varying model"):
        c.solve_ltv(np.zeros(1), None, None, None, stage=(Ws, qs))
    with pytest.raises(ValueError, match=r"stage must be \(Ws, qs\)"):
        c.solve_ltv(np.zeros(1), np.ones((3, 1, 1)), np.ones((3, 1, 1)), np.zeros((3, 1)), stage=(Ws[:2], qs))
    with pytest.raises(ValueError, match=r"As, Bs, cs must have shapes \(H, n, n\)"):
        c.solve_ltv(np.zeros(1), np.ones((2, 1, 1)), np.ones((3, 1, 1)), np.zeros((3, 1)))


def test_mpc_is_dpp_and_refuses_bad_input():
    A, B = _double_integrator()
    c = mpc.MPC(A, B, np.eye(2), np.eye(2), 0.01, horizon=5)
    assert mpc.MPC(A, B, np.eye(2), np.eye(2), 0.01, horizon=5, backend="cvxpy").problem.is_dpp()
    with pytest.raises(ValueError, match="unknown backend 'gurobi'"):
        mpc.MPC(A, B, np.eye(2), np.eye(2), 0.01, horizon=5, backend="gurobi")
    for horizon in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="horizon"):
            mpc.MPC(A, B, np.eye(2), np.eye(2), 0.01, horizon=horizon)
    with pytest.raises(ValueError, match="unknown terminal 'big'"):
        mpc.MPC(A, B, np.eye(2), np.eye(2), 0.01, horizon=5, terminal="big")
    with pytest.raises(ValueError, match="shapes"):
        mpc.MPC(A, np.ones((3, 1)), np.eye(2), np.eye(2), 0.01, horizon=5)
    with pytest.raises(ValueError, match="R must be a finite number > 0"):
        mpc.MPC(A, B, np.eye(2), np.eye(2), 0.0, horizon=5)
    with pytest.raises(ValueError, match="umax must be a finite number > 0"):
        mpc.MPC(A, B, np.eye(2), np.eye(2), 0.01, horizon=5, umax=-1.0)
    with pytest.raises(ValueError, match="model matrices must be finite"):
        mpc.MPC(np.full((2, 2), np.nan), B, np.eye(2), np.eye(2), 0.01, horizon=5)
    with pytest.raises(ValueError, match="z0 must be a finite vector of length 2"):
        c.solve(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="z0 must be a finite vector of length 2"):
        c.solve(np.zeros(3))


def test_unstabilisable_model_falls_back_to_the_doubled_terminal_weight():
    # an unstable mode the input cannot reach: no stabilising Riccati solution
    A, B = np.diag([1.1, 0.5]), np.array([[0.0], [1.0]])
    c = mpc.MPC(A, B, np.eye(2), np.eye(2), 0.001, horizon=5)
    assert c.terminal == "double"
    np.testing.assert_allclose(c.P, 2 * np.eye(2))
    assert mpc.MPC(A, B, np.eye(2), np.eye(2), 0.001, horizon=5, terminal="none").P.sum() == 0


def _fail(monkeypatch, c):
    monkeypatch.setattr(c, "_solve_qp", lambda G, f, lti: (None, 0.0))


@pytest.mark.parametrize("backend", mpc.BACKENDS)
def test_solver_failure_without_a_plan_gives_zero_torque(monkeypatch, backend):
    A, B = _double_integrator()
    c = mpc.MPC(A, B, np.eye(2), np.eye(2), 0.01, horizon=5, backend=backend)
    _fail(monkeypatch, c)
    assert c.solve(np.array([1.0, 0.0])).tolist() == [0.0]
    assert c.fallbacks == 1 and c.solves == 1 and c.plan_u is None and c.plan_z is None


def test_solver_failure_uses_the_shifted_previous_plan(monkeypatch):
    A, B = _double_integrator()
    c = mpc.MPC(A, B, np.eye(2), np.eye(2), 0.01, horizon=5)
    c.solve(np.array([1.0, 0.0]))
    plan = c.plan_u.copy()
    assert plan.shape == (5, 1)
    assert c.fallbacks == 0 and np.all(np.abs(plan[1:]) > 1e-6)  # a plan whose torques are not zero
    _fail(monkeypatch, c)
    u = c.solve(np.array([0.9, -0.1]))
    assert u == plan[1]  # the previous plan's second torque, now its first
    np.testing.assert_array_equal(c.plan_u, np.vstack([plan[1:], [[0.0]]]))
    assert c.fallbacks == 1 and c.solves == 2 and c.plan_z is None
    assert c.solve(np.array([0.8, -0.1])) == plan[2]  # and again, one step further
    assert c.fallbacks == 2
    c.reset()
    assert c.fallbacks == 0 and c.solves == 0 and c.plan_u is None


def test_a_non_optimal_status_falls_back_too(monkeypatch):
    import cvxpy as cp

    A, B = _double_integrator()
    c = mpc.MPC(A, B, np.eye(2), np.eye(2), 0.01, horizon=5, backend="cvxpy")
    c.solve(np.array([1.0, 0.0]))
    plan = c.plan_u.copy()
    monkeypatch.setattr(type(c.problem), "status", property(lambda self: cp.INFEASIBLE))
    assert c.solve(np.array([1.0, 0.0])) == plan[1] and c.fallbacks == 1


def _random_ltv(rng, n, m, H):
    As = np.eye(n)[None] + 0.15 * rng.standard_normal((H, n, n))
    Bs = rng.standard_normal((H, n, m))
    cs = 0.1 * rng.standard_normal((H, n))
    return As, Bs, cs


@pytest.mark.parametrize("m", [1, 2])
def test_osqp_path_gives_the_plan_of_the_cvxpy_reference(m):
    """The fast path (OSQP set up once, values updated) and cvxpy + Clarabel solve the same QP:
    saturated and unsaturated plans, LTI and time-varying, a stage cost of its own."""
    rng = np.random.default_rng(3)
    n, H = 4, 12
    A, B = np.eye(n) + 0.1 * rng.standard_normal((n, n)), rng.standard_normal((n, m))
    Cz = rng.standard_normal((2, n))
    kw = dict(horizon=H, umax=[0.5, 1.0][:m] if m == 2 else 0.5)
    fast = mpc.MPC(A, B, Cz, np.eye(2), 0.01, backend="osqp", **kw)
    ref = mpc.MPC(A, B, Cz, np.eye(2), 0.01, backend="cvxpy", **kw)
    saturated = 0
    for trial in range(12):
        z0 = rng.standard_normal(n) * (0.05 if trial % 3 == 0 else 3.0)
        if trial % 2:
            args = _random_ltv(rng, n, m, H)
            Ws = np.repeat(np.eye(2)[None], H, 0) * rng.uniform(0.5, 2.0, (H, 1, 1))
            stage = (Ws, rng.standard_normal((H, 2)))
            u_fast, u_ref = fast.solve_ltv(z0, *args, stage), ref.solve_ltv(z0, *args, stage)
        else:
            u_fast, u_ref = fast.solve(z0), ref.solve(z0)
        assert u_fast.shape == (m,)
        np.testing.assert_allclose(u_fast, u_ref, atol=2e-4)
        np.testing.assert_allclose(fast.plan_u, ref.plan_u, atol=2e-4)
        np.testing.assert_allclose(fast.plan_z, ref.plan_z, atol=2e-3 * (1 + np.abs(ref.plan_z).max()))
        assert np.all(np.abs(fast.plan_u) <= fast.umax + 1e-12)
        saturated += bool(np.any(np.isclose(np.abs(ref.plan_u), ref.umax, atol=1e-6)))
    assert fast.fallbacks == ref.fallbacks == 0
    assert 0 < fast.qp_solves < fast.solves and saturated >= 4  # both kinds of plans were tested


def test_dlqr_matches_the_riccati_equation():
    A, B = models.gym_linearization()
    Q, R = STATE_Q, TORQUE_R
    K, S, E = lqr.dlqr(A, B, Q, R)
    # S solves the discrete algebraic Riccati equation and K = (R + B'SB)^-1 B'SA
    resid = A.T @ S @ A - S - A.T @ S @ B @ np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A) + Q
    np.testing.assert_allclose(resid, 0, atol=1e-8)
    np.testing.assert_allclose(K, np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A), rtol=1e-8)
    assert np.all(np.abs(E) < 1)
    np.testing.assert_allclose(np.sort(np.abs(E)), np.sort(np.abs(np.linalg.eigvals(A - B @ K))), rtol=1e-8)


def test_dlqr_refuses_shapes_that_do_not_fit():
    A, B = models.gym_linearization()
    with pytest.raises(ValueError, match="shapes do not fit"):
        lqr.dlqr(A, B, np.eye(3), TORQUE_R)


def test_osqp_path_prints_nothing(capsys):
    # a QP whose optimum (U = 0.5) is inside the bounds: OSQP's polishing has nothing to do and,
    # left alone, prints "Polishing not needed"
    A, B = _double_integrator()
    c = mpc.MPC(A, B, np.eye(2), np.eye(2), 0.01, horizon=5, umax=2.0)
    c._osqp.update(q=-2 * c._G_lti @ np.full(5, 0.5))
    with mpc._quiet_osqp():
        c._osqp.solve(raise_error=False)
    assert capsys.readouterr().out == ""


def test_a_terminal_cost_on_the_outputs_and_a_linear_input_cost_enter_the_plan():
    A, B = np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[0.0], [0.1]])
    H = 10
    As, Bs, cs = np.repeat(A[None], H, 0), np.repeat(B[None], H, 0), np.zeros((H, 2))
    m = mpc.MPC(A, B, np.eye(2), np.eye(2), 0.1, H, umax=5.0, terminal="double")
    z0 = np.array([1.0, 0.0])
    same = m.solve_ltv(z0, As, Bs, cs)
    plan = m.plan_u.copy()
    m.reset()
    assert np.allclose(m.solve_ltv(z0, As, Bs, cs, terminal=(m.P, np.zeros(2))), same)  # P = 2 Q
    assert np.allclose(m.plan_u, plan)
    m.reset()
    pushed = m.solve_ltv(z0, As, Bs, cs, linear=np.full((H, 1), 50.0))
    assert pushed < same  # a cost on u pushes it down
    with pytest.raises(ValueError, match="terminal must be"):
        m.solve_ltv(z0, As, Bs, cs, terminal=(np.eye(3), np.zeros(3)))
    with pytest.raises(ValueError, match="linear must have shape"):
        m.solve_ltv(z0, As, Bs, cs, linear=np.zeros(H))
    with pytest.raises(ValueError, match="a time-varying cost needs a time-varying model"):
        m.solve_ltv(z0, None, None, None, linear=np.zeros((H, 1)))


def test_a_game_does_not_depend_on_the_games_before_it_and_a_copy_plays_it_alike():
    import pickle

    A, B = _double_integrator()
    starts = ([10.0, 0.0], [3.0, -4.0], [0.2, 0.1])  # the bounds bind, then do not

    def game(controller, z0, steps=12):
        controller.reset()
        z, us = np.array(z0), []
        for _ in range(steps):
            us.append(controller.solve(z))
            z = A @ z + B[:, 0] * us[-1]
        return us

    played = mpc.MPC(A, B, np.eye(2), np.eye(2), 0.001, horizon=15, umax=2.0)
    for z0 in starts:
        game(played, z0)
    assert played.qp_solves > 0  # its solver has solved: it warm-starts from its own duals
    copy = pickle.loads(pickle.dumps(played))  # the solver does not pickle: set up anew
    for z0 in starts[::-1]:
        fresh = mpc.MPC(A, B, np.eye(2), np.eye(2), 0.001, horizon=15, umax=2.0)
        assert game(played, z0) == game(fresh, z0) == game(copy, z0)
