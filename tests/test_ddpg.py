"""DDPG as the paper states it (dkrc_lib.learn.ddpg)."""

import numpy as np
import pytest
import torch

from dkrc_lib import artifacts, recipes, registry, trained
from dkrc_lib.learn.actor import ActorPolicy
from dkrc_lib.learn import ddpg



def test_soft_update_is_the_papers_formula():
    a, b = torch.nn.Linear(2, 2), torch.nn.Linear(2, 2)
    before = [p.detach().clone() for p in b.parameters()]
    ddpg._soft_update(list(b.parameters()), list(a.parameters()), 0.1)
    for new, old, src in zip(b.parameters(), before, a.parameters()):
        torch.testing.assert_close(new, 0.1 * src + 0.9 * old)


def test_replay_buffer_wraps_around():
    buf = ddpg.ReplayBuffer(3)
    for i in range(5):
        buf.add(np.full(3, i), [i], i, np.full(3, i + 1))
    assert buf.size == 3
    assert sorted(buf.r[:, 0].tolist()) == [2.0, 3.0, 4.0]
    x, u, r, x1 = buf.sample(8, np.random.default_rng(0))
    assert x.shape == (8, 3) and torch.all(x1[:, 0] == x[:, 0] + 1) and torch.all(r[:, 0] == x[:, 0])


def test_ou_noise_follows_its_recursion_and_resets():
    n = ddpg.OUNoise(sigma=0.2, theta=0.15, rng=np.random.default_rng(0))
    draws = np.random.default_rng(0).normal(size=3)
    expected, state = [], 0.0
    for d in draws:
        state = state - 0.15 * state + 0.2 * d
        expected.append(state)
    np.testing.assert_allclose([n(), n(), n()], expected)
    n.reset()
    assert n.state == 0.0


def test_actor_and_critic_shapes():
    actor, critic = ddpg.Actor((8, 4)), ddpg.Critic((8, 4))
    x = torch.zeros(5, 3)
    a = actor(x)
    assert a.shape == (5, 1) and torch.all(a.abs() <= 1)
    assert critic(x, a).shape == (5, 1)


def test_tiny_training_is_deterministic_and_round_trips(tmp_path):
    cfg = ddpg.DDPGConfig(total_steps=300, learning_starts=100, batch_size=16, hidden=(16, 16), eval_every=150,
                          eval_games=1)
    p1 = ddpg.train_ddpg(cfg, seed=2)
    p2 = ddpg.train_ddpg(cfg, seed=2)
    obs = np.array([0.0, 1.0, 0.5], dtype=np.float32)
    np.testing.assert_array_equal(p1.act(obs), p2.act(obs))  # same seed, same numbers
    assert p1.act(obs)[0] != ddpg.train_ddpg(cfg, seed=3).act(obs)[0]
    assert p1.history["eval_steps"] == [150, 300] and p1.history["episode_steps"] == [200]
    assert len(p1.history["critic_loss"]) == 2 and all(np.isfinite(p1.history["critic_loss"]))
    assert abs(p1.act(obs)[0]) <= 2.0 and p1.train_samples == 300
    stem = p1.save(tmp_path / "p")
    back = ActorPolicy.load(stem, cfg=cfg, seed=2)
    np.testing.assert_array_equal(back.act(obs), p1.act(obs))
    assert back.cfg == cfg and back.history == p1.history
    with pytest.raises(artifacts.ArtifactError, match="config is"):
        ActorPolicy.load(stem, cfg=cfg.replace(gamma=0.99))
    with pytest.raises(artifacts.ArtifactError, match="seed is 2, expected 0"):
        ActorPolicy.load(stem, cfg=cfg, seed=0)


