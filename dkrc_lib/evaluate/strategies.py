"""Control strategies side by side: how two controllers play the same games (the paper's section 4.1).

The paper compares DDPG and DKRC by the way they swing the pendulum up from its
five starts (Figs. traj_*), by where their trajectories go over many games (Fig.
deployment) and by the "energy" of the states they visit (Fig. pendulum_energy).
This module turns each of those readings into numbers:

* :func:`strategy_table` -- per start and controller: when it settles, how much
  torque it spends, where it ends, and which way it swings up (:func:`winding`);
* :func:`start_outcomes` and :func:`compare_strategies` -- the paper's statements start by
  start, and their counts (same direction, who settles sooner, who spends less torque, who
  ends upright);
* :func:`stack_games` and :func:`deployment_summary` -- every state of many games,
  with the paper's :func:`energy`, and how much of the state space they cover;
* :func:`mean_learning_curve` -- the mean over training seeds of a learning curve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..config import check_int
from ..envs import DT, G, L, M, angle_normalize
from .analysis import cells_visited
from .metrics import settling_step
from .rollouts import Game

__all__ = [
    "FINAL_STEPS",
    "energy",
    "mechanical_energy",
    "winding",
    "strategy_row",
    "strategy_table",
    "StrategyComparison",
    "compare_strategies",
    "StartOutcomes",
    "start_outcomes",
    "stack_games",
    "deployment_summary",
    "mean_learning_curve",
]

FINAL_STEPS = 20
"""Steps at the end of a game over which the final angle and torque are averaged."""


def energy(theta, thetadot, u) -> np.ndarray:
    r"""The paper's "energy" of a state and its torque, as the paper defines it (section 4.1).

    .. math:: E = \tfrac12 \dot\theta^2 + \cos\theta + u

    Parameters
    ----------
    theta, thetadot, u
        Angle (rad, upright at 0), angular velocity (rad/s) and torque (N m), arrays
        of one shape (or broadcastable).

    Returns
    -------
    numpy.ndarray
        The term, elementwise.

    Notes
    -----
    This is the term the paper writes, not the pendulum's mechanical energy (which
    would be :math:`\tfrac12 m l^2 \dot\theta^2 + m g l \cos\theta` and has no torque
    in it); it is used as written so that the figure reads as the paper's.

    Examples
    --------
    >>> float(energy(0.0, 2.0, 0.5))
    3.5
    """
    theta, thetadot, u = (np.asarray(v, dtype=float) for v in (theta, thetadot, u))
    return 0.5 * thetadot**2 + np.cos(theta) + u


def mechanical_energy(theta, thetadot) -> np.ndarray:
    r"""The pendulum's mechanical energy (J), kinetic plus potential, zero at the pivot's height:

    .. math:: E = \tfrac12 \tfrac{m l^2}{3} \dot\theta^2 + m g \tfrac{l}{2} \cos\theta

    (a uniform rod of Gymnasium's mass and length about its end, :math:`\theta = 0` upright): the
    reading of the paper's "energy" that a physicist would make, without its torque term. It is
    :math:`m g l / 2` upright at rest and :math:`-m g l / 2` hanging at rest.

    Examples
    --------
    >>> round(float(mechanical_energy(0.0, 0.0)), 3)  # upright at rest: m g l / 2
    5.0
    """
    theta, thetadot = (np.asarray(v, dtype=float) for v in (theta, thetadot))
    inertia = M * L**2 / 3
    return 0.5 * inertia * thetadot**2 + M * G * (L / 2) * np.cos(theta)


def winding(theta) -> int:
    """The number of whole turns of a game's unwrapped angle at its end, ``round(theta[-1] / 2 pi)``.

    Two games from the same start that end with the same winding swung up the same
    way (through the same number of turns, in the same direction).

    Examples
    --------
    >>> winding([3.0, 4.0, 2 * 3.14159])
    1
    """
    theta = np.asarray(theta, dtype=float)
    if theta.ndim != 1 or theta.size == 0:
        raise ValueError("theta must be a non-empty 1-d series")
    return int(np.round(theta[-1] / (2 * np.pi)))


def strategy_row(traj: Game, final_steps: int = FINAL_STEPS) -> dict:
    """How one game was played: its return, settling time, torque, final offset and winding.

    Parameters
    ----------
    traj
        A recorded game.
    final_steps
        Steps at the end over which the final ``|theta|`` and ``|u|`` are averaged.

    Returns
    -------
    dict
        ``return``; ``settles at (s)`` (the time from which the state stays within
        |theta| <= 0.1 rad, |thetadot| <= 0.5 rad/s to the end,
        :func:`~dkrc_lib.evaluate.metrics.settling_step`; ``nan`` if it does not);
        ``mean |u| (N m)`` over the game; ``final |theta| (rad)`` and ``final |u| (N m)``,
        means over the last ``final_steps`` steps; ``winding`` (:func:`winding`); ``success``,
        the book's one success test of a pendulum game (upright at each of its last steps,
        :attr:`~dkrc_lib.evaluate.rollouts.Game.success`).
    """
    final_steps = check_int("final_steps", final_steps)
    step = settling_step(traj.theta, traj.thetadot)
    return {
        "return": traj.ret,
        "settles at (s)": np.nan if step is None else step * DT,
        "mean |u| (N m)": float(np.abs(traj.u).mean()),
        "final |theta| (rad)": float(np.abs(traj.theta_wrapped[-final_steps:]).mean()),
        "final |u| (N m)": float(np.abs(traj.u[-final_steps:]).mean()),
        "winding": winding(traj.theta),
        "success": bool(traj.success),
    }


def strategy_table(runs: dict[str, dict[str, Game]], final_steps: int = FINAL_STEPS) -> pd.DataFrame:
    """:func:`strategy_row` of every game, indexed by (start, method).

    Parameters
    ----------
    runs
        ``{method: {start label: trajectory}}``, every method played from the same starts
        (e.g. :func:`~dkrc_lib.evaluate.analysis.play_starts` of each controller).
    final_steps
        See :func:`strategy_row`.

    Returns
    -------
    pandas.DataFrame
        One row per (start, method), starts in the order of the first method's games.
    """
    if not runs:
        raise ValueError("runs must hold at least one method")
    labels = list(next(iter(runs.values())))
    for method, games in runs.items():
        if list(games) != labels:
            raise ValueError(f"method {method!r} was not played from the same starts as the others")
    rows = [{"start": label, "method": method, **strategy_row(runs[method][label], final_steps)}
            for label in labels for method in runs]
    return pd.DataFrame(rows).set_index(["start", "method"])


@dataclass(frozen=True)
class StrategyComparison:
    """Counts of :func:`compare_strategies`: how ``first`` plays the starts against ``second``."""

    first: str
    """The method the counts are about (e.g. "DDPG")."""
    second: str
    """The method it is compared with (e.g. "DKRC")."""
    n_starts: int
    """Starts played by both."""
    same_winding: int
    """Starts from which both swing up the same way (same :func:`winding`)."""
    right_starts: tuple[str, ...]
    """The starts on the right side (negative initial angle)."""
    first_sooner_right: int
    """Right-side starts from which ``first`` settles sooner (a method that never settles is never sooner)."""
    first_less_torque: int
    """Starts from which ``first`` spends the smaller mean ``|u|``."""
    final_theta: dict
    """Mean over the starts of each method's final ``|theta|`` (rad)."""
    final_u: dict
    """Mean over the starts of each method's final ``|u|`` (N m)."""
    upright_at_end: dict
    """Starts from which each method's game is a success (the book's one success test, :attr:`Game.success`)."""


