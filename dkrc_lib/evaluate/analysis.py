"""Measurements on games and models that several chapters make.

Each function answers one question the paper asks of a controller or a model:
how far the executed game strays from the plan (:func:`plan_gap_matrix`,
:func:`plan_gaps`), from which starting angles a controller succeeds (:func:`basin`),
how much of the state space a set of games visits (:func:`cells_visited`), how well a model predicts k steps
ahead (:func:`step_prediction_error`), how strongly one step of full torque moves a
model's state (:func:`input_authority`), which n-dimensional model the n largest
eigenvalues of a lifted model's A make (:func:`top_eigen_modes`), how a controller does
from a set of named starts (:func:`play_starts`, :func:`starts_table`), and how long an
MPC's control step takes (:func:`step_times`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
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
    "ModalTruncation",
    "SplitPairError",
    "top_eigen_modes",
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


class SplitPairError(ValueError):
    """The n largest eigenvalues of a real matrix would split a complex-conjugate pair, so
    no real n-dimensional model is made of exactly those modes."""


@dataclass(frozen=True)
class ModalTruncation:
    """The reduced model of :func:`top_eigen_modes`: ``xi = W z`` evolves as
    ``xi' = A xi + B u``, and ``V xi`` is its part of the lifted state ``z``."""

    A: np.ndarray
    """(n, n) the kept modes' dynamics in real modal form: a real eigenvalue on the diagonal,
    a pair ``a +- ib`` (b > 0) as the block ``[[a, b], [-b, a]]``, largest ``|lambda|`` first."""
    B: np.ndarray | None
    """(n, m) ``W @ B`` of the full model (None when no B was given)."""
    eigenvalues: np.ndarray
    """(n,) complex: the kept eigenvalues in the order of ``A``'s coordinates (a pair as
    ``a + ib, a - ib``)."""
    V: np.ndarray
    """(N, n) real basis of the kept modes' invariant subspace (``A_full V = V A``)."""
    W: np.ndarray
    """(n, N) the kept rows of the inverse of the full modal basis: ``W A_full = A W``,
    ``W V = I``; it projects along the modes left out."""


def _real_mode_basis(lam: complex, v: np.ndarray) -> np.ndarray:
    """Unit-norm real basis (N, 1) of a real eigenvalue's eigenvector, or (N, 2) ``[x, y]`` of
    a pair's plane (lam = a + ib, b > 0, ``A [x, y] = [x, y] [[a, b], [-b, a]]``), with x and y
    orthogonal, |x| >= |y|, |x|^2 + |y|^2 = 1 and the largest entry of x positive."""
    if lam.imag == 0:
        basis = np.real(v)[:, None]
    else:
        p, q = np.real(v), np.imag(v)  # x = Re(e^{i phi} v), y = Im(e^{i phi} v) orthogonal:
        phi = 0.5 * np.arctan2(-2 * (p @ q), p @ p - q @ q)  # tan 2 phi = -2 p.q / (p.p - q.q)
        v = v * np.exp(1j * phi)
        basis = np.stack([np.real(v), np.imag(v)], axis=1)
    basis = basis / np.linalg.norm(basis)
    return basis if basis[np.argmax(np.abs(basis[:, 0])), 0] > 0 else -basis