def test_policy_acts_with_twice_the_actor_and_refuses_bad_observations():
    actor = ddpg.Actor((4,))
    with torch.no_grad():
        for p in actor.parameters():
            p.zero_()
        actor.net[-2].bias.fill_(0.5)  # tanh(0.5) whatever the observation
    policy = ActorPolicy(actor, ddpg.DDPGConfig(), {}, 0.0, 0)
    out = policy.act(np.array([1.0, 0.0, 0.0]))
    assert out.dtype == np.float32 and out.shape == (1,)
    assert out[0] == pytest.approx(2 * np.tanh(0.5), rel=1e-6)
    with pytest.raises(ValueError, match=r"expected an observation of shape \(3,\), got \(2,\)"):
        policy.act(np.zeros(2))


def test_ddpg_controllers_load_and_train_once(tiny_profile, data_dir, monkeypatch):
    c = registry.load("ddpg", "tiny", 0)
    assert c.name == "ddpg" and c.train_samples == 100
    assert trained.model_files("ddpg", "tiny", 0)[0].exists()
    assert c.cfg == recipes.ddpg_config("tiny") and c.cfg.learning_starts == 50
    monkeypatch.setattr(ddpg, "train_ddpg", lambda *a, **k: pytest.fail("retrained an existing artifact"))
    again = registry.load("ddpg", "tiny", 0)
    obs = np.array([1.0, 0.0, 0.0], dtype=np.float32)
    np.testing.assert_array_equal(c.act(obs), again.act(obs))
    with pytest.raises(ValueError, match="unknown model 'td3'"):
        trained.load_model("td3", "tiny", 0)


def test_the_lander_config_is_the_paper_table_on_another_environment():
    paper_cfg, lander_cfg = ddpg.DDPGConfig(), ddpg.LanderDDPGConfig()
    assert lander_cfg.to_dict() == paper_cfg.to_dict()  # the environment is the class, not a field
    assert "env" not in paper_cfg.to_dict() and (paper_cfg.env, lander_cfg.env) == ("pendulum", "lander")
    actor = ddpg.Actor((8, 8), obs_dim=8, act_dim=2)
    policy = ActorPolicy(actor, lander_cfg, {}, 0.0, 0)
    out = policy.act(np.zeros(8, np.float32))
    assert out.shape == (2,) and out.dtype == np.float32 and np.all(np.abs(out) <= 1)
    with pytest.raises(ValueError, match=r"expected an observation of shape \(8,\), got \(3,\)"):
        policy.act(np.zeros(3))


def test_ddpg_trains_on_the_lander_without_bootstrapping_through_the_end():
    cfg = ddpg.LanderDDPGConfig(total_steps=120, learning_starts=60, eval_every=120, eval_games=1,
                                hidden=(16, 16), batch_size=16)
    policy = ddpg.train_ddpg(cfg, seed=0)
    assert policy.history["eval_steps"] == [120] and len(policy.history["episode_returns"]) >= 1
    again = ddpg.train_ddpg(cfg, seed=0)
    obs = np.zeros(8, np.float32)
    np.testing.assert_array_equal(policy.act(obs), again.act(obs))  # same seed, same policy


def test_plain_forward_is_the_modules_forward_bit_for_bit():
    torch.manual_seed(0)
    x = torch.randn(16, 3)
    for net in (ddpg.Actor((8, 6)).net, ddpg.Critic((8, 6), obs_dim=2).net):
        assert torch.equal(ddpg._forward(ddpg._layers(net), x), net(x))
    with pytest.raises(TypeError, match="no plain forward for Sigmoid"):
        ddpg._layers(torch.nn.Sequential(torch.nn.Sigmoid()))


def test_adam_on_given_gradients_is_torchs_fused_adam_bit_for_bit():
    torch.manual_seed(0)
    a, b = ddpg.Actor((8, 6)), ddpg.Actor((8, 6))
    b.load_state_dict(a.state_dict())
    reference = torch.optim.Adam(a.parameters(), lr=1e-2, fused=True)
    ours = ddpg._Adam(list(b.parameters()), lr=1e-2)
    for _ in range(5):
        x = torch.randn(16, 3)
        reference.zero_grad()
        (a(x) ** 2).mean().backward()
        reference.step()
        ours.step(torch.autograd.grad((b(x) ** 2).mean(), ours.params))
    for p, q in zip(a.parameters(), b.parameters()):
        assert torch.equal(p, q)
