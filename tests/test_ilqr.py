"""Iterative LQR (dkrc_lib.control.ilqr) and the MPC that plans with it on a model (BilinearILQR)."""

import numpy as np
import pytest
from scipy.optimize import minimize

from dkrc_lib import envs
from dkrc_lib.control import ilqr, local, lqr, mpc, policies
from dkrc_lib.evaluate import rollouts


class _Linear:
    def __init__(self, A, B):
        self.A, self.B = A, B

    def step(self, z, u):
        return self.A @ z + self.B @ u

    def linearise(self, z, u):
        H = len(u)
        return np.repeat(self.A[None], H, 0), np.repeat(self.B[None], H, 0), np.zeros((H, len(self.A)))


def _lq(H=20):
    dt = 0.1
    A = np.array([[1.0, dt], [0.0, 1.0]])
    B = np.array([[0.5 * dt**2], [dt]])
    Q, R = np.diag([1.0, 0.1]), np.array([0.01])
    ref = mpc.MPC(A, B, np.eye(2), Q, R, horizon=H, umax=1e6, terminal="riccati")
    stage = lambda z: (np.repeat(Q[None], len(z), 0), np.zeros((len(z), 2)))  # noqa: E731

    def cost(z, u):
        return float(np.einsum("hi,ij,hj->", z[1:H], Q, z[1:H]) + z[H] @ ref.P @ z[H] + np.sum(R * u**2))

    return _Linear(A, B), ref, stage, cost


def test_a_linear_quadratic_problem_is_solved_in_one_iteration_as_the_qp_and_the_lqr_solve_it():
    model, ref, stage, cost = _lq()
    z0 = np.array([1.0, -0.5])
    plan = ilqr.ilqr(model, z0, np.zeros((20, 1)), cost, stage, ref.P, ref.R, [1e6], np.eye(2), iterations=5)
    ref.solve(z0)  # the condensed QP's exact minimiser, with the LQR's value as terminal weight
    np.testing.assert_allclose(plan.u, ref.plan_u, rtol=1e-6, atol=1e-9)
    assert plan.iterations == 2 and plan.converged  # the second iteration finds nothing to improve
    K = lqr.dlqr(model.A, model.B, np.diag([1.0, 0.1]), np.diag(ref.R))[0]
    assert plan.u[0, 0] == pytest.approx((-K @ z0).item(), rel=1e-6)


def test_bounds_are_kept_and_the_bounded_plan_is_the_qps():
    model, ref, stage, cost = _lq()
    bounded = mpc.MPC(model.A, model.B, np.eye(2), np.diag([1.0, 0.1]), ref.R, horizon=20, umax=0.5)
    z0 = np.array([2.0, 0.0])
    plan = ilqr.ilqr(model, z0, np.zeros((20, 1)), cost, stage, bounded.P, ref.R, [0.5], np.eye(2), iterations=50,
                     tol=1e-8)
    bounded.solve(z0)
    assert np.max(np.abs(plan.u)) <= 0.5
    assert cost(plan.z, plan.u) == pytest.approx(cost(ilqr.rollout(model.step, z0, bounded.plan_u), bounded.plan_u),
                                                 rel=1e-3)


def test_on_the_exact_pendulum_it_reaches_the_plan_of_a_long_shooting_solve():
    model = local.ExactPendulum()
    c = policies.BilinearILQR(model, horizon=30)
    z0 = model.lift_obs(envs.state_to_obs(0.2, 0.3))  # recoverable: gravity < torque
    guesses = [np.zeros((30, 1)), c.first_guesses(z0)[-1]]  # zero torque, the model's LQR
    plans = [ilqr.ilqr(model, z0, u, c.trajectory_cost, c._stage, c.P, c.R, c.umax, model.C_z,
                       iterations=100, tol=1e-6) for u in guesses]

    def shooting(u):
        u = u.reshape(30, 1)
        return c.trajectory_cost(model.rollout(z0, u), u)

    solves = [minimize(shooting, u.reshape(-1), method="L-BFGS-B", bounds=[(-2, 2)] * 30,
                       options={"maxiter": 5000, "maxfun": 200_000}) for u in guesses]
    best_ilqr, best_shooting = min(p.cost for p in plans), min(s.fun for s in solves)
    assert best_ilqr <= best_shooting * 1.01
    assert best_ilqr < shooting(np.zeros(30)) / 10  # it holds the top, which doing nothing does not


def test_bilinear_mpc_with_ilqr_swings_the_exact_pendulum_up_from_the_bottom():
    c = policies.BilinearILQR(local.ExactPendulum(), directions=True)
    tr = rollouts.rollout(c, np.pi, 0.0)
    assert tr.success
    assert c.iterations_used[0] > 1 and max(c.iterations_used[1:]) <= 2 * c.iterations


def test_iterative_lqr_refuses_a_cost_with_a_terminal_cost_of_its_own():
    from dkrc_lib.control import task

    model = type("Flight", (), {"d": 7, "m": 2, "n": 7, "n_samples": 0, "train_seconds": 0.0})()
    with pytest.raises(ValueError, match="plan it with BilinearRTI"):
        policies.BilinearILQR(model, cost="reward", task=task.LANDER_FLIGHT)


def test_the_exact_pendulum_model_steps_as_the_environment():
    model = local.ExactPendulum()
    env = envs.make_pendulum()
    obs = envs.set_state(env, 2.0, -1.0)
    z = model.lift_obs(obs)
    for u in (1.5, -2.0, 0.3):
        obs, *_ = env.step(np.array([u], np.float32))
        z = model.step(z, [u])
        np.testing.assert_allclose(model.state_of(z), obs, atol=1e-5)


