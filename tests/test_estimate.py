"""The Kalman filter on a learned model (dkrc_lib.control.estimate)."""

import numpy as np
import pytest

from dkrc_lib import envs
from dkrc_lib.control import estimate, policies
from dkrc_lib.control.local import ExactPendulum


class _Linear:
    """A known linear system with the learned models' interface (the lift the identity)."""

    dt = 0.05
    A = np.array([[1.0, dt], [-0.5 * dt, 1.0]])  # a lightly driven oscillator
    B = np.array([[0.0], [dt]])
    d = 2

    def lift_obs(self, x):
        return np.asarray(x, float)

    def state_of(self, z):
        return np.asarray(z, float)

    def step(self, z, u):
        return self.A @ z + self.B @ u


def _run(kf, readings_of, steps=400, seed=0):
    rng = np.random.default_rng(seed)
    model = _Linear()
    x, u, err_est, err_read = np.array([1.0, 0.0]), None, [], []
    for t in range(steps):
        y = readings_of(x, rng)
        est = kf.update(y, u)
        if t >= 50:  # after the filter has settled
            err_est.append(est - x)
            err_read.append(y - x)
        u = np.array([np.sin(0.05 * t)])
        x = model.A @ x + model.B @ u
    return np.sqrt(np.mean(np.square(err_est), 0)), np.sqrt(np.mean(np.square(err_read), 0))


def test_it_recovers_the_state_of_a_known_linear_system_from_noisy_readings():
    kf = estimate.ModelKalman(_Linear(), process=1e-8, reading=[0.25, 0.25])
    est, read = _run(kf, lambda x, rng: x + rng.normal(0, 0.5, 2))
    assert np.all(est < read / 5)  # far better than the readings alone


def test_a_velocity_read_low_is_inferred_from_how_the_position_moves():
    # the position read well, the velocity read 40% low: the paper's noise after the projection
    kf = estimate.ModelKalman(_Linear(), process=1e-8, reading=[1e-4, 100.0])
    est, read = _run(kf, lambda x, rng: np.array([x[0] + rng.normal(0, 0.01), 0.6 * x[1]]))
    assert est[1] < read[1] / 5


def test_the_jacobian_is_the_models():
    kf = estimate.ModelKalman(_Linear(), process=1e-3, reading=1.0)
    np.testing.assert_allclose(kf.jacobian(np.array([0.3, -0.2]), [0.5]), _Linear.A, atol=1e-8)


def test_the_first_estimate_is_the_reading_and_reset_forgets():
    kf = estimate.ModelKalman(_Linear(), process=1e-3, reading=[1.0, 1.0])
    np.testing.assert_array_equal(kf.update([0.3, -0.2]), [0.3, -0.2])
    assert not np.array_equal(kf.update([0.5, 0.0], [0.1]), [0.5, 0.0])  # a prediction weighed in
    kf.reset()
    np.testing.assert_array_equal(kf.update([0.7, 0.1], [0.1]), [0.7, 0.1])  # after reset: a game's start


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="reading must give 1 or 2 variances"):
        estimate.ModelKalman(_Linear(), 1e-3, [1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="process"):
        estimate.ModelKalman(_Linear(), -1.0, [1.0, 1.0])


def test_the_filtered_mpc_plans_from_the_estimate_on_the_circle():
    model = ExactPendulum()
    kf = estimate.ModelKalman(model, process=1e-4, reading=[1e-4, 1e-4, 4.0], project=envs.unit_circle)
    c = policies.BilinearILQR(model, estimator=kf)
    c.reset()
    obs = envs.state_to_obs(2.0, 1.0)
    c.act(obs)
    np.testing.assert_array_equal(kf.x, obs)  # the first estimate: the reading
    c.act(0.7 * envs.state_to_obs(2.05, 1.1))  # the paper's noise: one ratio
    assert np.hypot(*kf.x[:2]) == pytest.approx(1.0) and kf.x[2] > 0.7 * 1.1  # on the circle, not read low
    np.testing.assert_allclose(c.model.state_of(c._z0), kf.x)
