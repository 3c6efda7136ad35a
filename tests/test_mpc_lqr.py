import numpy as np
import pytest

from dkrc_lib import lqr, models, mpc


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
    assert abs(u) <= 2.0 + 1e-6 and u < 0
    assert controller.plan_z.shape == (16, 2) and np.all(np.abs(controller.plan_u) <= 2.0 + 1e-6)
    # the plan is the model's own prediction under the planned torques
    z = np.array([10.0, 0.0])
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


def test_mpc_is_dpp_and_refuses_bad_input():
    A, B = _double_integrator()
    c = mpc.MPC(A, B, np.eye(2), np.eye(2), 0.01, horizon=5)
    assert c.problem.is_dpp()
    for horizon in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="horizon"):
            mpc.MPC(A, B, np.eye(2), np.eye(2), 0.01, horizon=horizon)
    with pytest.raises(ValueError, match="terminal"):
        mpc.MPC(A, B, np.eye(2), np.eye(2), 0.01, horizon=5, terminal="big")
    with pytest.raises(ValueError, match="shapes"):
        mpc.MPC(A, np.ones((3, 1)), np.eye(2), np.eye(2), 0.01, horizon=5)
    with pytest.raises(ValueError, match="R must be positive"):
        mpc.MPC(A, B, np.eye(2), np.eye(2), 0.0, horizon=5)
    with pytest.raises(ValueError, match="z0"):
        c.solve(np.array([np.nan, 0.0]))


def test_unstabilisable_model_falls_back_to_the_doubled_terminal_weight():
    # an unstable mode the input cannot reach: no stabilising Riccati solution
    A, B = np.diag([1.1, 0.5]), np.array([[0.0], [1.0]])
    c = mpc.MPC(A, B, np.eye(2), np.eye(2), 0.001, horizon=5)
    assert c.terminal == "double"
    np.testing.assert_allclose(c.P, 2 * np.eye(2))


def test_dlqr_matches_the_riccati_equation():
    A, B = models.gym_linearization()
    Q, R = lqr.PENDULUM_Q, lqr.PENDULUM_R
    K, S, E = lqr.dlqr(A, B, Q, R)
    # S solves the discrete algebraic Riccati equation and K = (R + B'SB)^-1 B'SA
    resid = A.T @ S @ A - S - A.T @ S @ B @ np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A) + Q
    np.testing.assert_allclose(resid, 0, atol=1e-8)
    np.testing.assert_allclose(K, np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A), rtol=1e-8)
    assert np.all(np.abs(E) < 1)
