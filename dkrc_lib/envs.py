"""Environments: Gymnasium's Pendulum-v1, exact initial states, observation noise.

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

__all__ = [
    "PENDULUM",
    "MAX_TORQUE",
    "MAX_SPEED",
    "DT",
    "angle_normalize",
    "pendulum_step",
    "pendulum_cost",
    "obs_to_state",
    "state_to_obs",
    "make_pendulum",
    "set_state",
    "MultiplicativeObservationNoise",
]

PENDULUM = "Pendulum-v1"
MAX_TORQUE = 2.0
MAX_SPEED = 8.0
DT = 0.05
G, M, L = 10.0, 1.0, 1.0


def angle_normalize(theta):
    """Map angles to [-pi, pi), as Gymnasium does for the cost."""
    return ((np.asarray(theta) + np.pi) % (2 * np.pi)) - np.pi


def pendulum_cost(theta, thetadot, u):
    """Gymnasium's per-step cost (the paper's eq. reward), on the state before the step."""
    u = np.clip(u, -MAX_TORQUE, MAX_TORQUE)
    return angle_normalize(theta) ** 2 + 0.1 * np.asarray(thetadot) ** 2 + 0.001 * u**2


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


class MultiplicativeObservationNoise(gym.ObservationWrapper):
    """Multiply each observation by a ratio drawn from U[low, high] (paper, section 4.4).

    One scalar ratio is drawn per observation, so the whole observation vector is
    scaled as in the paper's ``x = x * noise``. The ratios come from a generator of
    their own, reseeded whenever the environment is reset with a seed.
    """

    def __init__(self, env: gym.Env, low: float, high: float, seed: int | None = None):
        super().__init__(env)
        low, high = float(low), float(high)
        if not (math.isfinite(low) and math.isfinite(high)) or not 0 < low <= high:
            raise ValueError(f"noise must satisfy 0 < low <= high, got ({low}, {high})")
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
    if noise is not None:
        try:
            low, high = noise
        except (TypeError, ValueError):
            raise ValueError(f"noise must be a (low, high) pair, got {noise!r}") from None
        if not 0 < float(low) <= float(high):
            raise ValueError(f"noise must satisfy 0 < low <= high, got {noise!r}")
    env = gym.make(PENDULUM)
    if noise is not None:
        env = MultiplicativeObservationNoise(env, low, high, seed=seed)
    if seed is not None:
        env.reset(seed=seed)
        env.action_space.seed(seed)
    return env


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
