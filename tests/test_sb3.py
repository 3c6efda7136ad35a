"""stable-baselines3 DDPG with rl-zoo's settings (dkrc_lib.learn.sb3)."""

import numpy as np
import pytest

from dkrc_lib import artifacts
from dkrc_lib.learn import ddpg, sb3
from dkrc_lib.learn.actor import ActorPolicy

TINY = sb3.SB3Config(total_steps=64, learning_starts=32, batch_size=16, buffer_size=1000, eval_every=64,
                     eval_games=1, net_arch=(8, 8))


def test_sb3_actor_copy_acts_like_sb3():
    import gymnasium as gym
    from stable_baselines3 import DDPG

    model = DDPG("MlpPolicy", gym.make("Pendulum-v1"), policy_kwargs={"net_arch": [400, 300]}, seed=0, device="cpu")
    actor = sb3.actor_from_sb3(model)
    policy = ActorPolicy(actor, ddpg.DDPGConfig(), {}, 0.0, 0)
    for obs in np.random.default_rng(0).uniform(-1, 1, size=(5, 3)).astype(np.float32):
        expected, _ = model.predict(obs, deterministic=True)
        np.testing.assert_allclose(policy.act(obs), expected, atol=1e-5)


@pytest.fixture(scope="module")
def tiny_sb3_policy():
    return sb3.train_sb3_ddpg(TINY, seed=0)


def test_tiny_sb3_training_round_trips(tiny_sb3_policy, tmp_path):
    policy = tiny_sb3_policy
    assert policy.cfg is TINY and policy.train_samples == 64
    assert policy.history["eval_steps"] == [64] and len(policy.history["eval_returns"]) == 1
    stem = policy.save(tmp_path / "sb3")
    back = ActorPolicy.load(stem, cfg=TINY, seed=0)
    assert back.cfg == TINY and isinstance(back.cfg, sb3.SB3Config)
    obs = np.array([0.0, 1.0, 0.5], dtype=np.float32)
    np.testing.assert_array_equal(back.act(obs), policy.act(obs))


@pytest.mark.parametrize("change", [{"gamma": 0.99}, {"noise_std": 0.2}, {"learning_rate": 1e-4}, {"tau": 0.01},
                                    {"net_arch": (8, 4)}])
def test_an_sb3_artifact_is_refused_under_another_config(tiny_sb3_policy, tmp_path, change):
    stem = tiny_sb3_policy.save(tmp_path / "sb3")
    with pytest.raises(artifacts.ArtifactError, match="config is"):
        ActorPolicy.load(stem, cfg=TINY.replace(**change))


def test_an_sb3_artifact_is_refused_as_a_paper_ddpg(tiny_sb3_policy, tmp_path):
    stem = tiny_sb3_policy.save(tmp_path / "sb3")
    with pytest.raises(artifacts.ArtifactError, match="config_class is 'SB3Config', expected 'DDPGConfig'"):
        ActorPolicy.load(stem, cfg=ddpg.DDPGConfig())


def test_action_noise_std_is_the_configs_not_doubled(monkeypatch):
    from stable_baselines3.common import noise

    made = []
    real = noise.NormalActionNoise

    def recording(mean, sigma):
        made.append((np.array(mean), np.array(sigma)))
        return real(mean, sigma)

    monkeypatch.setattr(noise, "NormalActionNoise", recording)
    sb3.train_sb3_ddpg(TINY.replace(noise_std=0.1, total_steps=32, eval_every=32), seed=0)
    (mean, sigma), = made
    np.testing.assert_array_equal(mean, [0.0])
    np.testing.assert_array_equal(sigma, [0.1])  # SB3 adds it in its scaled space [-1, 1]


def test_train_refuses_a_ddpg_config():
    with pytest.raises(TypeError, match="cfg must be an SB3Config, got DDPGConfig"):
        sb3.train_sb3_ddpg(ddpg.DDPGConfig(), seed=0)


