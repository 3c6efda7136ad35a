"""Every controller as a policy (dkrc_lib.control.policies), on hand-made models."""

import numpy as np
import pytest

from dkrc_lib import envs
from dkrc_lib.control import local, lqr, mpc, optimal, policies, policy
from dkrc_lib.control.optimal import ValueGrid
from dkrc_lib.evaluate import rollouts
from dkrc_lib.models.costs import OBS_Q, TORQUE_R

X_STAR = envs.GOAL_OBS
A3 = np.array([[0.9, 0.0, 0.0], [0.0, 1.02, 0.05], [0.0, 0.75, 1.0]])
B3 = np.array([[0.0], [0.004], [0.15]])


class IdentityLiftModel:
    """What LiftedMPC and LiftedLQR need of a DKRC model, with the lift the identity on x - x*."""

    def __init__(self, A=A3, B=B3):
        self.A, self.B, self.C_z = A, B, np.eye(3)
        self.d, self.m = 3, B.shape[1]
        self.n_samples, self.train_seconds = 123, 4.5

    @staticmethod
    def lift_obs(obs):
        return np.asarray(obs, dtype=float) - X_STAR

    @staticmethod
    def decode(z):
        return np.asarray(z) + X_STAR


def test_lifted_lqr_is_minus_k_z_clipped():
    model = IdentityLiftModel()
    policy = policies.LiftedLQR(model)
    policy.reading = "raw"  # the made-up observations below are off the circle: read them as given
    K, _, E = lqr.dlqr(A3, B3, OBS_Q + 1e-8 * np.eye(3), TORQUE_R)
    np.testing.assert_allclose(policy.K, K)
    assert np.all(np.abs(policy.eigenvalues) < 1)
    obs = X_STAR + np.array([0.0, 0.01, -0.02])
    u = policy.act(obs)
    assert u.dtype == np.float32 and u.shape == (1,)
    assert abs(u[0]) < 2 and u[0] == pytest.approx((-K @ (obs - X_STAR)).item(), rel=1e-6)
    assert policy.act(X_STAR + np.array([0.0, 5.0, 5.0]))[0] in (-2.0, 2.0)  # far away: saturated
    assert policy.train_samples == 123 and policy.train_seconds == 4.5


def test_lifted_lqr_refuses_a_model_without_a_stabilising_solution():
    A = np.diag([1.5, 0.5, 0.5])  # an unstable mode the torque does not reach
    B = np.array([[0.0], [1.0], [1.0]])
    with pytest.raises(ValueError, match="no LQR for this lifted model"):
        policies.LiftedLQR(IdentityLiftModel(A, B))


SMALL_DEVIATIONS = ([0.0, 0.01, -0.02], [0.0, -0.02, 0.05], [-0.001, 0.03, 0.0])


def _mpc_vs_lqr(horizon):
    model = IdentityLiftModel()
    mpc_policy, lqr_policy = policies.LiftedMPC(model, horizon=horizon), policies.LiftedLQR(model)
    out = []
    for dx in SMALL_DEVIATIONS:
        obs = X_STAR + np.array(dx)
        u_lqr = lqr_policy.act(obs)[0]
        assert 1e-3 < abs(u_lqr) < 2  # the torque limit is not active
        mpc_policy.reset()
        out.append((mpc_policy.act(obs)[0], u_lqr))
    return out


def test_unconstrained_lifted_mpc_moves_like_the_lqr():
    # with the Riccati terminal weight, the unconstrained MPC of any horizon is the LQR
    for u_mpc, u_lqr in _mpc_vs_lqr(horizon=10):
        assert u_mpc == pytest.approx(u_lqr, rel=2e-3, abs=1e-5)


def test_lifted_mpc_at_the_books_horizon_moves_like_the_lqr():
    for u_mpc, u_lqr in _mpc_vs_lqr(horizon=policies.MPC_HORIZON):
        assert u_mpc == pytest.approx(u_lqr, rel=2e-3, abs=1e-5)


def test_el_mpc_first_move_is_its_qps_optimum():
    from dkrc_lib import paper

    A, B = paper.matrix("A_d"), paper.matrix("B_d")
    policy = policies.StateMPC(A, B)
    # the same QP, solved by an interior-point method (the badly conditioned case of mpc's docstring)
    reference = mpc.MPC(A, B, np.eye(3), OBS_Q, float(TORQUE_R[0, 0]), policies.MPC_HORIZON, backend="cvxpy")
    for th in (0.1, 0.2):
        policy.reset()
        obs = envs.state_to_obs(th, 0.0)
        u = policy.act(obs)[0]
        assert u == pytest.approx(reference.solve(obs - X_STAR)[0], abs=1e-3), th  # Clarabel stops just inside the bound


