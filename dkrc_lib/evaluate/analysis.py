"""Measurements on games and models that several chapters make.

Each function answers one question the paper asks of a controller or a model:
how far the executed game strays from the plan (:func:`plan_gap_matrix`,
:func:`plan_gaps`), from which starting angles a controller succeeds (:func:`basin`),
how much of the state space a set of games visits (:func:`cells_visited`), how well a model predicts k steps
ahead (:func:`step_prediction_error`), how strongly one step of full torque moves a
model's state (:func:`input_authority`), how a controller does from a set of
named starts (:func:`play_starts`, :func:`starts_table`), and how long an MPC's
control step takes (:func:`step_times`).
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np
import pandas as pd

from ..config import check_int
from ..envs import MAX_SPEED, angle_normalize
from .metrics import open_loop_errors
from .rollouts import Game, rollout

__all__ = [
    "play_starts",
    "starts_table",
    "count_solved",
    "plan_gap_matrix",
    "plan_gaps",
    "basin",
    "cells_visited",
    "step_prediction_error",
    "input_authority",
    "step_times",
]


def play_starts(controller, starts: dict, steps: int = 200) -> dict[str, Game]:
    """One game from each named exact start ``{label: (theta0, thetadot0)}``."""
    return {label: rollout(controller, th0, thd0, steps=steps) for label, (th0, thd0) in starts.items()}


def starts_table(runs: dict[str, dict[str, Game]]) -> pd.DataFrame:
    """Return and success of each controller (outer key) from each start (inner key)."""
    return pd.DataFrame({
        (name, column): {label: (tr.ret if column == "return" else tr.success) for label, tr in games.items()}
        for name, games in runs.items() for column in ("return", "success")
    })


def count_solved(games) -> int:
    """How many of the games (a dict or a list of trajectories) end in success."""
    games = games.values() if isinstance(games, dict) else games
    return int(sum(tr.success for tr in games))


def plan_gap_matrix(game: Game, coords: int | None = None) -> np.ndarray:
    """Distance between planned and executed observation k steps ahead, per replanning time, for
    a game of either system.

    ``game`` must have been recorded with ``record_plans=True``; at each step t with a plan p
    (H+1 planned observations, p[0] at step t), entry ``[t, k - 1]`` is ``|p[k] - x_{t+k}|`` over
    the first ``coords`` coordinates (all by default: the pendulum's ``[cos th, sin th, thdot]``;
    the lander's plans are compared in (x, y) with ``coords=2``), x the executed observations
    (:meth:`~dkrc_lib.evaluate.rollouts.Game.executed`, the state after the last step included),
    k = 1..H (H: the longest plan's horizon). Returns shape (T, H), T the number of steps, NaN
    where step t made no plan, its plan is shorter than k, or step t+k was not reached.
    """
    if game.plans is None:
        raise ValueError("the game was not recorded with record_plans=True")
    plans = [p for p in game.plans if p is not None]
    if not plans:
        raise ValueError("the controller made no plan in this game")
    obs = game.executed()[:, :coords]
    horizon = max(len(p) for p in plans) - 1
    gaps = np.full((len(game.plans), horizon), np.nan)
    for t, plan in enumerate(game.plans):
        if plan is None:
            continue
        n = min(len(plan) - 1, len(obs) - 1 - t)
        if n > 0:
            gaps[t, :n] = np.linalg.norm(np.asarray(plan)[1:n + 1, :coords] - obs[t + 1:t + n + 1], axis=1)
    return gaps


def plan_gaps(game: Game, coords: int | None = None) -> np.ndarray:
    """Mean distance between planned and executed observation k steps ahead, k = 1..H.

    The mean over the replanning times of :func:`plan_gap_matrix` (NaN ignored): the
    gap k steps ahead averaged over every t with a plan for which step t+k was reached.
    """
    return np.nanmean(plan_gap_matrix(game, coords), axis=0)


def basin(angles, successes) -> float:
    """The largest angle a of the sorted grid ``angles`` such that every start from the first to a succeeds.

    Returns the angle before the first failure (``nan`` when the very first fails),
    or the last angle when none fails.
    """
    angles = np.asarray(angles, dtype=float)
    successes = np.asarray(successes, dtype=bool)
    if angles.ndim != 1 or angles.shape != successes.shape or angles.size == 0:
        raise ValueError("angles and successes must be 1-d arrays of the same, non-zero length")
    if np.any(np.diff(angles) <= 0):
        raise ValueError("angles must be strictly increasing")
    fails = np.flatnonzero(~successes)
    if fails.size == 0:
        return float(angles[-1])
    return float(angles[fails[0] - 1]) if fails[0] > 0 else float("nan")


def cells_visited(theta, thetadot, n: int = 64) -> int:
    """Cells of an n x n grid over [-pi, pi) x [-8, 8] that the states (theta, thetadot) visit."""
    n = check_int("n", n)
    th = angle_normalize(np.asarray(theta, dtype=float))
    i = np.clip(((th + np.pi) / (2 * np.pi) * n).astype(int), 0, n - 1)
    j = np.clip(((np.asarray(thetadot, dtype=float) + MAX_SPEED) / (2 * MAX_SPEED) * n).astype(int), 0, n - 1)
    return int(np.unique(i * n + j).size)


def step_prediction_error(step: Callable, data, horizons) -> dict[int, float]:
    """Mean open-loop prediction error of a model ``step(x, u) -> x'`` in observation coordinates
    (one observation (d,) and one input, a scalar when there is one: the local models, the
    Euler-Lagrange model), k steps ahead.

    The protocol of every model's prediction error (:func:`dkrc_lib.evaluate.metrics.open_loop_errors`):
    from every start of every episode of ``data``, the model is rolled out under the recorded
    inputs and compared with the recorded observations. Returns ``{k: mean error}``.
    """
    def batch(x, u):
        return np.stack([step(xi, ui[0] if len(ui) == 1 else ui) for xi, ui in zip(x, u)])

    return open_loop_errors(lambda x: np.asarray(x, dtype=float), batch, lambda x: x, data, horizons)


def input_authority(B, z, umax: float = 2.0) -> float:
    """How far one step of full input moves the state, ``|B| umax``, relative to the spread of ``z``.

    ``z`` (n_samples, n) are the model's states over the data; the spread is the
    root-mean-square distance from their mean. A model whose input barely moves the
    state relative to the data it describes cannot steer it.
    """
    z = np.atleast_2d(np.asarray(z, dtype=float))
    B = np.asarray(B, dtype=float)
    if B.shape[0] != z.shape[1]:
        raise ValueError(f"B has {B.shape[0]} rows but z has {z.shape[1]} columns")
    spread = np.sqrt(((z - z.mean(0)) ** 2).sum(1).mean())
    if spread == 0:
        raise ValueError("z has no spread")
    return float(np.linalg.norm(B) * umax / spread)


def step_times(controller, theta0: float, thetadot0: float, steps: int = 200) -> dict[str, float]:
    """Time of an MPC controller's control steps over one game from ``(theta0, thetadot0)``.

    Parameters
    ----------
    controller
        A policy with an ``mpc`` attribute (:class:`~dkrc_lib.control.mpc.MPC`), whose
        ``solver_seconds`` records the QP solver's own time of every solve.
    theta0, thetadot0
        The game's exact initial state.
    steps
        The game's length.

    Returns
    -------
    dict
        ``median ms/step`` and ``p95 ms/step`` (the whole ``act`` call), ``solver ms (median)``
        (the solver's own time), ``outside the solver ms (median)`` (the median of each
        step's time minus its solver time: cvxpy's parameter handling, lifting, local fits,
        condensing) and ``game wall time (s)`` (the game, environment included).

    Raises
    ------
    TypeError
        If the controller has no MPC.
    """
    mpc = getattr(controller, "mpc", None)
    if mpc is None or not hasattr(mpc, "solver_seconds"):
        raise TypeError(f"{type(controller).__name__} has no MPC whose solver time could be measured")
    controller.reset()
    start = time.perf_counter()
    traj = rollout(controller, theta0, thetadot0, steps=steps)
    wall = time.perf_counter() - start
    solver = np.asarray(mpc.solver_seconds, dtype=float) * 1e3
    total = traj.act_seconds * 1e3
    return {"median ms/step": float(np.median(total)), "p95 ms/step": float(np.percentile(total, 95)),
            "solver ms (median)": float(np.median(solver)),
            "outside the solver ms (median)": float(np.median(total - solver)),
            "game wall time (s)": wall}
