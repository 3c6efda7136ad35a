"""Observation noise: every observation multiplied by a random ratio (the paper's section 4.3)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

from ..config import check_seed

__all__ = ["check_noise", "MultiplicativeObservationNoise", "make_env"]


def check_noise(noise) -> tuple[float, float]:
    """``noise`` as a ``(low, high)`` pair of floats with ``0 < low <= high``, else a ``ValueError``."""
    try:
        low, high = (float(v) for v in noise)
    except (TypeError, ValueError):
        raise ValueError(f"noise must be a (low, high) pair of numbers, got {noise!r}") from None
    if not (math.isfinite(low) and math.isfinite(high)) or not 0 < low <= high:
        raise ValueError(f"noise must satisfy 0 < low <= high, got {noise!r}")
    return low, high


class MultiplicativeObservationNoise(gym.ObservationWrapper):
    """Multiply each observation by a ratio drawn from U[low, high] (paper, section 4.3).

    One scalar ratio is drawn per observation, so the whole observation vector is
    scaled as in the paper's ``x = x * noise``. The ratios come from a generator of
    their own, reseeded whenever the environment is reset with a seed.
    """

    def __init__(self, env: gym.Env, low: float, high: float, seed: int | None = None):
        super().__init__(env)
        low, high = check_noise((low, high))
        self.low, self.high = low, high
        self._rng = np.random.default_rng(seed)

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            # a stream of its own, distinct from the environment's start-state stream
            self._rng = np.random.default_rng([seed, 0x6E6F697365])
        return super().reset(seed=seed, options=options)

    def observation(self, observation):
        ratio = self._rng.uniform(self.low, self.high)
        return (observation * ratio).astype(observation.dtype)


def make_env(env_id: str, seed: int | None = None, noise: tuple[float, float] | None = None, **kwargs) -> gym.Env:
    """``gym.make(env_id, **kwargs)``, optionally with multiplicative observation noise, and reset
    once with ``seed`` when one is given (so that a later ``reset()`` without a seed continues its
    stream); the arguments are checked before anything is made."""
    if noise is not None:
        low, high = check_noise(noise)
    if seed is not None:
        check_seed(seed)
    env = gym.make(env_id, **kwargs)
    if noise is not None:
        env = MultiplicativeObservationNoise(env, low, high, seed=seed)
    if seed is not None:
        env.reset(seed=seed)
        env.action_space.seed(seed)
    return env
