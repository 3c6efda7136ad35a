"""The Lunar Lander: the wrapper, the generic DKRC, the controllers (dkrc_lib.envs.lander,
dkrc_lib.control.lander, the registry's lander names)."""

import numpy as np
import pytest
import torch

from dkrc_lib import envs, registry, trained
from dkrc_lib.control import lander, task
from dkrc_lib.evaluate import analysis, rollouts
from dkrc_lib.learn import dkrc
from dkrc_lib.learn.transitions import Transitions, collect_lander_transitions, lander_windows

LANDER_NAMES = ["lander-dkrc-faithful-mpc", "lander-dkrc-mpc", "lander-dkrc-linear-mpc", "lander-heuristic",
                "lander-ddpg", "lander-sb3"]



@pytest.fixture
def tiny_lander(tiny_profile, monkeypatch):
    """The tiny profile with lander budgets small enough for unit tests."""
    from dkrc_lib import profiles

    tiny = tiny_profile.replace(lander_games=12, lander_faithful_games=8, lander_bilinear_steps=3,
                                lander_dkrc_epochs=1, lander_ddpg_steps=80, lander_sb3_steps=16_384,
                                lander_eval_games=1)
    monkeypatch.setitem(profiles.PROFILES, "tiny", tiny)
    return tiny


# -- the wrapper ---------------------------------------------------------------------------------
def test_make_lander_is_continuous_and_seeded():
    env = envs.make_lander()
    assert env.unwrapped.continuous and env.spec.id == "LunarLander-v3"
    assert env.observation_space.shape == (8,) and env.action_space.shape == (2,)
    assert env.spec.max_episode_steps == envs.LANDER_MAX_STEPS
    a, b = envs.make_lander(seed=3), envs.make_lander(seed=3)
    oa, _ = a.reset()
    ob, _ = b.reset()
    np.testing.assert_array_equal(oa, ob)  # the first reset without a seed continues seed 3's stream
    oc, _ = envs.make_lander(seed=4).reset()
    assert not np.array_equal(oa, oc)
    act = np.array([0.7, -0.8], np.float32)
    for _ in range(20):
        ra, rb = a.step(act), b.step(act)
        np.testing.assert_array_equal(ra[0], rb[0])
        assert ra[1] == rb[1]


def test_lander_noise_multiplies_every_observation():
    clean, noisy = envs.make_lander(), envs.make_lander(noise=(0.6, 1.0))
    c, _ = clean.reset(seed=5)
    n, _ = noisy.reset(seed=5)
    ratio = n[np.abs(c) > 1e-6] / c[np.abs(c) > 1e-6]
    assert np.allclose(ratio, ratio[0], rtol=1e-5) and 0.6 <= ratio[0] <= 1.0
    again, _ = envs.make_lander(noise=(0.6, 1.0)).reset(seed=5)
    np.testing.assert_array_equal(n, again)


@pytest.mark.parametrize("kwargs, match", [
    ({"seed": -1}, "seed must be an integer >= 0"),
    ({"seed": 1.5}, "seed must be an integer"),
    ({"noise": (1.0, 0.5)}, "noise must satisfy 0 < low <= high"),
    ({"noise": "loud"}, "noise must be a"),
])
def test_make_lander_refuses_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        envs.make_lander(**kwargs)


def test_engine_power_is_the_environments_actuator_map():
    p = envs.engine_power(np.array([[-0.3, 0.4], [0.0, 0.5], [0.2, -0.7], [1.0, 1.0]]))
    np.testing.assert_allclose(p, [[0, 0], [0, 0], [0.6, -0.7], [1.0, 1.0]])
    np.testing.assert_allclose(envs.fuel_cost([1.0, 1.0]), 0.33)
    for u in ([-1, 0], [0, 0], [0.3, -0.6], [1, 1], [-0.6, 0.2]):
        a = envs.actions_from_inputs(u)
        assert a.dtype == np.float32 and a.shape == (2,) and np.all(np.abs(a) <= 1)
    np.testing.assert_array_equal(envs.actions_from_inputs([-1, 0.1]), [-1, 0])  # engines off
    np.testing.assert_allclose(envs.model_inputs(envs.actions_from_inputs([0.4, -0.8])), [0.4, -0.8], atol=1e-6)