def test_lifted_mpc_plans_from_the_lifted_state_and_decodes_the_plan():
    model = IdentityLiftModel()
    policy = policies.LiftedMPC(model, horizon=10)
    assert policy.planned_obs() is None
    obs = envs.state_to_obs(0.2, 0.5)  # on the circle: read as measured
    u = policy.act(obs)
    plan = policy.planned_obs()
    assert plan.shape == (11, 3)
    np.testing.assert_allclose(plan[0], obs)  # the plan starts at the measured state
    np.testing.assert_allclose(policy.mpc.plan_u[0], u[0], rtol=1e-6)
    np.testing.assert_allclose(plan[1] - X_STAR, A3 @ (obs - X_STAR) + B3[:, 0] * u[0], atol=1e-6)
    assert policy.train_samples == 123
    policy.reset()
    assert policy.planned_obs() is None


def test_local_mpc_linearises_along_the_shifted_plan(monkeypatch):
    tm = local.TrueLocalModel()
    policy = policies.LocalMPC(tm, horizon=6)
    x0 = envs.state_to_obs(0.4, -0.3)
    # no plan yet: the local model's zero-torque rollout from x0
    np.testing.assert_allclose(policy.linearisation_points(x0), tm.rollout(x0, np.zeros(6))[:-1])
    policy.act(x0)
    plan_z = policy.mpc.plan_z.copy()
    assert plan_z.shape == (7, 3)
    x1 = envs.state_to_obs(0.35, -0.5)
    expected = np.vstack([x1[None], plan_z[2:] + X_STAR])
    assert expected.shape == (6, 3)
    np.testing.assert_allclose(policy.linearisation_points(x1), expected)
    # act fits its local models at exactly those points
    seen = []
    real_fit = tm.fit
    monkeypatch.setattr(tm, "fit", lambda xq: seen.append(np.array(xq)) or real_fit(xq))
    policy.act(x1)
    np.testing.assert_allclose(seen[0], expected)
    # after a reset there is no plan again
    policy.reset()
    np.testing.assert_allclose(policy.linearisation_points(x1), tm.rollout(x1, np.zeros(6))[:-1])


def test_local_mpc_with_the_exact_local_model_balances():
    for cost in ("obs", "angle"):
        policy = policies.LocalMPC(local.TrueLocalModel(), horizon=10, cost=cost)
        tr = rollouts.rollout(policy, 0.4, 0.0, steps=60)
        assert tr.success, cost
        assert policy.planned_obs().shape == (11, 3)
    with pytest.raises(ValueError, match="unknown cost 'energy'"):
        policies.LocalMPC(local.TrueLocalModel(), cost="energy")


def test_state_mpc_plans_on_x_minus_the_goal():
    policy = policies.StateMPC(A3, B3, horizon=8)
    reference = mpc.MPC(A3, B3, np.eye(3), OBS_Q, float(TORQUE_R[0, 0]), 8)
    obs = X_STAR + np.array([0.0, 0.1, 0.3])
    assert policy.act(obs)[0] == pytest.approx(reference.solve(obs - X_STAR), abs=1e-6)


def test_angle_lqr_feeds_back_the_wrapped_angle():
    policy = policies.AngleLQR([[2.0, 0.5]])
    assert policy.act(envs.state_to_obs(0.2, 0.4))[0] == pytest.approx(-(2.0 * 0.2 + 0.5 * 0.4))
    # theta = 2 pi - 0.1 is theta = -0.1
    assert policy.act(envs.state_to_obs(2 * np.pi - 0.1, 0.0))[0] == pytest.approx(0.2, rel=1e-6)
    assert policy.act(envs.state_to_obs(3.0, 0.0))[0] == -2.0  # clipped


def test_dp_controller_looks_one_step_ahead():
    # V_1 = c thd' (linear in thd, so interpolation is exact): q(u) = c thd'(u) + 0.001 u^2 + ...,
    # minimised at u = -0.15 c / 0.002 (0.15 = 3 dt is thd's response to u)
    n_th, n_w = 12, 9
    TH, W = np.meshgrid(-np.pi + 2 * np.pi * np.arange(n_th) / n_th, np.linspace(-8, 8, n_w), indexing="ij")
    c = 0.01
    V = np.stack([np.zeros_like(W), c * W])
    grid = ValueGrid(TH[:, 0], W[0], V, np.linspace(-2, 2, 5))
    policy = optimal.DPController(grid, n_actions=161)
    u = policy.act(envs.state_to_obs(0.0, 1.0))
    assert u[0] == pytest.approx(-0.15 * c / 0.002, abs=1e-6)
    assert policy.t == 1
    policy.act(envs.state_to_obs(0.0, 1.0))  # past the grid's last step it keeps using V_T
    assert policy.t == 2
    policy.reset()
    assert policy.t == 0


