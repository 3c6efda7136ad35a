"""Rollouts: play games of the pendulum with a controller and record everything.

A *controller* is any object with ``act(obs) -> np.ndarray`` of shape ``(1,)`` and,
optionally, ``reset()`` (called at the start of each game); a plain callable
``obs -> action`` is accepted too.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..config import check_int
from ..envs import angle_normalize, make_pendulum, set_state
from .metrics import is_success, mean_ci

__all__ = ["Trajectory", "rollout", "random_starts", "curve_starts", "evaluate", "EVAL_SEED", "CURVE_SEED_OFFSET"]

@dataclass
class Trajectory:
    """One game: the true states before each step, the actions, costs and observations."""

    theta: np.ndarray
    """Angle before each step (rad, unwrapped as the environment keeps it)."""
    thetadot: np.ndarray
    """Angular velocity before each step (rad/s)."""
    u: np.ndarray
    """Torque applied at each step (clipped to [-2, 2], N m)."""
    cost: np.ndarray
    """The environment's cost of each step (minus its reward)."""
    obs: np.ndarray
    """Observation the controller saw before each step (noisy if the env is)."""
    act_seconds: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Wall time of each ``act`` call."""
    plans: list | None = None
    """With ``record_plans``: the controller's plan after each step (``planned_obs()``), or None."""

    @property
    def ret(self) -> float:
        """The game's return (sum of rewards)."""
        return float(-self.cost.sum())

    @property
    def success(self) -> bool:
        """Upright (|th| <= 0.1, |thdot| <= 0.5) at each of the last 20 steps."""
        return is_success(self.theta, self.thetadot)

    @property
    def theta_wrapped(self) -> np.ndarray:
        """Angle in [-pi, pi)."""
        return angle_normalize(self.theta)


def _as_act(controller):
    act = getattr(controller, "act", None)
    if act is None:
        if not callable(controller):
            raise TypeError("a controller needs an act(obs) method or must be callable")
        act = controller
    return act


def rollout(controller, theta0=None, thetadot0=None, *, seed=None, steps=200, env=None, noise=None,
            record_plans: bool = False) -> Trajectory:
    """Play one game and record it.

    Parameters
    ----------
    controller
        Has ``act(obs)`` (and optionally ``reset()``), or is a callable.
    theta0, thetadot0
        Exact initial state; if both are None the environment's random start for
        ``seed`` is used.
    seed
        Seed of the environment's reset (random start, noise).
    steps
        Number of steps, at least 1 (Gymnasium's games have 200).
    env
        An existing Pendulum environment to reuse; a new one is made otherwise.
    noise
        ``(low, high)`` multiplicative observation noise (only when ``env`` is None).
    record_plans
        Keep the controller's plan (its ``planned_obs()``) after every step.
    """
    steps = check_int("steps", steps)
    if (theta0 is None) != (thetadot0 is None):
        raise ValueError("give both theta0 and thetadot0, or neither")
    if env is None:
        env = make_pendulum(noise=noise)
    elif noise is not None:
        raise ValueError("noise applies only to an environment made here")
    act = _as_act(controller)
    if hasattr(controller, "reset"):
        controller.reset()
    obs, _ = env.reset(seed=seed)
    if theta0 is not None:
        obs = set_state(env, theta0, thetadot0)
    base = env.unwrapped
    th = np.empty(steps)
    thd = np.empty(steps)
    us = np.empty(steps)
    costs = np.empty(steps)
    observations = np.empty((steps, obs.shape[0]))
    seconds = np.empty(steps)
    plans = [] if record_plans else None
    if record_plans and not hasattr(controller, "planned_obs"):
        raise TypeError("record_plans needs a controller with planned_obs()")
    for t in range(steps):
        th[t], thd[t] = base.state
        observations[t] = obs
        start = time.perf_counter()
        action = np.asarray(act(obs), dtype=np.float32).reshape(1)
        seconds[t] = time.perf_counter() - start
        if not np.isfinite(action).all():
            raise FloatingPointError(f"controller returned {action} at step {t}")
        if plans is not None:
            plans.append(controller.planned_obs())
        obs, reward, terminated, truncated, _ = env.step(action)
        us[t] = float(base.last_u)
        costs[t] = -float(reward)
        if terminated:
            raise RuntimeError("Pendulum-v1 does not terminate; unexpected environment")
    return Trajectory(th, thd, us, costs, observations, seconds, plans)


def random_starts(n: int, seed: int) -> list[int]:
    """``n`` reset seeds derived from ``seed``: the same games for every controller."""
    n = check_int("n", n)
    rng = np.random.default_rng([seed, 0x5EED])
    return [int(s) for s in rng.integers(0, 2**31 - 1, size=n)]


CURVE_SEED_OFFSET = 1000
"""A learner of training seed s scores its learning curve on the random starts of seed 1000 + s."""


def curve_starts(n: int, train_seed: int) -> list[int]:
    """The ``n`` fixed starts on which a learner's greedy policy is scored while it trains (its learning
    curve): the random starts of ``CURVE_SEED_OFFSET + train_seed``, never the book's evaluation games."""
    return random_starts(n, seed=CURVE_SEED_OFFSET + train_seed)


EVAL_SEED = 2026
"""Seed of the evaluation games' random starts. The controllers were developed on the
starts of seeds 0 and 1 (``random_starts(n, 0)``, ``random_starts(n, 1)``), never on these."""


def evaluate(controller, episodes: int, seed: int = EVAL_SEED, noise=None, progress: bool = False) -> dict:
    """Play ``episodes`` games from the random starts of ``seed`` and summarise them.

    Returns
    -------
    dict
        ``returns`` (per game), ``successes``, ``mean``, ``std``, ``ci95`` (half-width
        of the 95% t-interval of the mean), ``success_rate``, ``median_ms`` and
        ``p95_ms`` (controller time per step) and ``trajectories``.
    """
    from tqdm import tqdm

    episodes = check_int("episodes", episodes)
    starts = random_starts(episodes, seed)
    env = make_pendulum(noise=noise)
    trajs = [rollout(controller, seed=s, env=env) for s in tqdm(starts, desc="games", disable=not progress, leave=False)]
    returns = np.array([t.ret for t in trajs])
    succ = np.array([t.success for t in trajs])
    ms = np.concatenate([t.act_seconds for t in trajs]) * 1e3
    mean, half = mean_ci(returns)
    return {
        "episodes": episodes,
        "seed": seed,
        "returns": returns,
        "successes": succ,
        "mean": mean,
        "std": float(returns.std(ddof=1)) if returns.size > 1 else 0.0,
        "ci95": half,
        "success_rate": float(succ.mean()),
        "median_ms": float(np.median(ms)),
        "p95_ms": float(np.percentile(ms, 95)),
        "trajectories": trajs,
    }