def test_the_lander_ppo_config_is_rl_zoos_and_refuses_partial_rollouts():
    cfg = sb3.SB3LanderConfig()
    assert (cfg.n_envs, cfg.n_steps, cfg.batch_size, cfg.gae_lambda, cfg.gamma, cfg.n_epochs, cfg.ent_coef) == \
        (16, 1024, 64, 0.98, 0.999, 4, 0.01)
    assert cfg.env == "lander" and "env" not in cfg.to_dict()
    with pytest.raises(ValueError, match="total_steps must be a multiple of n_envs \\* n_steps = 16384"):
        sb3.SB3LanderConfig(total_steps=20_000)
    actor = cfg.make_actor()
    out = actor(__import__("torch").full((8,), 100.0))
    assert out.shape == (2,) and float(out.abs().max()) <= 1.0
    with pytest.raises(TypeError, match="cfg must be an SB3LanderConfig"):
        sb3.train_sb3_lander(sb3.SB3Config(), seed=0)


def test_training_writes_no_log_folders(monkeypatch, tmp_path):
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # SB3's default logger writes here
    sb3.train_sb3_ddpg(TINY, seed=1)
    assert list(tmp_path.glob("SB3-*")) == []


def test_the_paper_configuration_is_the_papers_ddpg_table_and_sb3_keeps_its_two_rates_and_ou_noise(monkeypatch):
    from stable_baselines3.common import noise

    from dkrc_lib import recipes

    paper, cfg = recipes.ddpg_config("paper"), recipes.sb3_paper_config("paper")
    assert (cfg.total_steps, cfg.gamma, cfg.buffer_size, cfg.batch_size, cfg.tau, cfg.learning_rate,
            cfg.critic_learning_rate, cfg.net_arch, cfg.noise, cfg.noise_std, cfg.ou_theta, cfg.learning_starts) == \
        (paper.total_steps, paper.gamma, paper.buffer_size, paper.batch_size, paper.tau, paper.actor_lr,
         paper.critic_lr, paper.hidden, paper.noise, paper.noise_sigma, paper.ou_theta, paper.learning_starts)
    assert cfg.critic_learning_rate == 10 * cfg.learning_rate  # the paper's table: 1e-2 and 1e-3
    made = []
    real = noise.OrnsteinUhlenbeckActionNoise

    def recording(mean, sigma, theta, dt):
        made.append(real(mean, sigma, theta=theta, dt=dt))
        return made[-1]

    monkeypatch.setattr(noise, "OrnsteinUhlenbeckActionNoise", recording)
    tiny = TINY.replace(critic_learning_rate=1e-2, noise="ou", noise_std=0.2, total_steps=48, eval_every=48)
    policy = sb3.train_sb3_ddpg(tiny, seed=0)
    (ou,) = made
    assert (ou._theta, float(ou._sigma[0]), ou._dt) == (0.15, 0.2, 1.0)  # one step of the process per env step
    assert ou.noise_prev.shape == (1,) and policy.train_samples == 48
    with pytest.raises(ValueError, match="noise"):
        TINY.replace(noise="pink")
    with pytest.raises(ValueError, match="critic_learning_rate"):
        TINY.replace(critic_learning_rate=-1.0)


def test_the_critic_learns_at_its_own_rate():
    from stable_baselines3 import DDPG

    seen = {}
    original = DDPG.train

    def spy(self, gradient_steps, batch_size=100):
        original(self, gradient_steps, batch_size)
        seen["actor"] = self.actor.optimizer.param_groups[0]["lr"]
        seen["critic"] = self.critic.optimizer.param_groups[0]["lr"]

    DDPG.train = spy
    try:
        sb3.train_sb3_ddpg(TINY.replace(learning_rate=1e-3, critic_learning_rate=1e-2, total_steps=40,
                                        eval_every=40), seed=0)
    finally:
        DDPG.train = original
    assert seen == {"actor": 1e-3, "critic": 1e-2}