def test_the_optimum_upright_game_costs_nothing():
    from dkrc_lib.control import optimal

    grid = optimal.solve_dp(31, 21, n_actions=9, steps=20)
    tr = rollouts.rollout(optimal.DPController(grid), 0.0, 0.0, steps=20)
    assert tr.ret == pytest.approx(0.0, abs=1e-9)


def _all_policies():
    grid = ValueGrid(np.linspace(-np.pi, np.pi, 4, endpoint=False), np.linspace(-8, 8, 3), np.zeros((2, 4, 3)),
                     np.array([-2.0, 2.0]))
    return {
        "LiftedMPC": policies.LiftedMPC(IdentityLiftModel(), horizon=5),
        "LiftedLQR": policies.LiftedLQR(IdentityLiftModel()),
        "LocalMPC": policies.LocalMPC(local.TrueLocalModel(), horizon=5),
        "StateMPC": policies.StateMPC(A3, B3, horizon=5),
        "AngleLQR": policies.AngleLQR([[1.0, 1.0]]),
        "DPController": optimal.DPController(grid),
    }


@pytest.mark.parametrize("name", list(_all_policies()))
def test_policies_refuse_an_observation_of_the_wrong_shape(name):
    policy = _all_policies()[name]
    for bad in (np.zeros(2), np.zeros((1, 3)), np.zeros(4)):
        with pytest.raises(ValueError, match=r"expected a pendulum observation of shape \(3,\), got"):
            policy.act(bad)
    assert policy.act(X_STAR).shape == (1,)


# -- how a controller reads the observation ------------------------------------------------------

def test_on_circle_leaves_a_clean_observation_unchanged_bit_for_bit():
    env = envs.make_pendulum(seed=3)
    env.reset(seed=3)
    for _ in range(20):
        obs, *_ = env.step(env.action_space.sample())
        assert np.array_equal(policy.on_circle(obs), obs.astype(float))


def test_on_circle_maps_a_scaled_observation_back_to_the_circle():
    theta, thetadot, ratio = 0.4, -1.5, 0.7
    read = policy.on_circle(ratio * envs.state_to_obs(theta, thetadot))
    assert np.hypot(read[0], read[1]) == pytest.approx(1.0)
    assert envs.obs_to_state(read)[0] == pytest.approx(theta)  # the angle is untouched
    assert read[2] == pytest.approx(ratio * thetadot)  # a velocity read low stays low


def test_a_controller_reads_projected_by_default_and_raw_when_told():
    c = policies.StateMPC(A3, B3)
    clean = envs.state_to_obs(0.02, 0.0)  # near the top: the plan's torque within the bounds
    c.reset()
    u_clean = c.act(clean)[0]
    c.reset()
    assert c.act(0.8 * clean)[0] == pytest.approx(u_clean, abs=1e-6)  # projected: the angle as measured
    c.reading = "raw"
    c.reset()
    assert abs(c.act(0.8 * clean)[0] - u_clean) > 1e-3  # raw: (cos, sin) 20% short, another state
    with pytest.raises(ValueError, match="reading"):
        c.reading = "filtered"


class _Echo:
    """A trained actor stand-in that returns what it read."""

    train_samples, train_seconds = 7, 1.5

    def reset(self):
        pass

    def act(self, obs):
        return np.asarray(obs, dtype=np.float32)


def test_a_trained_actor_reads_through_the_projection():
    wrapped = policy.ProjectedReading(_Echo())
    clean = np.array([np.cos(1.0), np.sin(1.0), 2.0], dtype=np.float32)
    assert np.array_equal(wrapped.act(clean), clean)  # clean: the same bits in
    np.testing.assert_allclose(wrapped.act(0.6 * clean), [clean[0], clean[1], 0.6 * clean[2]], rtol=1e-6)
    wrapped.reading = "raw"
    np.testing.assert_allclose(wrapped.act(0.6 * clean), 0.6 * clean, rtol=1e-6)
    assert (wrapped.train_samples, wrapped.train_seconds) == (7, 1.5)