def top_eigen_modes(A, n: int, B=None) -> ModalTruncation:
    """The n-dimensional model made of the modes of the n largest eigenvalues of ``A``.

    The paper (section 4.4) "pick[s] the matrices corresponding to the top n eigenvalues
    from the A and B obtained through DKRC" to compare its N = 8 lifted model with the
    3-dimensional Euler-Lagrange ``A_d``. An eigenvalue corresponds to a mode (an invariant
    subspace of ``A``), not to a lifted coordinate, so we read this as *modal truncation*:
    with ``A = V Lambda V^-1``, keep the modes of the n eigenvalues of largest magnitude and
    return the reduced model in the basis of those modes, ``A_n = W A V_n`` and
    ``B_n = W B`` (``W`` the matching rows of ``V^-1``). This is the reduced-order model of
    dynamic mode decomposition, which the paper cites for reduced-order models.

    Complex eigenvalues are kept real: a conjugate pair ``a +- ib`` is one mode of dimension
    two, written as the block ``[[a, b], [-b, a]]`` (b > 0) on the plane of its eigenvector's
    real and imaginary parts, and a pair is never split. Modes are ordered by ``|lambda|``,
    then by real part (ties beyond that in LAPACK's order).

    What the result does and does not fix: ``A_n`` is unique up to a similarity that
    reorders the modes or changes the basis of a pair's plane, and its coordinates are the
    modes' amplitudes, not the coordinates of ``A_d``; any entry-wise comparison with
    another matrix (eq. pcc) depends on that convention. ``B_n`` depends, in addition, on
    the scaling of the basis (here each mode's basis has unit norm). The eigenvalues of
    ``A_n`` are basis-free. With ``n = N`` the result is ``A`` itself in its modal basis,
    a matrix similar to ``A``.

    Parameters
    ----------
    A
        (N, N) real matrix, diagonalisable.
    n
        How many eigenvalues to keep, 1 <= n <= N.
    B
        Optional (N, m) input matrix ((N,) is read as one column).

    Raises
    ------
    ValueError
        If ``A`` is not a finite square real matrix, ``n`` is not an integer in [1, N],
        ``B`` does not have N rows, or ``A`` is not diagonalisable (its eigenvectors are
        numerically dependent).
    SplitPairError
        If the n-th and (n+1)-th largest eigenvalues are a conjugate pair (a ValueError
        too): a real model keeps both or neither, so n - 1 or n + 1 has to be asked for.

    Examples
    --------
    >>> top_eigen_modes(np.diag([0.5, 0.9, 0.7]), 2).eigenvalues.real
    array([0.9, 0.7])
    """
    A = np.asarray(A)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.size == 0:
        raise ValueError(f"A must be a square matrix, got shape {A.shape}")
    if np.iscomplexobj(A) or not np.all(np.isfinite(A)):
        raise ValueError("A must be a real matrix with finite entries")
    A = A.astype(float)
    N = A.shape[0]
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or not 1 <= n <= N:
        raise ValueError(f"n must be an integer in [1, {N}] (the size of A), got {n!r}")
    n = int(n)
    if B is not None:
        B = np.asarray(B, dtype=float)
        B = B[:, None] if B.ndim == 1 else B
        if B.ndim != 2 or B.shape[0] != N:
            raise ValueError(f"B must have {N} rows (the size of A), got shape {B.shape}")
    lam, vecs = np.linalg.eig(A)
    lam = lam.astype(complex)
    # one mode per real eigenvalue and per conjugate pair (LAPACK returns both members of a
    # pair, exact conjugates; the one with b > 0 stands for it)
    modes = sorted(np.flatnonzero(lam.imag >= 0), key=lambda i: (-abs(lam[i]), -lam[i].real))
    bases = [_real_mode_basis(lam[i], vecs[:, i]) for i in modes]
    full = np.concatenate(bases, axis=1)
    cond = np.linalg.cond(full)
    if not cond < 1e12:
        raise ValueError(f"A is not diagonalisable: its eigenvectors are numerically dependent "
                         f"(condition number {cond:.1e})")
    kept, size = 0, 0
    while size < n:
        dim = bases[kept].shape[1]
        if size + dim > n:
            pair = lam[modes[kept]]
            whole = " or ".join(f"n = {k}" for k in (size, size + 2) if k >= 1)
            raise SplitPairError(
                f"the top {n} eigenvalues of A split the conjugate pair {pair.real:.4g} +- "
                f"{pair.imag:.4g}i (|lambda| = {abs(pair):.4g}); a real model keeps both or "
                f"neither: {whole}")
        size, kept = size + dim, kept + 1
    eigenvalues = np.concatenate([[lam[i]] if lam[i].imag == 0 else [lam[i], np.conj(lam[i])]
                                  for i in modes[:kept]])
    W = np.linalg.inv(full)[:n]
    V = full[:, :n]
    return ModalTruncation(A=W @ A @ V, B=None if B is None else W @ B, eigenvalues=eigenvalues,
                           V=V, W=W)


def step_times(controller, theta0: float, thetadot0: float, steps: int = 200) -> dict[str, float]:
    """Time of an MPC controller's control steps over one game from ``(theta0, thetadot0)``.

    Parameters
    ----------
    controller
        A policy that records its planner's own time of every plan in ``solver_seconds``
        (:class:`~dkrc_lib.control.policies.BilinearILQR`), or whose ``mpc``
        (:class:`~dkrc_lib.control.mpc.MPC`) records its QP solver's.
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
    def solver_seconds():  # the planner's own record, or its QP's (read after the game: reset renews it)
        own = getattr(controller, "solver_seconds", None)
        return own if own is not None else getattr(getattr(controller, "mpc", None), "solver_seconds", None)

    if solver_seconds() is None:
        raise TypeError(f"{type(controller).__name__} has no MPC whose solver time could be measured")
    controller.reset()
    start = time.perf_counter()
    traj = rollout(controller, theta0, thetadot0, steps=steps)
    wall = time.perf_counter() - start
    solver = np.asarray(solver_seconds(), dtype=float) * 1e3
    total = traj.act_seconds * 1e3
    return {"median ms/step": float(np.median(total)), "p95 ms/step": float(np.percentile(total, 95)),
            "solver ms (median)": float(np.median(solver)),
            "outside the solver ms (median)": float(np.median(total - solver)),
            "game wall time (s)": wall}
