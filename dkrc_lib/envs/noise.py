"""Observation noise: every observation multiplied by a random ratio (the paper's section 4.3)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

from ..config import check_seed

__all__ = ["check_noise", "NOISE_KINDS", "MultiplicativeObservationNoise", "make_env"]

NOISE_KINDS = ("observation", "component")
"""How the ratios are drawn: one per observation (the paper's, the default), or one per component."""


def check_noise(noise) -> tuple:
    """``noise`` checked: ``(low, high)`` with ``0 < low <= high`` (one ratio per observation, the
    paper's), or ``(low, high, kind)`` with a kind of :data:`NOISE_KINDS`; the pair is returned as a
    pair, a triple of the paper's kind as the pair. Else a ``ValueError``."""
    items = list(noise) if isinstance(noise, (tuple, list)) else None
    kind = "observation"
    if items is not None and len(items) == 3 and isinstance(items[2], str):
        kind = items.pop()
        if kind not in NOISE_KINDS:
            raise ValueError(f"noise kind must be one of {', '.join(NOISE_KINDS)}, got {kind!r}")
    try:
        low, high = (float(v) for v in items)
    except (TypeError, ValueError):
        raise ValueError(f"noise must be a (low, high) pair of numbers, got {noise!r}") from None
    if not (math.isfinite(low) and math.isfinite(high)) or not 0 < low <= high:
        raise ValueError(f"noise must satisfy 0 < low <= high, got {noise!r}")
    return (low, high) if kind == "observation" else (low, high, kind)


class MultiplicativeObservationNoise(gym.ObservationWrapper):
    """Multiply each observation by a ratio drawn from U[low, high] (paper, section 4.3).

    One scalar ratio is drawn per observation, so the whole observation vector is
    scaled as in the paper's ``x = x * noise``; with ``per_component``, one ratio per component
    (noise that no projection on the observation's manifold can undo). The ratios come from a
    generator of their own, reseeded whenever the environment is reset with a seed.
    """

    def __init__(self, env: gym.Env, low: float, high: float, seed: int | None = None,
                 per_component: bool = False):
        super().__init__(env)
        low, high = check_noise((low, high))
        self.low, self.high = low, high
        self.per_component = bool(per_component)
        self._rng = np.random.default_rng(seed)

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            # a stream of its own, distinct from the environment's start-state stream
            self._rng = np.random.default_rng([seed, 0x6E6F697365])
        return super().reset(seed=seed, options=options)

    def observation(self, observation):
        ratio = self._rng.uniform(self.low, self.high, size=observation.shape if self.per_component else None)
        return (observation * ratio).astype(observation.dtype)


def make_env(env_id: str, seed: int | None = None, noise: tuple[float, float] | None = None, **kwargs) -> gym.Env:
    """``gym.make(env_id, **kwargs)``, optionally with multiplicative observation noise, and reset
    once with ``seed`` when one is given (so that a later ``reset()`` without a seed continues its
    stream); the arguments are checked before anything is made."""
    if noise is not None:
        low, high, *kind = check_noise(noise)
    if seed is not None:
        check_seed(seed)
    env = gym.make(env_id, **kwargs)
    if noise is not None:
        env = MultiplicativeObservationNoise(env, low, high, seed=seed, per_component=bool(kind))
    if seed is not None:
        env.reset(seed=seed)
        env.action_space.seed(seed)
    return env
