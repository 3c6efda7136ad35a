"""stable-baselines3 DDPG with the rl-zoo hyperparameters for Pendulum-v1: what a practitioner would pick.

rl-baselines3-zoo (``hyperparams/ddpg.yml``, Pendulum-v1): gamma 0.98, buffer
200,000, learning_starts 10,000, Gaussian action noise of std 0.1, learning
rate 1e-3, net [400, 300], batch 256 (the library's default), tau 0.005
(default), one gradient step per environment step, 20,000 steps. SB3 adds the
action noise in its scaled action space [-1, 1], so the std is 0.1 there
(0.2 N m of torque).

The trained actor is copied into :class:`dkrc_lib.learn.ddpg.Actor` (the same
Linear-ReLU-Linear-ReLU-Linear-tanh network) and saved as safetensors: SB3's own
zip format unpickles on load, which this project does not do.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch

from ..config import Config, check_int, check_positive, check_seed
from .ddpg import Actor, DDPGPolicy
from .nets import use_one_thread

__all__ = ["SB3Config", "train_sb3_ddpg", "actor_from_sb3"]


@dataclass(frozen=True)
class SB3Config(Config):
    """Everything that defines one SB3 DDPG run. The defaults are rl-zoo's for Pendulum-v1."""

    total_steps: int = 20_000
    """Environment steps (rl-zoo: 20,000)."""
    gamma: float = 0.98
    """Discount factor."""
    buffer_size: int = 200_000
    """Replay buffer capacity."""
    learning_starts: int = 10_000
    """Steps of random actions before the first update."""
    learning_rate: float = 1e-3
    """Adam learning rate of actor and critic."""
    batch_size: int = 256
    """Mini-batch size."""
    tau: float = 0.005
    """Target update rate."""
    train_freq: int = 1
    """Environment steps between updates."""
    gradient_steps: int = 1
    """Gradient steps per update."""
    noise_std: float = 0.1
    """Std of the Gaussian action noise, in SB3's scaled action space [-1, 1]."""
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
        check_positive("noise_std", self.noise_std, allow_zero=True)

    @property
    def hidden(self) -> tuple[int, ...]:
        """The actor's hidden widths (as :class:`~dkrc_lib.learn.ddpg.DDPGConfig` calls them)."""
        return tuple(self.net_arch)


def actor_from_sb3(model, hidden=(400, 300)) -> Actor:
    """Copy an SB3 DDPG actor (``model.actor.mu``) into an :class:`Actor`."""
    actor = Actor(tuple(hidden))
    state = {f"net.{k}": v.detach().clone() for k, v in model.actor.mu.state_dict().items()}
    actor.load_state_dict(state)
    return actor.eval()


def train_sb3_ddpg(cfg: SB3Config, seed: int = 0, progress: bool = False) -> DDPGPolicy:
    """Train SB3 DDPG and return its greedy actor as a :class:`DDPGPolicy` (``policy.cfg`` is ``cfg``)."""
    import gymnasium as gym
    from stable_baselines3 import DDPG
    from stable_baselines3.common.noise import NormalActionNoise
    from tqdm import tqdm

    from ..evaluate.rollouts import curve_starts, rollout

    if not isinstance(cfg, SB3Config):
        raise TypeError(f"cfg must be an SB3Config, got {type(cfg).__name__}")
    seed = check_seed(seed)
    use_one_thread()
    torch.manual_seed(seed)
    start = time.perf_counter()
    env = gym.make("Pendulum-v1")
    model = DDPG(
        "MlpPolicy", env, gamma=cfg.gamma, buffer_size=cfg.buffer_size, learning_starts=cfg.learning_starts,
        learning_rate=cfg.learning_rate, batch_size=cfg.batch_size, tau=cfg.tau,
        train_freq=cfg.train_freq, gradient_steps=cfg.gradient_steps,
        # SB3 adds this noise to the scaled action in [-1, 1]: the std is rl-zoo's 0.1 as it is
        action_noise=NormalActionNoise(np.zeros(1), cfg.noise_std * np.ones(1)),
        policy_kwargs={"net_arch": list(cfg.net_arch)}, seed=seed, device="cpu", verbose=0,
    )
    eval_starts = curve_starts(cfg.eval_games, seed)
    history = {"eval_steps": [], "eval_returns": []}
    done = 0
    bar = tqdm(total=cfg.total_steps, desc="SB3 DDPG steps", disable=not progress, leave=False)
    while done < cfg.total_steps:
        chunk = min(cfg.eval_every, cfg.total_steps - done)
        model.learn(total_timesteps=chunk, reset_num_timesteps=False, progress_bar=False)
        done += chunk
        bar.update(chunk)
        policy = DDPGPolicy(actor_from_sb3(model, cfg.hidden), cfg, {}, 0.0, seed)
        history["eval_steps"].append(done)
        history["eval_returns"].append(float(np.mean([rollout(policy, seed=s).ret for s in eval_starts])))
    bar.close()
    return DDPGPolicy(actor_from_sb3(model, cfg.hidden), cfg, history, time.perf_counter() - start, seed)
