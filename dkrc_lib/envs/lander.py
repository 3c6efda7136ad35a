"""Gymnasium's Lunar Lander with continuous actions (``LunarLander-v3``, ``continuous=True``).

The paper's LunarLanderContinuous-v2 (section 4.2) is this environment in Gymnasium 1.4.
Observation (8): ``x, y, vx, vy, angle, angular velocity, left leg contact, right leg contact``;
the pad is at ``x = 0, y = 0``, between the flags at ``|x| = 0.2``. Action in ``[-1, 1]^2``:

* main engine: off for ``a0 <= 0``, at ``(a0 + 1) / 2`` of full power (50-100%) for ``a0 in (0, 1]``;
* side engines: fire only for ``|a1| > 0.5``, at ``|a1|`` of full power, left or right by the sign.

This *actuator map* (:func:`engine_power`) is printed in the environment's documentation. A game
ends on landing at rest (+100: Box2D puts the lander to sleep), a crash or leaving the screen
(-100), or after 1,000 steps. *Landed* (:func:`landed`) is a game that terminated with the lander
asleep between the flags. Gymnasium calls a mean return of 200 "solved".

There is no arbitrary initial state: the environment seed fixes the terrain, the initial push and
the engines' random dispersion, so the same seed and the same actions give the same game.
:func:`explore` plays exploratory games (the data DKRC learns from); a controller's games are
played by :func:`dkrc_lib.evaluate.rollouts.rollout` (``system="lander"``).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from ..config import check_int, check_positive, check_seed
from .noise import make_env

__all__ = [
    "LANDER",
    "LANDER_OBS",
    "LANDER_ACT",
    "LANDER_MAX_STEPS",
    "LANDER_FPS",
    "PAD_HALF_WIDTH",
    "SOLVED_RETURN",
    "LANDER_GOAL",
    "LANDER_OBS_NAMES",
    "MAIN_FUEL",
    "SIDE_FUEL",
    "make_lander",
    "engine_power",
    "fuel_cost",
    "lander_x",
    "landed",
    "check_lander_obs",
    "explore",
    "flight_obs",
    "FLIGHT_GOAL",
    "model_inputs",
    "actions_from_inputs",
]

LANDER = "LunarLander-v3"
LANDER_OBS, LANDER_ACT = 8, 2
"""Observation and action sizes."""
LANDER_MAX_STEPS = 1000
"""Gymnasium's time limit of one game."""
LANDER_FPS = 50
"""Steps per second."""
PAD_HALF_WIDTH = 0.2
"""The flags are at |x| = 0.2 (the pad spans chunks 4 to 6 of the 10 of the 20-unit-wide screen)."""
SOLVED_RETURN = 200.0
"""Gymnasium's reward threshold: a mean return of 200 is "solved"."""
LANDER_GOAL = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0])
"""The goal observation: on the pad (x = y = 0), upright, at rest, both legs in contact."""
LANDER_OBS_NAMES = ("x", "y", "vx", "vy", "angle", "angular velocity", "left leg", "right leg")
MAIN_FUEL, SIDE_FUEL = 0.3, 0.03
"""The reward's fuel terms: -0.3 per step of full main engine, -0.03 per step of full side engine."""


def make_lander(seed: int | None = None, noise: tuple[float, float] | None = None) -> gym.Env:
    """``LunarLander-v3`` with continuous actions (1,000-step games), optionally with observation noise.

    Parameters
    ----------
    seed
        If given, the environment is reset once with this seed, so the first ``reset()`` without
        a seed continues that stream (as :func:`~dkrc_lib.envs.make_pendulum`).
    noise
        ``(low, high)``: every observation is multiplied by a ratio drawn from U[low, high]
        (the paper's section 4.3).
    """
    return make_env(LANDER, seed, noise, continuous=True)


def engine_power(action) -> np.ndarray:
    """The engines' power for action(s) ``a`` (..., 2), as the environment applies them.

    Returns (..., 2): main power in ``{0} U [0.5, 1]`` (0 for ``a0 <= 0``, ``(a0 + 1) / 2`` above),
    and the signed side power in ``{0} U +-[0.5, 1]`` (0 for ``|a1| <= 0.5``, ``a1`` above).
    """
    a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
    if a.shape[-1] != LANDER_ACT:
        raise ValueError(f"expected actions of length {LANDER_ACT}, got shape {a.shape}")
    main = np.where(a[..., 0] > 0.0, (a[..., 0] + 1.0) * 0.5, 0.0)
    side = np.where(np.abs(a[..., 1]) > 0.5, a[..., 1], 0.0)
    return np.stack([main, side], axis=-1)


def fuel_cost(action) -> np.ndarray:
    """The reward's fuel penalty of action(s): ``0.3 main power + 0.03 |side power|`` per step."""
    p = engine_power(action)
    return MAIN_FUEL * p[..., 0] + SIDE_FUEL * np.abs(p[..., 1])


def lander_x(env: gym.Env) -> float:
    """The lander's true horizontal position in observation units (the pad's centre at 0, flags at +-0.2)."""
    from gymnasium.envs.box2d.lunar_lander import SCALE, VIEWPORT_W

    half = VIEWPORT_W / SCALE / 2
    return float((env.unwrapped.lander.position.x - half) / half)


