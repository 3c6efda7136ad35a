import numpy as np
import pytest
import torch

from dkrc_lib import artifacts, controllers, ddpg, rollouts


def test_soft_update_is_the_papers_formula():
    a, b = torch.nn.Linear(2, 2), torch.nn.Linear(2, 2)
    before = [p.detach().clone() for p in b.parameters()]
    ddpg._soft_update(b, a, 0.1)
    for new, old, src in zip(b.parameters(), before, a.parameters()):
        torch.testing.assert_close(new, 0.1 * src + 0.9 * old)


def test_replay_buffer_wraps_around():
    buf = ddpg.ReplayBuffer(3)
    for i in range(5):
        buf.add(np.full(3, i), [i], i, np.full(3, i + 1))
    assert buf.size == 3
    assert sorted(buf.r[:, 0].tolist()) == [2.0, 3.0, 4.0]
    x, u, r, x1 = buf.sample(8, np.random.default_rng(0))
    assert x.shape == (8, 3) and torch.all(x1[:, 0] == x[:, 0] + 1)


def test_tiny_training_is_deterministic_and_round_trips(tmp_path):
    cfg = ddpg.DDPGConfig(total_steps=300, learning_starts=100, batch_size=16, hidden=(16, 16), eval_every=150, eval_games=1)
    p1 = ddpg.train_ddpg(cfg, seed=2)
    p2 = ddpg.train_ddpg(cfg, seed=2)
    obs = np.array([0.0, 1.0, 0.5], dtype=np.float32)
    np.testing.assert_array_equal(p1.act(obs), p2.act(obs))  # same seed, same numbers
    assert p1.history["eval_steps"] == [150, 300] and len(p1.history["episode_returns"]) == 1
    assert abs(p1.act(obs)[0]) <= 2.0
    stem = p1.save(tmp_path / "p")
    back = ddpg.DDPGPolicy.load(stem, cfg=cfg, seed=2)
    np.testing.assert_array_equal(back.act(obs), p1.act(obs))
    with pytest.raises(artifacts.ArtifactError, match="config"):
        ddpg.DDPGPolicy.load(stem, cfg=cfg.replace(gamma=0.99))


@pytest.mark.parametrize("field, value", [("total_steps", 0), ("gamma", 1.0), ("tau", 0.0), ("noise", "pink"), ("critic_lr", -1.0), ("learning_starts", -1)])
def test_config_refuses_bad_values(field, value):
    with pytest.raises(ValueError):
        ddpg.DDPGConfig(**{field: value})


def test_sb3_actor_copy_acts_like_sb3():
    import gymnasium as gym
    from stable_baselines3 import DDPG

    from dkrc_lib import sb3

    model = DDPG("MlpPolicy", gym.make("Pendulum-v1"), policy_kwargs={"net_arch": [400, 300]}, seed=0, device="cpu")
    actor = sb3.actor_from_sb3(model)
    policy = ddpg.DDPGPolicy(actor, ddpg.DDPGConfig(), {}, 0.0, 0)
    for obs in np.random.default_rng(0).uniform(-1, 1, size=(5, 3)).astype(np.float32):
        expected, _ = model.predict(obs, deterministic=True)
        np.testing.assert_allclose(policy.act(obs), expected, atol=1e-5)


def test_ddpg_controllers_load_and_train_once(data_dir):
    c = controllers.load("ddpg", "quick", 0)
    assert c.train_samples == 600 and (data_dir / "artifacts" / "quick" / "ddpg-paper-seed0.json").exists()
    again = controllers.load("ddpg", "quick", 0)
    obs = np.array([1.0, 0.0, 0.0], dtype=np.float32)
    np.testing.assert_array_equal(c.act(obs), again.act(obs))
    with pytest.raises(ValueError, match="variant"):
        controllers.load_ddpg("td3", "quick", 0)