@dataclass(frozen=True)
class StartOutcomes:
    """Per start, how ``first`` played it against ``second`` (:func:`start_outcomes`): the games
    behind the counts of :func:`compare_strategies`, so that they can be pooled over training seeds."""

    first: str
    second: str
    starts: tuple[str, ...]
    """The starts played by both, in the table's order."""
    same_winding: np.ndarray
    """Per start: both swing up the same way (same :func:`winding`)."""
    right_starts: tuple[str, ...]
    """The starts on the right side (negative initial angle)."""
    first_sooner_right: np.ndarray
    """Per right-side start: ``first`` settles sooner (False where either does not settle: see
    :attr:`both_settle_right`)."""
    first_less_torque: np.ndarray
    """Per start: ``first`` spends the smaller mean ``|u|``."""
    final_theta: dict
    """Per method, per start: the final ``|theta|`` (rad)."""
    final_u: dict
    """Per method, per start: the final ``|u|`` (N m)."""
    upright: dict
    """Per method, per start: the game is a success (the book's one success test, :attr:`Game.success`)."""
    both_settle_right: np.ndarray
    """Per right-side start: both methods settle, so that which is sooner is a measurement."""

    @property
    def both_upright(self) -> np.ndarray:
        """Per start: both games are successes, the games on which a statement about how two
        methods succeed (winding, torque, exactness) is measured: a game that one method loses
        counts neither for nor against such a statement."""
        return self.upright[self.first] & self.upright[self.second]


