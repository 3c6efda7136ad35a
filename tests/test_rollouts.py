"""Playing games (dkrc_lib.evaluate.rollouts)."""

import numpy as np
import pytest

from dkrc_lib import envs, registry
from dkrc_lib.evaluate import rollouts


def _constant(u):
    return lambda obs: np.array([u], dtype=np.float32)


def test_rollout_records_the_environments_game():
    tr = rollouts.rollout(_constant(0.5), 0.3, -0.2, steps=30)
    th, thd = 0.3, -0.2
    for t in range(30):
        assert (tr.theta[t], tr.thetadot[t]) == pytest.approx((th, thd), abs=1e-12)
        assert tr.cost[t] == pytest.approx(float(envs.pendulum_cost(th, thd, np.float32(0.5))), rel=1e-6)
        th, thd = envs.pendulum_step(th, thd, np.float32(0.5))
    np.testing.assert_allclose(tr.obs, envs.state_to_obs(tr.theta, tr.thetadot), atol=1e-6)
    np.testing.assert_array_equal(tr.u, 0.5)
    assert tr.ret == pytest.approx(-tr.cost.sum()) and tr.act_seconds.shape == (30,)
    np.testing.assert_allclose(tr.theta_wrapped, envs.angle_normalize(tr.theta))
    # the state after the last step is kept: what the environment's update gives from the last one
    assert tuple(tr.states[-1]) == pytest.approx((th, thd), abs=1e-12)
    np.testing.assert_allclose(tr.executed()[:-1], envs.state_to_obs(tr.theta, tr.thetadot))
    np.testing.assert_allclose(tr.observations[-1], tr.last_obs)
    assert tr.system == "pendulum" and tr.steps == 30 and not tr.terminated


def test_rollout_clips_the_torque_it_records():
    tr = rollouts.rollout(_constant(5.0), 0.0, 0.0, steps=3)
    np.testing.assert_array_equal(tr.u, 2.0)


def test_rollout_resets_the_controller_and_refuses_bad_input():
    class Counter:
        resets = 0

        def reset(self):
            self.resets += 1

        def act(self, obs):
            return np.zeros(1, dtype=np.float32)

    c = Counter()
    rollouts.rollout(c, 0.0, 0.0, steps=2)
    assert c.resets == 1
    with pytest.raises(ValueError, match="steps must be an integer >= 1, got 0"):
        rollouts.rollout(c, 0.0, 0.0, steps=0)
    with pytest.raises(ValueError, match="give both theta0 and thetadot0, or neither"):
        rollouts.rollout(c, 0.0, None)
    with pytest.raises(TypeError, match="a controller needs an act"):
        rollouts.rollout(object(), 0.0, 0.0)
    with pytest.raises(FloatingPointError, match=r"controller returned \[nan\] at step 0"):
        rollouts.rollout(_constant(np.nan), 0.0, 0.0)
    with pytest.raises(TypeError, match=r"record_plans needs a controller with planned_obs\(\)"):
        rollouts.rollout(c, 0.0, 0.0, record_plans=True)
    with pytest.raises(ValueError, match="noise applies only to an environment made here"):
        rollouts.rollout(c, 0.0, 0.0, env=envs.make_pendulum(), noise=(0.6, 1.0))


def test_random_starts_are_the_same_games_for_every_controller():
    assert rollouts.random_starts(5, 7) == rollouts.random_starts(5, 7)
    assert rollouts.random_starts(5, 7) != rollouts.random_starts(5, 8)
    assert rollouts.random_starts(3, 7) == rollouts.random_starts(5, 7)[:3]
    a = rollouts.rollout(_constant(0.0), seed=rollouts.random_starts(1, 7)[0], steps=5)
    b = rollouts.rollout(_constant(1.0), seed=rollouts.random_starts(1, 7)[0], steps=5)
    assert (a.theta[0], a.thetadot[0]) == (b.theta[0], b.thetadot[0])


def test_evaluate_summarises_the_games():
    c = registry.load("el-lqr", "quick")
    res = rollouts.evaluate(c, 3, seed=7)
    again = rollouts.evaluate(registry.load("el-lqr", "quick"), 3, seed=7)
    np.testing.assert_array_equal(res["returns"], again["returns"])
    assert res["episodes"] == 3 and res["seed"] == 7 and len(res["games"]) == 3
    np.testing.assert_allclose(res["returns"], [t.ret for t in res["games"]])
    assert res["mean"] == pytest.approx(res["returns"].mean())
    assert res["success_rate"] == pytest.approx(np.mean([t.success for t in res["games"]]))
    starts = rollouts.random_starts(3, 7)
    np.testing.assert_allclose(res["games"][1].theta[0], rollouts.rollout(c, seed=starts[1], steps=1).theta[0])
    with pytest.raises(ValueError, match="episodes must be an integer >= 1"):
        rollouts.evaluate(c, 0)


def test_noise_reaches_the_controller_but_not_the_state():
    seen = []

    def record(obs):
        seen.append(np.array(obs))
        return np.zeros(1, dtype=np.float32)

    tr = rollouts.rollout(record, 0.5, 0.0, steps=10, noise=(0.6, 0.6))
    np.testing.assert_allclose(np.array(seen), 0.6 * envs.state_to_obs(tr.theta, tr.thetadot), rtol=1e-5)