class _Bilinear:
    """z' = A z + u (N z + b), one input; ``compiled=False`` hides N, so ilqr takes the plain path."""

    def __init__(self, rng, n=6, compiled=True):
        self.A = np.eye(n) + 0.05 * rng.standard_normal((n, n))
        self.B = 0.1 * rng.standard_normal((n, 1))
        N = 0.05 * rng.standard_normal((1, n, n))
        if compiled:
            self.N = N
        self._N = N

    def step(self, z, u):
        return self.A @ z + u[0] * (self._N[0] @ z + self.B[:, 0])

    def linearise(self, z, u):
        As = self.A[None] + u[:, 0, None, None] * self._N[0][None]
        Bs = self.B[None] + (z @ self._N[0].T)[:, :, None]
        return As, Bs, -(Bs - self.B[None])[:, :, 0] * u


def test_the_compiled_passes_of_a_bilinear_model_give_the_plain_passes_plan():
    n, H = 6, 25
    Q, P, R = np.eye(n), 2 * np.eye(n), np.array([0.05])
    stage = lambda z: (np.repeat(Q[None], len(z), 0), np.zeros((len(z), n)))  # noqa: E731

    def cost(z, u):
        return float(np.einsum("hi,hi->", z[1:H], z[1:H]) + z[H] @ P @ z[H] + np.sum(R * u**2))

    z0 = np.linspace(-1.0, 1.0, n)
    plans = [ilqr.ilqr(_Bilinear(np.random.default_rng(3), n, compiled), z0, np.zeros((H, 1)), cost, stage, P, R,
                       [0.5], np.eye(n), iterations=20, tol=1e-9) for compiled in (True, False)]
    assert plans[0].iterations == plans[1].iterations > 1
    np.testing.assert_allclose(plans[0].u, plans[1].u, rtol=0, atol=1e-10)
    np.testing.assert_allclose(plans[0].z, plans[1].z, rtol=0, atol=1e-10)
    assert np.max(np.abs(plans[0].u)) == pytest.approx(0.5)  # the bound is reached and kept


class _TwoInputBilinear(_Bilinear):
    """z' = A z + B u + u_0 N_0 z + u_1 N_1 z: two inputs (the lander's model has two)."""

    def __init__(self, rng, n=6, compiled=True):
        super().__init__(rng, n, compiled)
        self.B = 0.1 * rng.standard_normal((n, 2))
        self._N = 0.05 * rng.standard_normal((2, n, n))
        if compiled:
            self.N = self._N

    def step(self, z, u):
        return self.A @ z + self.B @ u + sum(u[j] * (self._N[j] @ z) for j in range(2))

    def linearise(self, z, u):
        As = self.A[None] + np.einsum("hj,jik->hik", u, self._N)
        Bs = self.B[None] + np.einsum("jik,hk->hij", self._N, z)
        return As, Bs, -np.einsum("hij,hj->hi", Bs - self.B[None], u)


def test_two_inputs_compiled_passes_give_the_plain_passes_plan_and_keep_each_bound():
    n, H = 6, 25
    Q, P, R = np.eye(n), 2 * np.eye(n), np.array([0.05, 0.02])
    stage = lambda z: (np.repeat(Q[None], len(z), 0), np.zeros((len(z), n)))  # noqa: E731

    def cost(z, u):
        return float(np.einsum("hi,hi->", z[1:H], z[1:H]) + z[H] @ P @ z[H] + np.sum(R * u**2))

    z0 = np.linspace(-1.0, 1.0, n)
    plans = [ilqr.ilqr(_TwoInputBilinear(np.random.default_rng(3), n, compiled), z0, np.zeros((H, 2)), cost,
                       stage, P, R, [0.5, 0.2], np.eye(n), iterations=20, tol=1e-9) for compiled in (True, False)]
    assert plans[0].iterations == plans[1].iterations > 1
    np.testing.assert_allclose(plans[0].u, plans[1].u, rtol=0, atol=1e-10)
    np.testing.assert_allclose(plans[0].z, plans[1].z, rtol=0, atol=1e-10)
    assert np.max(np.abs(plans[0].u), axis=0) == pytest.approx([0.5, 0.2])  # each input's own bound


def test_two_inputs_linear_quadratic_problem_is_solved_in_one_iteration_as_the_qp_solves_it():
    dt = 0.1
    A = np.array([[1.0, dt], [0.0, 1.0]])
    B = np.array([[0.5 * dt**2, 0.0], [dt, 0.5 * dt]])
    Q, R = np.diag([1.0, 0.1]), np.array([0.01, 0.03])
    ref = mpc.MPC(A, B, np.eye(2), Q, R, horizon=20, umax=1e6, terminal="riccati")
    stage = lambda z: (np.repeat(Q[None], len(z), 0), np.zeros((len(z), 2)))  # noqa: E731

    def cost(z, u):
        return float(np.einsum("hi,ij,hj->", z[1:20], Q, z[1:20]) + z[20] @ ref.P @ z[20] + np.sum(R * u**2))

    z0 = np.array([1.0, -0.5])
    ref.solve(z0)
    plan = ilqr.ilqr(_Linear(A, B), z0, np.zeros((20, 2)), cost, stage, ref.P, R, [1e6, 1e6], np.eye(2),
                     iterations=5)
    np.testing.assert_allclose(plan.u, ref.plan_u, rtol=1e-6, atol=1e-9)
    assert plan.iterations == 2 and plan.converged  # the second iteration finds nothing to improve