def landed(env: gym.Env, terminated: bool) -> bool:
    """Landed: the game terminated with the lander at rest (asleep) between the flags (|x| <= 0.2).

    Read from the simulator, not from the (possibly noisy) observation.
    """
    lander = env.unwrapped.lander
    return bool(terminated and lander is not None and not lander.awake and abs(lander_x(env)) <= PAD_HALF_WIDTH)


def check_lander_obs(obs) -> np.ndarray:
    """``obs`` as a float64 vector of shape (8,), else a ``ValueError`` naming the shape."""
    obs = np.asarray(obs, dtype=float)
    if obs.shape != (LANDER_OBS,):
        raise ValueError(f"expected a lander observation of shape ({LANDER_OBS},), got {obs.shape}")
    return obs


def explore(games: int, seed: int, policy: str = "ou", sigma: float = 0.5, theta: float = 0.15,
            max_steps: int = LANDER_MAX_STEPS, seeds: list[int] | None = None):
    """Play ``games`` exploratory games; returns one ``(obs (T+1, 8), actions (T, 2))`` pair per game.

    ``policy="ou"``: every action is an Ornstein-Uhlenbeck process ``n' = n - theta n + sigma N(0, 1)``
    per input, clipped to [-1, 1] (the DKRC paper's exploration, arXiv:2010.07546); ``"uniform"``:
    every action drawn from U[-1, 1]^2. Games start from environment seeds drawn from ``seed``
    (or the given ``seeds``) and end as the environment ends them. The actions recorded are those
    applied (float32, clipped).
    """
    games = check_int("games", games)
    seed = check_seed(seed)
    max_steps = check_int("max_steps", max_steps)
    check_positive("sigma", sigma)
    check_positive("theta", theta, allow_zero=True)
    if policy not in ("ou", "uniform"):
        raise ValueError(f"unknown exploration policy {policy!r}; choose from ou, uniform")
    rng = np.random.default_rng([seed, 0x1A4D])
    if seeds is None:
        seeds = [int(s) for s in rng.integers(0, 2**31 - 1, size=games)]
    elif len(seeds) != games:
        raise ValueError(f"{len(seeds)} seeds for {games} games")
    env = make_lander()
    out = []
    for s in seeds:
        obs, _ = env.reset(seed=int(s))
        xs, us = [np.asarray(obs, float)], []
        n = np.zeros(LANDER_ACT)
        for _ in range(max_steps):
            if policy == "ou":
                n = n - theta * n + sigma * rng.normal(size=LANDER_ACT)
                a = np.clip(n, -1.0, 1.0)
            else:
                a = rng.uniform(-1.0, 1.0, size=LANDER_ACT)
            a = a.astype(np.float32)
            obs, _, terminated, truncated, _ = env.step(a)
            xs.append(np.asarray(obs, float))
            us.append(a.astype(float))
            if terminated or truncated:
                break
        out.append((np.array(xs), np.array(us)))
    env.close()
    return out


# -- the coordinates of this book's lander models ------------------------------------------------
def flight_obs(obs) -> np.ndarray:
    """The model observation of the lander: the six flight coordinates and a constant 1, (..., 7).

    The legs are left out (in flight they are always 0, so their coordinates only duplicate
    the constant), and the constant lets a lifted model shifted to the goal (``z(x*) = 0``)
    carry gravity, a force that does not vanish at the goal when the lander hovers.
    """
    obs = np.asarray(obs, dtype=float)
    if obs.shape[-1] != LANDER_OBS:
        raise ValueError(f"expected lander observations of length {LANDER_OBS}, got shape {obs.shape}")
    return np.concatenate([obs[..., :6], np.ones(obs.shape[:-1] + (1,))], axis=-1)


FLIGHT_GOAL = np.zeros(7)
"""The goal of the model observation: over the pad's centre (x = y = 0), upright, at rest (the
constant's goal is 0, so its lifted coordinate is 1 everywhere)."""


def model_inputs(action) -> np.ndarray:
    """The inputs of this book's lander models: ``[2 p_main - 1, p_side]`` from the engine powers
    (:func:`engine_power`), both in [-1, 1]: -1 is the main engine off, 0 half power, 1 full."""
    p = engine_power(action)
    return np.stack([2.0 * p[..., 0] - 1.0, p[..., 1]], axis=-1)


def actions_from_inputs(u, threshold: float = 0.25) -> np.ndarray:
    """The action that realises planned model inputs ``u = [2 p_main - 1, p_side]`` as closely as
    the engines can: a power below ``threshold`` is off, one between it and 0.5 runs at the least
    power the engine has (50%), one above is applied as planned (float32, within [-1, 1])."""
    u = np.clip(np.asarray(u, dtype=float).reshape(LANDER_ACT), -1.0, 1.0)
    main, side = (u[0] + 1.0) / 2.0, u[1]
    a0 = -1.0 if main <= threshold else min(max(2.0 * main - 1.0, 1e-3), 1.0)
    a1 = 0.0 if abs(side) <= threshold else float(np.sign(side)) * min(max(abs(side), 0.5 + 1e-3), 1.0)
    return np.array([a0, a1], dtype=np.float32)
