"""The data DKRC learns from (dkrc_lib.learn.transitions)."""

import numpy as np
import pytest

from dkrc_lib import envs
from dkrc_lib.learn import transitions
from dkrc_lib.learn.transitions import Transitions, collect_transitions


def test_collected_data_follow_the_environment():
    data = collect_transitions(40, 20, seed=3)
    assert data.obs.shape == (2, 21, 3) and data.u.shape == (2, 20, 1) and data.n == 40
    th, thd = envs.obs_to_state(data.obs[:, :-1])
    th1, thd1 = envs.pendulum_step(th, thd, data.u[..., 0])
    np.testing.assert_allclose(envs.state_to_obs(th1, thd1), data.obs[:, 1:], atol=1e-12)
    assert np.abs(data.u).max() <= 2.0
    assert np.array_equal(data.u, data.u.astype(np.float32))  # the torques as the environment applied them


def test_collection_is_seeded():
    data = collect_transitions(40, 20, seed=3)
    np.testing.assert_array_equal(collect_transitions(40, 20, seed=3).obs, data.obs)  # same seed, same data
    assert not np.array_equal(collect_transitions(40, 20, seed=4).obs, data.obs)


def test_uniform_starts_cover_the_state_space_and_reset_starts_do_not():
    uni = collect_transitions(400, 2, seed=0, starts="uniform")
    res = collect_transitions(400, 2, seed=0, starts="reset")
    assert np.abs(uni.obs[:, 0, 2]).max() > 6.0  # thetadot ~ U[-8, 8]
    assert np.abs(res.obs[:, 0, 2]).max() <= 1.0  # Gymnasium's reset: thetadot ~ U[-1, 1]


def test_collection_refuses_bad_arguments():
    with pytest.raises(ValueError, match=r"n \(45\) must be a multiple of episode_steps \(20\)"):
        collect_transitions(45, 20, seed=0)
    with pytest.raises(ValueError, match="unknown starts 'everywhere'"):
        collect_transitions(40, 20, seed=0, starts="everywhere")
    with pytest.raises(ValueError, match="seed must be an integer >= 0"):
        collect_transitions(40, 20, seed=-1)
    with pytest.raises(ValueError, match="episode_steps must be an integer >= 1"):
        collect_transitions(40, 0, seed=0)


def test_transitions_refuse_inconsistent_shapes():
    with pytest.raises(ValueError, match=r"obs must be \(E, T\+1, d\) and u \(E, T, m\)"):
        Transitions(np.zeros((2, 5, 3)), np.zeros((2, 5, 1)))
    with pytest.raises(ValueError, match=r"obs must be \(E, T\+1, d\)"):
        Transitions(np.zeros((2, 5, 3)), np.zeros((3, 4, 1)))  # episodes do not match
    lander_like = Transitions(np.zeros((2, 5, 8)), np.zeros((2, 4, 2)))  # any d and m
    assert [a.shape for a in lander_like.pairs()] == [(8, 8), (8, 2), (8, 8)]


def test_pairs_flatten_the_episodes_in_order():
    obs = np.arange(2 * 4 * 3, dtype=float).reshape(2, 4, 3)
    u = np.arange(2 * 3, dtype=float).reshape(2, 3, 1)
    x0, u0, x1 = Transitions(obs, u).pairs()
    np.testing.assert_array_equal(x0, np.concatenate([obs[0, :3], obs[1, :3]]))
    np.testing.assert_array_equal(x1, np.concatenate([obs[0, 1:], obs[1, 1:]]))
    np.testing.assert_array_equal(u0[:, 0], [0, 1, 2, 3, 4, 5])


def test_split_is_by_whole_episodes():
    data = collect_transitions(200, 10, seed=1)  # 20 episodes
    train, val = data.split(0.2, seed=1)
    assert val.u.shape[0] == 4 and train.u.shape[0] == 16
    episodes = {tuple(e.ravel()) for e in data.obs}
    seen = [tuple(e.ravel()) for e in np.concatenate([train.obs, val.obs])]
    assert len(seen) == len(set(seen)) == 20 and set(seen) == episodes  # each episode in exactly one part
    t2, v2 = data.split(0.2, seed=1)
    np.testing.assert_array_equal(v2.obs, val.obs)  # seeded
    assert data.split(0.01, seed=1)[1].u.shape[0] == 1  # at least one validation episode


def test_split_and_collection_use_distinct_random_streams():
    assert transitions._SPLIT_SALT != transitions._COLLECT_SALT
    n_ep = 20
    obs = np.arange(n_ep, dtype=float)[:, None, None] * np.ones((n_ep, 2, 3))  # episode e holds the value e
    data = Transitions(obs, np.zeros((n_ep, 1, 1)))
    for seed in range(5):
        train, val = data.split(0.5, seed)
        order = np.concatenate([val.obs[:, 0, 0], train.obs[:, 0, 0]]).astype(int)
        collect_stream = np.random.default_rng([seed, transitions._COLLECT_SALT]).permutation(n_ep)
        assert not np.array_equal(order, collect_stream)
        np.testing.assert_array_equal(order, np.random.default_rng([seed, transitions._SPLIT_SALT]).permutation(n_ep))
