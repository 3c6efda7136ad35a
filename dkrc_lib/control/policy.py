"""The policy interface of every controller: ``reset()`` at a game's start, ``act(obs)``, and what it
cost to make (``name``, ``train_samples``, ``train_seconds``)."""

from __future__ import annotations

import numpy as np

__all__ = ["Policy", "check_obs"]


def check_obs(obs) -> np.ndarray:
    """A pendulum observation as a float array of shape (3,).

    Raises
    ------
    ValueError
        For another shape.
    """
    obs = np.asarray(obs, dtype=float)
    if obs.shape != (3,):
        raise ValueError(f"expected a pendulum observation of shape (3,), got {obs.shape}")
    return obs


class Policy:
    """Base of the policies: a name, what it cost to make, and a ``reset`` that does nothing."""

    name = "policy"
    train_samples = 0
    train_seconds = 0.0

    def reset(self) -> None:
        """Start of a game."""

    def act(self, obs) -> np.ndarray:  # pragma: no cover - every policy overrides it
        raise NotImplementedError
