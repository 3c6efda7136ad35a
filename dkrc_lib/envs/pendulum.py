"""Gymnasium's Pendulum-v1: its constants, its exact update and cost, exact initial states, noise.

The pendulum's update (gymnasium 1.4.0), with theta = 0 upright::

    u = clip(u, -2, 2)
    cost = angle_normalize(th)**2 + 0.1*thdot**2 + 0.001*u**2   # state before the step
    thdot' = clip(thdot + (3g/(2l) sin th + 3/(m l^2) u) dt, -8, 8)
    th' = th + thdot' dt                                        # semi-implicit Euler

``pendulum_step`` reproduces it in NumPy (vectorised) so that models, planners and
dynamic programming can use the exact same update as the environment.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

from .noise import make_env

__all__ = [
    "PENDULUM",
    "OBS_SCALE",
    "MAX_TORQUE",
    "MAX_SPEED",
    "DT",
    "G",
    "M",
    "L",
    "COST_THETA",
    "COST_THETADOT",
    "COST_TORQUE",
    "GOAL_OBS",
    "angle_normalize",
    "pendulum_step",
    "pendulum_cost",
    "obs_to_state",
    "state_to_obs",
    "unit_circle",
    "make_pendulum",
    "set_state",
]

PENDULUM = "Pendulum-v1"
MAX_TORQUE = 2.0
MAX_SPEED = 8.0
DT = 0.05
G, M, L = 10.0, 1.0, 1.0
"""Gravity (m/s^2), mass (kg) and length (m) of Gymnasium's pendulum."""
OBS_SCALE = np.array([1.0, 1.0, 1.0 / MAX_SPEED])
"""The observation [cos th, sin th, thdot] scaled to unit range (thdot by 1/8) before a network or
a nearest-neighbour search reads it."""
COST_THETA, COST_THETADOT, COST_TORQUE = 1.0, 0.1, 0.001
"""The environment's cost weights: ``cost = th^2 + 0.1 thdot^2 + 0.001 u^2`` (the paper's eq. reward)."""
GOAL_OBS = np.array([1.0, 0.0, 0.0])
"""The goal observation x*: upright (theta = 0) and at rest."""


def angle_normalize(theta):
    """Map angles to [-pi, pi), as Gymnasium does for the cost."""
    return ((np.asarray(theta) + np.pi) % (2 * np.pi)) - np.pi


def pendulum_cost(theta, thetadot, u):
    """Gymnasium's per-step cost (the paper's eq. reward), on the state before the step."""
    u = np.clip(u, -MAX_TORQUE, MAX_TORQUE)
    return (COST_THETA * angle_normalize(theta) ** 2 + COST_THETADOT * np.asarray(thetadot) ** 2
            + COST_TORQUE * u**2)


def pendulum_step(theta, thetadot, u, dt=DT, g=G, m=M, l=L):
    """Gymnasium's Pendulum-v1 update, vectorised over NumPy arrays.

    Returns
    -------
    (theta_next, thetadot_next)
        theta is not wrapped, exactly as in the environment.
    """
    u = np.clip(u, -MAX_TORQUE, MAX_TORQUE)
    newthdot = thetadot + (3 * g / (2 * l) * np.sin(theta) + 3.0 / (m * l**2) * u) * dt
    newthdot = np.clip(newthdot, -MAX_SPEED, MAX_SPEED)
    return theta + newthdot * dt, newthdot


def obs_to_state(obs):
    """Observation(s) ``[cos th, sin th, thdot]`` -> ``(theta, thetadot)`` with theta in [-pi, pi]."""
    obs = np.asarray(obs, dtype=float)
    return np.arctan2(obs[..., 1], obs[..., 0]), obs[..., 2]


def state_to_obs(theta, thetadot):
    """``(theta, thetadot)`` -> observation(s) ``[cos th, sin th, thdot]`` (float64)."""
    theta, thetadot = np.broadcast_arrays(np.asarray(theta, float), np.asarray(thetadot, float))
    return np.stack([np.cos(theta), np.sin(theta), thetadot], axis=-1)


def unit_circle(x) -> np.ndarray:
    """Project observation(s) ``[c, s, thdot]`` back onto ``c^2 + s^2 = 1`` (a model's prediction may leave it)."""
    x = np.asarray(x, dtype=float)
    r = np.maximum(np.hypot(x[..., 0], x[..., 1]), 1e-9)
    return np.stack([x[..., 0] / r, x[..., 1] / r, x[..., 2]], axis=-1)


def make_pendulum(seed: int | None = None, noise: tuple[float, float] | None = None) -> gym.Env:
    """Gymnasium's Pendulum-v1 (200-step games), optionally with observation noise.

    Parameters
    ----------
    seed
        If given, the environment is reset once with this seed, so the first
        ``reset()`` without a seed continues that stream.
    noise
        ``(low, high)``: every observation is multiplied by a ratio drawn from
        U[low, high], as in the paper's robustness test (``(0.6, 1.0)``).
    """
    return make_env(PENDULUM, seed, noise)


def _observation_wrappers(env):
    """Observation wrappers from the innermost to the outermost."""
    chain = []
    while isinstance(env, gym.Wrapper):
        if isinstance(env, gym.ObservationWrapper):
            chain.append(env)
        env = env.env
    return chain[::-1]


def set_state(env: gym.Env, theta: float, thetadot: float) -> np.ndarray:
    """Put a Pendulum environment in the exact state ``(theta, thetadot)``.

    The environment is reset first if it has not been (Gymnasium refuses to step
    an environment that was never reset); the episode's step counter is left as the
    last reset made it. Returns the observation of the new state, passed through
    the environment's observation wrappers (e.g. the noise), as ``reset`` would.
    """
    theta, thetadot = float(theta), float(thetadot)
    if not (math.isfinite(theta) and math.isfinite(thetadot)):
        raise ValueError(f"state must be finite, got ({theta}, {thetadot})")
    if abs(thetadot) > MAX_SPEED:
        raise ValueError(f"|thetadot| must be <= {MAX_SPEED}, got {thetadot}")
    base = env.unwrapped
    if base.spec is None or base.spec.id != PENDULUM:
        raise ValueError(f"set_state expects a {PENDULUM} environment, got {base!r}")
    if getattr(base, "state", None) is None or not _has_reset(env):
        env.reset()
    base.state = np.array([theta, thetadot])
    obs = base._get_obs()
    for wrapper in _observation_wrappers(env):
        obs = wrapper.observation(obs)
    return obs


def _has_reset(env) -> bool:
    while isinstance(env, gym.Wrapper):
        if hasattr(env, "_has_reset"):
            return bool(env._has_reset)
        env = env.env
    return True
