"""stable-baselines3 DDPG with the rl-zoo hyperparameters for Pendulum-v1: what a practitioner would pick.

rl-baselines3-zoo (``hyperparams/ddpg.yml``, Pendulum-v1): gamma 0.98, buffer
200,000, learning_starts 10,000, Gaussian action noise of std 0.1, learning
rate 1e-3, net [400, 300], batch 256 (the library's default), tau 0.005
(default), one gradient step per environment step, 20,000 steps. SB3 adds the
action noise in its scaled action space [-1, 1], so the std is 0.1 there
(0.2 N m of torque).

The same SB3 DDPG configured with the paper's DDPG table (``sb3-ddpg-paper``:
:func:`dkrc_lib.recipes.sb3_paper_config`) checks the book's own implementation of the paper's
DDPG (:mod:`dkrc_lib.learn.ddpg`): the table's discount, buffer, batch, target rate, steps and its
two learning rates (the actor's and the critic's, which SB3 otherwise shares), the same networks
and the same Ornstein-Uhlenbeck noise (``n' = n - theta n + sigma N(0, 1)``, reset at each game).

The trained actor is copied into :class:`dkrc_lib.learn.ddpg.Actor` (the same
Linear-ReLU-Linear-ReLU-Linear-tanh network) and saved as safetensors: SB3's own
zip format unpickles on load, which this project does not do.

On the Lunar Lander (chapter 8) the agent is SB3's PPO with rl-baselines3-zoo's hyperparameters
for LunarLanderContinuous-v2 (``hyperparams/ppo.yml``): 16 environments, n_steps 1024, batch 64,
gae_lambda 0.98, gamma 0.999, 4 epochs, entropy coefficient 0.01, SB3's defaults otherwise (the
policy a tanh MLP 64-64, learning rate 3e-4, clip 0.2), 10^6 steps in rl-zoo. rl-zoo's off-policy
agents (DDPG, TD3, SAC with 400-300 networks and batch 256) cost about 30 ms per step on one core
here, too much for the paper profile's budget; PPO's update is about ten times cheaper per step.
Its greedy policy (the mean of its Gaussian, clipped to [-1, 1]) is copied into a :class:`PPOActor`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch
from torch import nn

from ..config import Config, check_choice, check_int, check_positive, check_seed
from .actor import ActorPolicy
from .ddpg import Actor
from .nets import mlp, use_fast_cpu

__all__ = ["SB3Config", "train_sb3_ddpg", "actor_from_sb3", "SB3LanderConfig", "PPOActor", "train_sb3_lander"]


@dataclass(frozen=True)
class SB3Config(Config):
    """Everything that defines one SB3 DDPG run. The defaults are rl-zoo's for Pendulum-v1."""

    env: ClassVar[str] = "pendulum"
    algorithm: ClassVar[str] = "ddpg"
    """The artifact kind of its trained policy."""

    total_steps: int = 20_000
    """Environment steps (rl-zoo: 20,000)."""
    gamma: float = 0.98
    """Discount factor."""
    buffer_size: int = 200_000
    """Replay buffer capacity."""
    learning_starts: int = 10_000
    """Steps of random actions before the first update."""
    learning_rate: float = 1e-3
    """Adam learning rate of the actor, and of the critic unless :attr:`critic_learning_rate` is set."""
    critic_learning_rate: float | None = None
    """Adam learning rate of the critic (None: :attr:`learning_rate`, SB3's one rate for both)."""
    batch_size: int = 256
    """Mini-batch size."""
    tau: float = 0.005
    """Target update rate."""
    train_freq: int = 1
    """Environment steps between updates."""
    gradient_steps: int = 1
    """Gradient steps per update."""
    noise_std: float = 0.1
    """Scale of the action noise, in SB3's scaled action space [-1, 1]: the Gaussian's std, or the
    Ornstein-Uhlenbeck process's sigma."""
    noise: str = "gaussian"
    """Exploration noise: ``"gaussian"`` (rl-zoo's) or ``"ou"`` (Ornstein-Uhlenbeck, the paper's DDPG's)."""
    ou_theta: float = 0.15
    """Mean reversion of the Ornstein-Uhlenbeck noise (``noise="ou"``)."""
    net_arch: tuple[int, ...] = (400, 300)
    """Hidden widths of actor and critic."""
    eval_every: int = 5_000
    """Evaluate the greedy policy every so many steps (for the learning curve)."""
    eval_games: int = 5
    """Games of each evaluation (fixed starts that are not the book's evaluation games)."""

    def __post_init__(self):
        for name in ("total_steps", "buffer_size", "batch_size", "train_freq", "gradient_steps",
                     "eval_every", "eval_games"):
            check_int(name, getattr(self, name))
        check_int("learning_starts", self.learning_starts, minimum=0)
        for width in self.net_arch:
            check_int("net_arch", width)
        if not 0 < check_positive("gamma", self.gamma) < 1 or not check_positive("tau", self.tau) <= 1:
            raise ValueError("gamma must be in (0, 1) and tau in (0, 1]")
        check_positive("learning_rate", self.learning_rate)
        if self.critic_learning_rate is not None:
            check_positive("critic_learning_rate", self.critic_learning_rate)
        check_positive("noise_std", self.noise_std, allow_zero=True)
        check_choice("noise", self.noise, ("gaussian", "ou"))
        check_positive("ou_theta", self.ou_theta, allow_zero=True)

    @property
    def hidden(self) -> tuple[int, ...]:
        """The actor's hidden widths (as :class:`~dkrc_lib.learn.ddpg.DDPGConfig` calls them)."""
        return tuple(self.net_arch)

    def make_actor(self) -> Actor:
        """The network of its greedy policy (DDPG's :class:`~dkrc_lib.learn.ddpg.Actor`)."""
        return Actor(self.hidden)


