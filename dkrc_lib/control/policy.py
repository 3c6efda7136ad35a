"""The policy interface of every controller: ``reset()`` at a game's start, ``act(obs)``, and what it
cost to make (``name``, ``train_samples``, ``train_seconds``)."""

from __future__ import annotations

import numpy as np

from ..config import check_choice
from ..envs import unit_circle

__all__ = ["Policy", "check_obs", "read_obs", "on_circle", "READINGS", "CIRCLE_TOL", "ProjectedReading"]

READINGS = ("projected", "raw")
"""How a pendulum controller reads its observation: ``"projected"`` (every controller's default), by
:func:`on_circle`, or ``"raw"``, as the paper's controllers read it."""
CIRCLE_TOL = 1e-6
"""How far from 1 the radius of a measured (cos, sin) may be and still count as on the circle: the
float32 rounding of Gymnasium's observation is about 1e-7."""


def on_circle(obs) -> np.ndarray:
    """A measured observation ``[c, s, thdot]`` read on its manifold: (c, s) put back on the unit circle.

    A measured angle lies on the circle; noise that scales the observation (the paper's ratio
    in U[0.6, 1]) moves it off, and a ratio of 0.8 at the top reads ``cos th - 1 = -0.2``, as far
    from the goal as 37 degrees. An observation already on the circle (its radius within
    :data:`CIRCLE_TOL` of 1, as every clean observation is) is returned unchanged, bit for bit,
    so that clean games do not move. The angular velocity is left as read: no projection can
    tell a velocity read low.
    """
    x = np.asarray(obs, dtype=float)
    r = np.hypot(x[..., 0], x[..., 1])
    if np.all(np.abs(r - 1.0) <= CIRCLE_TOL):
        return x
    return unit_circle(x)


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


def read_obs(obs, reading: str = "projected") -> np.ndarray:
    """A pendulum observation checked (:func:`check_obs`) and read as ``reading`` says (:data:`READINGS`)."""
    obs = check_obs(obs)
    return on_circle(obs) if reading == "projected" else obs


class Policy:
    """Base of the policies: a name, what it cost to make, and a ``reset`` that does nothing."""

    name = "policy"
    train_samples = 0
    train_seconds = 0.0
    _reading = "projected"

    @property
    def reading(self) -> str:
        """How it reads a pendulum observation (:data:`READINGS`); set it to ``"raw"`` for the paper's reading."""
        return self._reading

    @reading.setter
    def reading(self, value: str) -> None:
        self._reading = check_choice("reading", value, READINGS)

    def read(self, obs) -> np.ndarray:
        """``obs`` checked and read as :attr:`reading` says."""
        return read_obs(obs, self._reading)

    def reset(self) -> None:
        """Start of a game."""

    def act(self, obs) -> np.ndarray:  # pragma: no cover - every policy overrides it
        raise NotImplementedError


class ProjectedReading(Policy):
    """A trained actor (DDPG's, SB3's greedy policy) that reads the pendulum's observation as a
    :class:`Policy` does: projected on the unit circle by default, raw when ``reading = "raw"``.

    Every other attribute (``actor``, ``history``, ``train_samples`` ...) is the actor's own.
    """

    def __init__(self, actor, reading: str = "projected"):
        self.actor_policy = actor
        self.reading = reading

    def __getattr__(self, key):
        if key == "actor_policy":  # not set yet (e.g. while unpickling): no recursion
            raise AttributeError(key)
        return getattr(self.actor_policy, key)

    @property
    def train_samples(self):
        return self.actor_policy.train_samples

    @property
    def train_seconds(self):
        return self.actor_policy.train_seconds

    def reset(self):
        self.actor_policy.reset()

    def act(self, obs):
        return self.actor_policy.act(self.read(obs).astype(np.float32))