def start_outcomes(table: pd.DataFrame, first: str, second: str, right_starts) -> StartOutcomes:
    """The paper's statements about two strategies, start by start, from a :func:`strategy_table`.

    Parameters
    ----------
    table
        A :func:`strategy_table` holding both methods.
    first, second
        The two methods (``first`` is the subject of the statements).
    right_starts
        Labels of the starts on the right side of the upright (the paper's "right").

    Returns
    -------
    StartOutcomes

    Notes
    -----
    A settling time is ``nan`` when a method does not settle; "sooner" is then no measurement
    (``first_sooner_right`` is False there and :attr:`StartOutcomes.both_settle_right` says where it
    is one): a method that fails never makes the other the faster.
    """
    methods = set(table.index.get_level_values("method"))
    for m in (first, second):
        if m not in methods:
            raise ValueError(f"method {m!r} is not in the table; it has {sorted(methods)}")
    wide = table.unstack("method")
    wide = wide.loc[list(dict.fromkeys(table.index.get_level_values("start")))]
    right_starts = tuple(right_starts)
    unknown = [s for s in right_starts if s not in wide.index]
    if unknown:
        raise ValueError(f"right_starts {unknown} are not starts of the table")
    settle = wide["settles at (s)"].loc[list(right_starts)]
    both_settle = settle[first].notna() & settle[second].notna()
    sooner = both_settle & (settle[first] < settle[second])
    final = {m: wide[("final |theta| (rad)", m)].to_numpy(float) for m in (first, second)}
    return StartOutcomes(
        first=first,
        second=second,
        starts=tuple(wide.index),
        same_winding=(wide[("winding", first)] == wide[("winding", second)]).to_numpy(bool),
        right_starts=right_starts,
        first_sooner_right=sooner.to_numpy(bool),
        first_less_torque=(wide[("mean |u| (N m)", first)] < wide[("mean |u| (N m)", second)]).to_numpy(bool),
        final_theta=final,
        final_u={m: wide[("final |u| (N m)", m)].to_numpy(float) for m in (first, second)},
        upright={m: wide[("success", m)].to_numpy(bool) for m in (first, second)},
        both_settle_right=both_settle.to_numpy(bool),
    )


def compare_strategies(table: pd.DataFrame, first: str, second: str, right_starts) -> StrategyComparison:
    """The paper's statements about two strategies, counted over the starts of a :func:`strategy_table`
    (the counts of :func:`start_outcomes`; the same arguments).

    Returns
    -------
    StrategyComparison
    """
    per = start_outcomes(table, first, second, right_starts)
    return StrategyComparison(
        first=first,
        second=second,
        n_starts=len(per.starts),
        same_winding=int(per.same_winding.sum()),
        right_starts=per.right_starts,
        first_sooner_right=int(per.first_sooner_right.sum()),
        first_less_torque=int(per.first_less_torque.sum()),
        final_theta={m: float(v.mean()) for m, v in per.final_theta.items()},
        final_u={m: float(v.mean()) for m, v in per.final_u.items()},
        upright_at_end={m: int(v.sum()) for m, v in per.upright.items()},
    )


def stack_games(games) -> dict[str, np.ndarray]:
    """Every recorded state of a set of games, concatenated.

    Returns
    -------
    dict
        ``theta`` (unwrapped), ``theta_w`` (wrapped to [-pi, pi)), ``thetadot``, ``u``,
        ``cost`` (per step) and ``energy`` (:func:`energy`), one entry per step of every game.
    """
    games = list(games)
    if not games:
        raise ValueError("need at least one game")
    out = {k: np.concatenate([getattr(t, k) for t in games]) for k in ("theta", "thetadot", "u", "cost")}
    out["theta_w"] = angle_normalize(out["theta"])
    out["energy"] = energy(out["theta"], out["thetadot"], out["u"])
    return out


def deployment_summary(stacks: dict[str, dict[str, np.ndarray]], grid: int = 64) -> pd.DataFrame:
    """Coverage and energy of each method's games (:func:`stack_games`), one row per method.

    Columns: ``grid cells visited`` (of a ``grid`` x ``grid`` grid over
    [-pi, pi) x [-8, 8], :func:`~dkrc_lib.evaluate.analysis.cells_visited`),
    ``mean energy``, ``median energy`` and ``mean cost per step``.
    """
    return pd.DataFrame({
        m: {"grid cells visited": cells_visited(d["theta"], d["thetadot"], grid),
            "mean energy": float(d["energy"].mean()), "median energy": float(np.median(d["energy"])),
            "mean cost per step": float(d["cost"].mean())}
        for m, d in stacks.items()
    }).T


def mean_learning_curve(histories, steps_key: str = "eval_steps",
                        values_key: str = "eval_returns") -> tuple[np.ndarray, np.ndarray]:
    """The mean over training seeds of a learning curve, up to the shortest seed's.

    Parameters
    ----------
    histories
        Training histories (dicts), one per seed, each with ``steps_key`` and ``values_key``.

    Returns
    -------
    steps, mean
        The common evaluation steps and the mean of the values there.

    Raises
    ------
    ValueError
        If there is no history, or the seeds were evaluated at different steps.
    """
    histories = list(histories)
    if not histories:
        raise ValueError("need at least one history")
    n = min(len(h[values_key]) for h in histories)
    steps = np.asarray(histories[0][steps_key][:n])
    for h in histories[1:]:
        if not np.array_equal(np.asarray(h[steps_key][:n]), steps):
            raise ValueError("the histories were evaluated at different steps")
    return steps, np.mean([np.asarray(h[values_key][:n], dtype=float) for h in histories], axis=0)