def actor_from_sb3(model, hidden=(400, 300)) -> Actor:
    """Copy an SB3 DDPG actor (``model.actor.mu``) into an :class:`Actor`."""
    actor = Actor(tuple(hidden))
    state = {f"net.{k}": v.detach().clone() for k, v in model.actor.mu.state_dict().items()}
    actor.load_state_dict(state)
    return actor.eval()


def train_sb3_ddpg(cfg: SB3Config, seed: int = 0, progress: bool = False) -> ActorPolicy:
    """Train SB3 DDPG and return its greedy actor as a :class:`ActorPolicy` (``policy.cfg`` is ``cfg``)."""
    import gymnasium as gym
    from stable_baselines3 import DDPG
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise
    from stable_baselines3.common.utils import update_learning_rate
    from tqdm import tqdm

    class TwoRateDDPG(DDPG):
        """SB3's DDPG with the critic's own learning rate (SB3 sets one rate on both optimisers at
        every update; this sets the critic's after it)."""

        def _update_learning_rate(self, optimizers):
            super()._update_learning_rate(optimizers)
            update_learning_rate(self.critic.optimizer, cfg.critic_learning_rate)

    from ..evaluate.rollouts import curve_starts, rollout

    if not isinstance(cfg, SB3Config):
        raise TypeError(f"cfg must be an SB3Config, got {type(cfg).__name__}")
    seed = check_seed(seed)
    use_fast_cpu()
    torch.manual_seed(seed)
    start = time.perf_counter()
    env = gym.make("Pendulum-v1")
    # SB3 adds the noise to the scaled action in [-1, 1]: rl-zoo's std 0.1, the paper's DDPG's OU
    # sigma 0.2, as they are; dt 1: the paper's DDPG's process, one step of it per environment step
    noise = (NormalActionNoise(np.zeros(1), cfg.noise_std * np.ones(1)) if cfg.noise == "gaussian" else
             OrnsteinUhlenbeckActionNoise(np.zeros(1), cfg.noise_std * np.ones(1), theta=cfg.ou_theta, dt=1.0))
    model = (DDPG if cfg.critic_learning_rate is None else TwoRateDDPG)(
        "MlpPolicy", env, gamma=cfg.gamma, buffer_size=cfg.buffer_size, learning_starts=cfg.learning_starts,
        learning_rate=cfg.learning_rate, batch_size=cfg.batch_size, tau=cfg.tau,
        train_freq=cfg.train_freq, gradient_steps=cfg.gradient_steps, action_noise=noise,
        # fused Adam: the same update rule in one kernel per step (about 4x faster on the CPU)
        policy_kwargs={"net_arch": list(cfg.net_arch), "optimizer_kwargs": {"fused": True}}, seed=seed,
        device="cpu", verbose=0,
    )
    model.set_logger(Logger(None, []))  # no log files: SB3's default makes a folder in /tmp per learn()
    eval_starts = curve_starts(cfg.eval_games, seed)
    history = {"eval_steps": [], "eval_returns": []}
    done = 0
    bar = tqdm(total=cfg.total_steps, desc="SB3 DDPG steps", disable=not progress, leave=False)
    while done < cfg.total_steps:
        chunk = min(cfg.eval_every, cfg.total_steps - done)
        model.learn(total_timesteps=chunk, reset_num_timesteps=False, progress_bar=False)
        done += chunk
        bar.update(chunk)
        policy = ActorPolicy(actor_from_sb3(model, cfg.hidden), cfg, {}, 0.0, seed)
        history["eval_steps"].append(done)
        history["eval_returns"].append(float(np.mean([rollout(policy, seed=s).ret for s in eval_starts])))
    bar.close()
    return ActorPolicy(actor_from_sb3(model, cfg.hidden), cfg, history, time.perf_counter() - start, seed)


