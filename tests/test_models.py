import numpy as np
import pytest
import sympy as sp

from dkrc_lib import envs, models


def expm_series(M, terms=40):
    """Matrix exponential by its Taylor series (independent of scipy/python-control)."""
    out, term = np.eye(M.shape[0]), np.eye(M.shape[0])
    for k in range(1, terms):
        term = term @ M / k
        out = out + term
    return out


@pytest.mark.parametrize("dt", [0.01, 0.05, 0.2])
def test_zoh_matches_series_matrix_exponential(dt):
    Ac, Bc = models.paper_ode()
    # ZOH via the augmented matrix [[Ac, Bc], [0, 0]]: its exponential holds A_d and B_d.
    aug = np.zeros((4, 4))
    aug[:3, :3], aug[:3, 3:] = Ac, Bc
    E = expm_series(aug * dt)
    Ad, Bd = models.pendulum_zoh(dt=dt)
    np.testing.assert_allclose(Ad, E[:3, :3], atol=1e-12)
    np.testing.assert_allclose(Bd, E[:3, 3:], atol=1e-12)


def test_zoh_closed_form_entries():
    dt = 0.05
    Ad, Bd = models.pendulum_zoh(dt=dt)
    a = 15.0
    expected = np.array([
        [np.cos(dt), -np.sin(dt), 0.0],
        [np.sin(dt), np.cos(dt), 0.0],
        [a * (1 - np.cos(dt)), a * np.sin(dt), 1.0],
    ])
    np.testing.assert_allclose(Ad, expected, atol=1e-12)
    np.testing.assert_allclose(Bd.ravel(), [0.0, 0.0, 3 * dt], atol=1e-12)


def test_gym_linearization_matches_finite_differences():
    A, B = models.gym_linearization()
    h = 1e-6
    cols = []
    for dx in ([h, 0.0], [0.0, h]):
        plus = np.array(envs.pendulum_step(dx[0], dx[1], 0.0))
        minus = np.array(envs.pendulum_step(-dx[0], -dx[1], 0.0))
        cols.append((plus - minus) / (2 * h))
    np.testing.assert_allclose(np.column_stack(cols), A, atol=1e-7)
    du = (np.array(envs.pendulum_step(0.0, 0.0, h)) - np.array(envs.pendulum_step(0.0, 0.0, -h))) / (2 * h)
    np.testing.assert_allclose(du, B.ravel(), atol=1e-7)


def test_observation_jacobian_is_the_jacobian():
    Aj, Bj = models.observation_jacobian()
    # finite differences of the exact vector field in (cos, sin, thdot) at (1, 0, 0)
    def f(x, u=0.0):
        c, s, w = x
        return np.array([-s * w, c * w, 15.0 * s + 3.0 * u])
    x0, h = np.array([1.0, 0.0, 0.0]), 1e-6
    J = np.column_stack([(f(x0 + h * e) - f(x0 - h * e)) / (2 * h) for e in np.eye(3)])
    np.testing.assert_allclose(J, Aj, atol=1e-8)
    np.testing.assert_allclose((f(x0, h) - f(x0, -h)) / (2 * h), Bj.ravel(), atol=1e-8)


def test_derived_equation_equals_the_papers():
    eom = models.derive_equation_of_motion()
    t, g, m, l, u, theta = eom["symbols"]
    paper = -3 * g / (2 * l) * sp.sin(theta + sp.pi) + 3 / (m * l**2) * u
    assert sp.simplify(eom["thetaddot"] - paper) == 0


@pytest.mark.parametrize("kwargs", [{"dt": 0}, {"dt": -0.05}, {"dt": float("nan")}, {"g": 0}, {"m": -1}, {"l": "1"}])
def test_refuses_non_positive_parameters(kwargs):
    with pytest.raises(ValueError, match="positive"):
        models.pendulum_zoh(**kwargs)


def test_theta_zoh_matches_series_matrix_exponential():
    a, b = 3 * envs.G / (2 * envs.L), 3.0 / (envs.M * envs.L**2)
    aug = np.zeros((3, 3))
    aug[:2, :2], aug[1, 2] = [[0.0, 1.0], [a, 0.0]], b
    E = expm_series(aug * envs.DT)
    Ad, Bd = models.theta_zoh()
    np.testing.assert_allclose(Ad, E[:2, :2], atol=1e-12)
    np.testing.assert_allclose(Bd, E[:2, 2:], atol=1e-12)
    # closed form: cosh/sinh of sqrt(a) dt
    w = np.sqrt(a) * envs.DT
    np.testing.assert_allclose(Ad, [[np.cosh(w), np.sinh(w) / np.sqrt(a)], [np.sqrt(a) * np.sinh(w), np.cosh(w)]],
                               atol=1e-12)


def test_cost_weights_are_the_environments():
    from dkrc_lib.models import costs

    rng = np.random.default_rng(0)
    for _ in range(20):
        th, thd, u = rng.uniform(-np.pi, np.pi), rng.uniform(-8, 8), rng.uniform(-2, 2)
        s = np.array([th, thd])
        assert s @ costs.STATE_Q @ s + u * costs.TORQUE_R[0, 0] * u == pytest.approx(envs.pendulum_cost(th, thd, u))
        # on x - x*, the angle term is 2 - 2 cos th, which is th^2 to second order
        e = envs.state_to_obs(th, thd) - envs.GOAL_OBS
        assert e @ costs.OBS_Q @ e == pytest.approx(2 - 2 * np.cos(th) + 0.1 * thd**2)


def test_angle_stage_cost_is_the_angle_cost_to_first_order():
    from dkrc_lib.models import costs

    ths, thds = np.array([0.3, -2.0, 3.0]), np.array([1.0, -4.0, 0.5])
    points = envs.state_to_obs(ths, thds)
    Ws, qs = costs.angle_stage_cost(points)
    assert Ws.shape == (3, 3, 3) and qs.shape == (3, 3)
    for k, (th, thd) in enumerate(zip(ths, thds)):
        def model(x):
            e = x - envs.GOAL_OBS
            return e @ Ws[k] @ e + qs[k] @ e
        def truth(x):
            t, w = envs.obs_to_state(x)
            return t**2 + 0.1 * w**2
        # value at the point up to the model's constant, and slope along the circle: both exact
        const = truth(points[k]) - model(points[k])
        for dth in (1e-4, -1e-4):
            x = envs.state_to_obs(th + dth, thd)
            assert model(x) + const == pytest.approx(truth(x), abs=1e-6)
        # the constant is h_k^2 with h_k = th_k - g_k^T (x_k - x*): the model is (g^T e + h)^2 + 0.1 thd^2
        g = np.array([-np.sin(th), np.cos(th), 0.0])
        h = th - g @ (points[k] - envs.GOAL_OBS)
        assert const == pytest.approx(h**2, abs=1e-9)