def test_landed_needs_rest_between_the_flags():
    g = rollouts.rollout(lander.HeuristicLander(), seed=3, system="lander")
    assert g.landed and g.success and g.terminated and not g.crashed and g.ret > 200
    assert g.steps < envs.LANDER_MAX_STEPS and g.observations.shape == (g.steps + 1, 8)
    np.testing.assert_array_equal(g.executed(), g.observations)
    falls = rollouts.rollout(lambda obs: np.array([-1.0, 0.0], np.float32), seed=3, system="lander")  # a crash
    assert falls.terminated and not falls.landed and falls.crashed and falls.ret < 0 and falls.fuel == 0.0
    with pytest.raises(AttributeError, match="lander game has no theta"):
        _ = g.theta
    with pytest.raises(ValueError, match="only the pendulum has an exact initial state"):
        rollouts.rollout(lander.HeuristicLander(), 0.1, 0.0, system="lander")
    env = envs.make_lander()
    env.reset(seed=0)
    assert not envs.landed(env, terminated=False)


def test_lander_data_are_windows_of_the_exploratory_games():
    games = envs.explore(3, seed=0)
    assert all(len(x) == len(a) + 1 and a.shape[1] == 2 for x, a in games)
    assert all(np.all(np.abs(a) <= 1) for _, a in games)
    data = lander_windows(games, window=20, tail=3)
    expected = sum((len(a) - 3) // 20 for _, a in games)
    assert data.obs.shape == (expected, 21, 7) and data.u.shape == (expected, 20, 2)
    np.testing.assert_array_equal(data.obs[..., 6], 1.0)  # the constant coordinate
    np.testing.assert_array_equal(data.obs[0], envs.flight_obs(games[0][0][:21]))
    raw = collect_lander_transitions(3, seed=0, coding="raw")
    assert raw.obs.shape[2] == 8 and raw.n == expected * 20
    with pytest.raises(ValueError, match="unknown coding 'pixels'"):
        lander_windows(games, coding="pixels")
    with pytest.raises(ValueError, match="unknown exploration policy"):
        envs.explore(1, 0, policy="greedy")


# -- the generic DKRC ------------------------------------------------------------------------------
def test_generic_dkrc_recovers_a_linear_system_with_two_inputs():
    rng = np.random.default_rng(0)
    A = np.array([[0.9, 0.1, 0.0], [0.0, 0.95, 0.1], [0.05, 0.0, 0.8]])
    B = np.array([[0.1, 0.0], [0.0, 0.2], [0.3, -0.1]])
    E, T = 30, 20
    x = np.zeros((E, T + 1, 3))
    u = rng.uniform(-1, 1, size=(E, T, 2))
    x[:, 0] = rng.normal(size=(E, 3))
    for t in range(T):
        x[:, t + 1] = x[:, t] @ A.T + u[:, t] @ B.T
    data = Transitions(x, u)
    # the normal equations alone
    x0, u0, x1 = data.pairs()
    A_fit, B_fit = dkrc.fit_lifted_model(x0, u0, x1)
    np.testing.assert_allclose(A_fit, A, atol=1e-8)
    np.testing.assert_allclose(B_fit, B, atol=1e-8)
    # the whole DKRC, the state kept in the lift: its rows of [A, B] are the system's
    cfg = dkrc.DKRCConfig(lift_dim=2, epochs=2, n_transitions=E * T, keep_state=True, batch_size=32)
    model = dkrc.train_dkrc(cfg, seed=0, data=data, goal=np.zeros(3), scale=np.ones(3))
    assert model.A.shape == (5, 5) and model.B.shape == (5, 2) and model.d == 3 and model.m == 2
    np.testing.assert_allclose(model.A[:3, :3], A, atol=1e-6)
    np.testing.assert_allclose(model.A[:3, 3:], 0.0, atol=1e-6)
    np.testing.assert_allclose(model.B[:3], B, atol=1e-6)
    err = dkrc.prediction_error(model, data, [1, 5])
    assert err[1] < 1e-6 and err[5] < 1e-5


def test_generic_dkrc_refuses_a_goal_of_another_size():
    data = Transitions(np.zeros((4, 21, 3)), np.zeros((4, 20, 2)))
    with pytest.raises(ValueError, match="the goal has 8 values, the observations 3"):
        dkrc.train_dkrc(dkrc.DKRCConfig(n_transitions=80), data=data, goal=np.zeros(8), scale=np.ones(8))


def test_the_pendulums_lift_is_unchanged_by_default():
    torch.manual_seed(0)
    lift = dkrc.Lift(dkrc.DKRCConfig())
    assert lift.d == 3 and lift.z_dim == 8
    np.testing.assert_array_equal(lift.x_star.numpy(), envs.GOAL_OBS)
    np.testing.assert_array_equal(lift.scale.numpy(), [1.0, 1.0, 1.0 / envs.MAX_SPEED])


# -- the controllers -----------------------------------------------------------------------------
def test_lander_names_are_registered_and_unknown_ones_refused():
    for name in LANDER_NAMES:
        assert name in registry.names() and registry.CONTROLLERS[name].system == "lander"
    with pytest.raises(ValueError, match="unknown controller 'lander-magic'; choose from .*lander-dkrc-mpc"):
        registry.load("lander-magic")
    with pytest.raises(ValueError, match="takes no setting 'horizon'"):
        registry.load("lander-dkrc-mpc", settings={"horizon": 10})


def test_heuristic_acts_exactly_as_gymnasiums():
    from gymnasium.envs.box2d.lunar_lander import heuristic

    c = registry.load("lander-heuristic", "quick")
    env, ref = envs.make_lander(), envs.make_lander()
    for s in (0, 1):
        obs, _ = env.reset(seed=s)
        ref_obs, _ = ref.reset(seed=s)
        total, ref_total = 0.0, 0.0
        for _ in range(envs.LANDER_MAX_STEPS):
            a = c.act(obs)
            expected = heuristic(ref, ref_obs)
            np.testing.assert_array_equal(a, np.asarray(expected, np.float32))
            obs, r, term, trunc, _ = env.step(a)
            ref_obs, ref_r, ref_term, ref_trunc, _ = ref.step(np.asarray(expected, np.float32))
            total, ref_total = total + r, ref_total + ref_r
            assert (term, trunc) == (ref_term, ref_trunc)
            if term or trunc:
                break
        assert total == ref_total and envs.landed(env, term)


@pytest.mark.parametrize("name", LANDER_NAMES)
def test_every_lander_controller_keeps_its_actions_in_bounds(name, tiny_lander):
    c = registry.load(name, "tiny", 0)
    assert c.name == name
    g = rollouts.rollout(c, seed=11, steps=150, system="lander")
    assert g.actions.dtype == np.float32 and g.actions.shape[1] == 2
    assert np.all(np.abs(g.actions) <= 1.0) and np.all(np.isfinite(g.actions))
    a = c.act(np.zeros(8, np.float32))
    assert a.shape == (2,) and a.dtype == np.float32 and np.all(np.abs(a) <= 1)
    with pytest.raises(ValueError, match=r"shape \(8,\)"):
        c.act(np.zeros(3))
    if registry.CONTROLLERS[name].learned:
        assert c.train_samples > 0
        assert all(p.exists() for p in registry.controller_artifacts(name, "tiny", 0))


def test_lander_artifacts_are_keyed_like_the_others(data_dir):
    stem = trained.model_stem("lander-bilinear", "quick", 2)
    assert stem.parent == data_dir / "artifacts" / "quick" and stem.name.startswith("lander-bilinear-seed2-")
    ppo = trained.model_stem("lander-ppo", "quick", 1)
    assert registry.controller_artifacts("lander-sb3", "quick", 1) == [ppo.with_suffix(".json"),
                                                                       ppo.with_suffix(".safetensors")]
    assert registry.controller_artifacts("lander-heuristic", "quick", 0) == []


def test_dkrc_mpc_plans_start_at_the_measured_state(tiny_lander):
    c = registry.load("lander-dkrc-mpc", "tiny", 0)
    g = rollouts.rollout(c, seed=2, steps=40, record_plans=True, system="lander")
    for t, plan in enumerate(g.plans):  # in flight coordinates x, y, vx, vy, angle, angular velocity
        np.testing.assert_allclose(plan[0], g.obs[t, :6], atol=1e-9)
    gaps = analysis.plan_gap_matrix(g, coords=2)
    assert gaps.shape == (g.steps, task.LANDER_FLIGHT.horizon)
    res = rollouts.evaluate(c, 2, seed=0, system="lander")
    assert set(res) >= {"returns", "successes", "mean", "ci95", "success_rate", "crash_rate", "mean_fuel", "median_ms"}
    assert res["returns"].shape == (2,) and 0 <= res["success_rate"] <= 1
    assert [g.ret for g in res["games"]] == list(res["returns"])


def test_the_reward_is_the_potentials_change_minus_the_fuel_on_recorded_steps():
    from dkrc_lib.models.costs import lander_potential, lander_step_reward

    env = envs.make_lander(seed=3)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(120):
        action = rng.uniform(-1, 1, 2).astype(np.float32)
        nxt, reward, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
        # the environment computes it from the float64 state; the observation is its float32 copy
        assert lander_step_reward(obs, nxt, action) == pytest.approx(reward, abs=2e-3)
        obs, checked = nxt, checked + 1
    assert checked > 50
    assert envs.fuel_cost([-1.0, 0.3]) == 0.0 and envs.fuel_cost([-0.2, -0.5]) == 0.0  # engines off
    assert lander_potential(np.array([0, 0, 0, 0, 0, 0, 1, 1.0])) == 20.0
    with pytest.raises(ValueError, match="expected lander observations of length 8"):
        lander_potential(np.zeros(6))


def test_the_reward_terminal_cost_bounds_minus_the_potential_and_touches_it():
    from dkrc_lib.models import costs

    rng = np.random.default_rng(0)
    for _ in range(20):
        x0 = np.append(rng.normal(scale=0.5, size=6), 1.0)
        W, q = costs.flight_terminal_cost(x0)
        phi = lambda x: -costs.lander_potential(np.concatenate([x[:6], [0.0, 0.0]]))
        r = [max(np.linalg.norm(x0[b]), costs.POTENTIAL_FLOOR) for b in ([0, 1], [2, 3], [4])]
        for x in [x0, *(np.append(rng.normal(scale=0.5, size=6), 1.0) for _ in range(5))]:
            bound = x @ W @ x + q @ x + 50.0 * sum(r)
            assert bound >= phi(x) - 1e-9  # a majoriser of -phi ...
        if min(np.linalg.norm(x0[b]) for b in ([0, 1], [2, 3], [4])) >= costs.POTENTIAL_FLOOR:
            np.testing.assert_allclose(x0 @ W @ x0 + 50.0 * sum(r), phi(x0), rtol=1e-9)  # ... equal at x0
    assert costs.FUEL_SLOPE[0] * 2 == envs.MAIN_FUEL  # 0.3 p_main = 0.15 (u0 + 1)
    with pytest.raises(ValueError, match="flight coordinates of length 7"):
        costs.flight_terminal_cost(np.zeros(8))