@dataclass(frozen=True)
class SB3LanderConfig(Config):
    """One SB3 PPO run on the Lunar Lander; the defaults are rl-zoo's (``ppo.yml``,
    LunarLanderContinuous-v2) except ``total_steps`` (rl-zoo: 10^6), which the profile sets."""

    env: ClassVar[str] = "lander"
    algorithm: ClassVar[str] = "ppo"
    """The artifact kind of its trained policy."""

    total_steps: int = 1_015_808
    """Environment steps, a whole number of rollouts of n_envs * n_steps (rl-zoo: 10^6; here 62 rollouts)."""
    n_envs: int = 16
    n_steps: int = 1024
    batch_size: int = 64
    gae_lambda: float = 0.98
    gamma: float = 0.999
    n_epochs: int = 4
    ent_coef: float = 0.01
    learning_rate: float = 3e-4
    """SB3's default."""
    net_arch: tuple[int, ...] = (64, 64)
    """SB3's default MlpPolicy (tanh)."""
    eval_every: int = 65_536
    """Evaluate the greedy policy every so many steps (a multiple of a rollout; the learning curve)."""
    eval_games: int = 5
    """Games of each evaluation (fixed starts that are not the book's evaluation games)."""

    def __post_init__(self):
        for name in ("total_steps", "n_envs", "n_steps", "batch_size", "n_epochs", "eval_every", "eval_games"):
            check_int(name, getattr(self, name))
        for width in self.net_arch:
            check_int("net_arch", width)
        rollout = self.n_envs * self.n_steps
        for name in ("total_steps", "eval_every"):
            if getattr(self, name) % rollout:
                raise ValueError(f"{name} must be a multiple of n_envs * n_steps = {rollout}, got {getattr(self, name)}")
        if not 0 < check_positive("gamma", self.gamma) < 1 or not 0 < check_positive("gae_lambda", self.gae_lambda) <= 1:
            raise ValueError("gamma must be in (0, 1) and gae_lambda in (0, 1]")
        check_positive("learning_rate", self.learning_rate)
        check_positive("ent_coef", self.ent_coef, allow_zero=True)

    @property
    def hidden(self) -> tuple[int, ...]:
        return tuple(self.net_arch)

    def make_actor(self) -> "PPOActor":
        """The network of its greedy policy."""
        return PPOActor(self.net_arch)


class PPOActor(nn.Module):
    """PPO's greedy policy: the mean of its Gaussian, a tanh MLP 8 -> ... -> 2, clipped to [-1, 1]."""

    def __init__(self, hidden=(64, 64), obs_dim: int = 8, act_dim: int = 2):
        super().__init__()
        self.net = mlp([obs_dim, *hidden, act_dim], nn.Tanh)

    def forward(self, x):
        return torch.clamp(self.net(x), -1.0, 1.0)


def _ppo_actor(model, cfg: SB3LanderConfig) -> PPOActor:
    actor = PPOActor(cfg.net_arch)
    layers = [m for m in model.policy.mlp_extractor.policy_net if isinstance(m, nn.Linear)]
    layers.append(model.policy.action_net)
    ours = [m for m in actor.net if isinstance(m, nn.Linear)]
    with torch.no_grad():
        for dst, src in zip(ours, layers, strict=True):
            dst.weight.copy_(src.weight)
            dst.bias.copy_(src.bias)
    return actor.eval()


def train_sb3_lander(cfg: SB3LanderConfig, seed: int = 0, progress: bool = False) -> ActorPolicy:
    """Train SB3 PPO on the lander; its greedy policy as a :class:`ActorPolicy` (``policy.cfg`` is ``cfg``)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.logger import Logger
    from tqdm import tqdm

    from ..envs import make_lander
    from ..evaluate.rollouts import curve_starts, rollout

    if not isinstance(cfg, SB3LanderConfig):
        raise TypeError(f"cfg must be an SB3LanderConfig, got {type(cfg).__name__}")
    seed = check_seed(seed)
    use_fast_cpu()
    torch.manual_seed(seed)
    start = time.perf_counter()
    venv = make_vec_env(lambda: make_lander(), n_envs=cfg.n_envs, seed=seed)
    model = PPO("MlpPolicy", venv, n_steps=cfg.n_steps, batch_size=cfg.batch_size, gae_lambda=cfg.gae_lambda,
                gamma=cfg.gamma, n_epochs=cfg.n_epochs, ent_coef=cfg.ent_coef, learning_rate=cfg.learning_rate,
                policy_kwargs={"net_arch": list(cfg.net_arch)}, seed=seed, device="cpu", verbose=0)
    model.set_logger(Logger(None, []))  # no log files: SB3's default makes a folder in /tmp per learn()
    eval_starts = curve_starts(cfg.eval_games, seed)
    env = make_lander()
    history = {"eval_steps": [], "eval_returns": []}
    done = 0
    bar = tqdm(total=cfg.total_steps, desc="SB3 PPO steps", disable=not progress, leave=False)
    while done < cfg.total_steps:
        chunk = min(cfg.eval_every, cfg.total_steps - done)
        model.learn(total_timesteps=chunk, reset_num_timesteps=False, progress_bar=False)
        done += chunk
        bar.update(chunk)
        policy = ActorPolicy(_ppo_actor(model, cfg), cfg, {}, 0.0, seed)
        history["eval_steps"].append(done)
        history["eval_returns"].append(float(np.mean([rollout(policy, seed=s, env=env, system="lander").ret for s in eval_starts])))
    bar.close()
    return ActorPolicy(_ppo_actor(model, cfg), cfg, history, time.perf_counter() - start, seed)
