import numpy as np
import pytest

from dkrc_lib import envs


def test_set_state_is_exact_and_returns_the_observation():
    env = envs.make_pendulum(seed=3)
    obs = envs.set_state(env, 0.3, -0.5)
    np.testing.assert_allclose(env.unwrapped.state, [0.3, -0.5])
    np.testing.assert_allclose(obs, [np.cos(0.3), np.sin(0.3), -0.5], rtol=1e-6)


def test_set_state_on_a_fresh_environment_resets_it():
    import gymnasium as gym

    env = gym.make("Pendulum-v1")
    envs.set_state(env, 1.0, 0.0)
    env.step(np.array([0.0], dtype=np.float32))  # would raise if never reset


def test_numpy_step_matches_the_environment():
    env = envs.make_pendulum(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(200):
        th, thd, u = rng.uniform(-4, 4), rng.uniform(-8, 8), rng.uniform(-3, 3)
        envs.set_state(env, th, thd)
        _, reward, *_ = env.step(np.array([u], dtype=np.float32))
        np.testing.assert_allclose(envs.pendulum_step(th, thd, np.float32(u)), env.unwrapped.state, atol=1e-12)
        assert -reward == pytest.approx(envs.pendulum_cost(th, thd, np.float32(u)))


def test_noise_multiplies_observations_by_a_ratio_in_range():
    env = envs.make_pendulum(seed=5, noise=(0.6, 1.0))
    env.reset(seed=5)
    for _ in range(50):
        th, thd = env.unwrapped.state
        obs, *_ = env.step(env.action_space.sample())
        clean = env.unwrapped._get_obs()
        ratio = obs / clean
        assert np.allclose(ratio, ratio[0], rtol=1e-5)  # one ratio for the whole vector
        assert 0.6 - 1e-6 <= ratio[0] <= 1.0 + 1e-6


def test_noise_is_reproducible_with_the_seed():
    def run():
        env = envs.make_pendulum(noise=(0.6, 1.0))
        obs = [env.reset(seed=11)[0]]
        for _ in range(10):
            obs.append(env.step(np.array([0.5], dtype=np.float32))[0])
        return np.array(obs)

    np.testing.assert_array_equal(run(), run())


@pytest.mark.parametrize("noise", [(1.0, 0.5), (0.0, 1.0), (-1, 1), (0.6,), "x"])
def test_bad_noise_is_refused(noise):
    with pytest.raises(ValueError, match="^noise must"):
        envs.make_pendulum(noise=noise)


@pytest.mark.parametrize("state, match", [
    ((0.0, 9.0), r"\|thetadot\| must be <= 8.0, got 9.0"),
    ((float("nan"), 0.0), "state must be finite"),
    ((0.0, float("inf")), "state must be finite"),
])
def test_bad_state_is_refused(state, match):
    env = envs.make_pendulum(seed=0)
    with pytest.raises(ValueError, match=match):
        envs.set_state(env, *state)


def test_set_state_refuses_another_environment():
    import gymnasium as gym

    with pytest.raises(ValueError, match="set_state expects a Pendulum-v1 environment"):
        envs.set_state(gym.make("MountainCarContinuous-v0"), 0.0, 0.0)


def test_set_state_passes_the_observation_through_the_noise():
    env = envs.make_pendulum(seed=1, noise=(0.5, 0.5))  # a fixed ratio of one half
    obs = envs.set_state(env, 0.3, -0.5)
    np.testing.assert_allclose(obs, 0.5 * np.array([np.cos(0.3), np.sin(0.3), -0.5]), rtol=1e-6)


def test_unit_circle_projects_onto_the_circle_and_keeps_thetadot():
    x = np.array([[3.0, 4.0, 1.5], [0.6, 0.8, -2.0], [-2.0, 0.0, 0.0]])
    np.testing.assert_allclose(envs.unit_circle(x), [[0.6, 0.8, 1.5], [0.6, 0.8, -2.0], [-1.0, 0.0, 0.0]])
    np.testing.assert_allclose(envs.unit_circle(x[0]), [0.6, 0.8, 1.5])  # a single observation too
    out = envs.unit_circle([0.0, 0.0, 2.0])  # the origin has no angle: finite, not nan
    assert np.all(np.isfinite(out)) and out[2] == 2.0


def test_check_noise():
    assert envs.check_noise((0.6, 1)) == (0.6, 1.0)
    assert envs.check_noise([0.7, 0.7]) == (0.7, 0.7)
    with pytest.raises(ValueError, match=r"noise must satisfy 0 < low <= high, got \(1.0, 0.5\)"):
        envs.check_noise((1.0, 0.5))
    with pytest.raises(ValueError, match="noise must be a \\(low, high\\) pair of numbers"):
        envs.check_noise((0.6, 0.8, 1.0))
    with pytest.raises(ValueError, match="noise must satisfy"):
        envs.check_noise((float("nan"), 1.0))
    assert envs.check_noise((0.6, 1.0, "component")) == (0.6, 1.0, "component")
    assert envs.check_noise((0.6, 1.0, "observation")) == (0.6, 1.0)
    with pytest.raises(ValueError, match="noise kind must be one of observation, component"):
        envs.check_noise((0.6, 1.0, "sideways"))


def test_noise_of_one_ratio_per_component_moves_the_reading_off_the_circle_in_angle_too():
    clean, per_obs, per_comp = (envs.make_pendulum(noise=n) for n in (None, (0.6, 1.0), (0.6, 1.0, "component")))
    c, _ = clean.reset(seed=4)
    o, _ = per_obs.reset(seed=4)
    p, _ = per_comp.reset(seed=4)
    assert np.arctan2(o[1], o[0]) == pytest.approx(np.arctan2(c[1], c[0]), abs=1e-6)  # one ratio: angle kept
    ratios = p / c
    assert np.all((0.6 <= ratios) & (ratios <= 1.0)) and np.ptp(ratios) > 1e-3  # a ratio each


def test_constants_are_gymnasiums():
    import gymnasium as gym

    base = gym.make("Pendulum-v1").unwrapped
    assert (envs.MAX_TORQUE, envs.MAX_SPEED, envs.DT, envs.G, envs.M, envs.L) == \
        (base.max_torque, base.max_speed, base.dt, base.g, base.m, base.l)
    np.testing.assert_array_equal(envs.GOAL_OBS, [1.0, 0.0, 0.0])


def test_angle_helpers_round_trip():
    th = np.linspace(-np.pi + 1e-9, np.pi - 1e-9, 11)
    back, thd = envs.obs_to_state(envs.state_to_obs(th, 0.5))
    np.testing.assert_allclose(back, th, atol=1e-12)
    assert envs.angle_normalize(np.pi + 0.1) == pytest.approx(-np.pi + 0.1)

