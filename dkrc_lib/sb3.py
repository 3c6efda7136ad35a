"""stable-baselines3 DDPG with the rl-zoo hyperparameters for Pendulum-v1: what a practitioner would pick.

rl-baselines3-zoo (``hyperparams/ddpg.yml``, Pendulum-v1): gamma 0.98, buffer
200,000, learning_starts 10,000, Gaussian action noise of std 0.1, learning
rate 1e-3, net [400, 300], batch 256 (the library's default), tau 0.005
(default), one gradient step per environment step, 20,000 steps.

The trained actor is copied into :class:`dkrc_lib.ddpg.Actor` (the same
Linear-ReLU-Linear-ReLU-Linear-tanh network) and saved as safetensors: SB3's own
zip format unpickles on load, which this project does not do.
"""

from __future__ import annotations

import time

import numpy as np
import torch

from .ddpg import Actor, DDPGConfig, DDPGPolicy

__all__ = ["RL_ZOO", "train_sb3_ddpg", "actor_from_sb3"]

RL_ZOO = {
    "gamma": 0.98,
    "buffer_size": 200_000,
    "learning_starts": 10_000,
    "learning_rate": 1e-3,
    "batch_size": 256,
    "tau": 0.005,
    "train_freq": 1,
    "gradient_steps": 1,
    "noise_std": 0.1,
    "net_arch": [400, 300],
}


def actor_from_sb3(model) -> Actor:
    """Copy an SB3 DDPG actor (``model.actor.mu``) into an :class:`Actor`."""
    actor = Actor(tuple(RL_ZOO["net_arch"]))
    state = {f"net.{k}": v.detach().clone() for k, v in model.actor.mu.state_dict().items()}
    actor.load_state_dict(state)
    return actor.eval()


def train_sb3_ddpg(total_steps: int, seed: int = 0, eval_every: int = 5_000, eval_games: int = 5,
                   progress: bool = False) -> DDPGPolicy:
    """Train SB3 DDPG (rl-zoo settings) and return its greedy actor as a :class:`DDPGPolicy`."""
    import gymnasium as gym
    from stable_baselines3 import DDPG
    from stable_baselines3.common.noise import NormalActionNoise

    from .rollouts import random_starts, rollout

    if isinstance(total_steps, bool) or not isinstance(total_steps, int) or total_steps < 1:
        raise ValueError(f"total_steps must be a positive integer, got {total_steps!r}")
    torch.manual_seed(seed)
    start = time.perf_counter()
    env = gym.make("Pendulum-v1")
    model = DDPG(
        "MlpPolicy", env, gamma=RL_ZOO["gamma"], buffer_size=RL_ZOO["buffer_size"],
        learning_starts=min(RL_ZOO["learning_starts"], max(total_steps // 2, 1)),
        learning_rate=RL_ZOO["learning_rate"], batch_size=RL_ZOO["batch_size"], tau=RL_ZOO["tau"],
        train_freq=RL_ZOO["train_freq"], gradient_steps=RL_ZOO["gradient_steps"],
        action_noise=NormalActionNoise(np.zeros(1), RL_ZOO["noise_std"] * np.ones(1) * 2.0),
        policy_kwargs={"net_arch": RL_ZOO["net_arch"]}, seed=seed, device="cpu", verbose=0,
    )
    eval_starts = random_starts(eval_games, seed=1000 + seed)
    history = {"eval_steps": [], "eval_returns": []}
    done = 0
    while done < total_steps:
        chunk = min(eval_every, total_steps - done)
        model.learn(total_timesteps=chunk, reset_num_timesteps=False, progress_bar=False)
        done += chunk
        policy = DDPGPolicy(actor_from_sb3(model), DDPGConfig(), {}, 0.0, seed)
        history["eval_steps"].append(done)
        history["eval_returns"].append(float(np.mean([rollout(policy, seed=s).ret for s in eval_starts])))
    cfg = DDPGConfig(total_steps=total_steps, buffer_size=RL_ZOO["buffer_size"], batch_size=RL_ZOO["batch_size"],
                     gamma=RL_ZOO["gamma"], tau=RL_ZOO["tau"], actor_lr=RL_ZOO["learning_rate"],
                     critic_lr=RL_ZOO["learning_rate"], hidden=tuple(RL_ZOO["net_arch"]), noise="gaussian",
                     noise_sigma=RL_ZOO["noise_std"], learning_starts=model.learning_starts, eval_every=eval_every,
                     eval_games=eval_games)
    return DDPGPolicy(actor_from_sb3(model), cfg, history, time.perf_counter() - start, seed)
