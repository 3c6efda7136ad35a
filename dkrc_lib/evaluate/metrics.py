"""Metrics: matrix correlation (the paper's eq. pcc), game success, summary statistics."""

from __future__ import annotations

import numpy as np

from .. import paper
from ..config import check_int
from ..envs import angle_normalize

__all__ = ["pcc", "pcc_range", "settling_step", "is_success", "SUCCESS_ANGLE", "SUCCESS_SPEED", "SUCCESS_STEPS", "mean_ci", "open_loop_errors"]

SUCCESS_ANGLE = float(paper.success_test("angle"))
"""A game succeeds when |theta| <= SUCCESS_ANGLE rad ... (the constants and their reasons:
``data/paper/claims.json``'s ``success_test``)"""
SUCCESS_SPEED = float(paper.success_test("speed"))
"""... and |thetadot| <= SUCCESS_SPEED rad/s ..."""
SUCCESS_STEPS = int(paper.success_test("steps"))
"""... at every one of its last SUCCESS_STEPS steps."""


def pcc(A, B) -> float:
    r"""Pearson correlation coefficient of two matrices of the same shape (eq. pcc).

    .. math::
        r(A, B) = \frac{\sum_{mn} (A_{mn} - \bar A)(B_{mn} - \bar B)}
                       {\sqrt{\sum_{mn} (A_{mn} - \bar A)^2 \sum_{mn} (B_{mn} - \bar B)^2}}

    where the bars are the means over all entries. The value lies in [-1, 1]
    (the paper says [0, 1]; a negative value means anti-correlated entries).

    Raises
    ------
    ValueError
        If the shapes differ, an entry is not finite, or a matrix is constant.

    Examples
    --------
    >>> pcc([[1, 2], [3, 4]], [[2, 4], [6, 8]])
    1.0
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    if A.shape != B.shape:
        raise ValueError(f"pcc needs matrices of the same shape, got {A.shape} and {B.shape}")
    if A.size < 2 or not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise ValueError("pcc needs at least two finite entries in each matrix")
    a, b = A - A.mean(), B - B.mean()
    denom = np.sqrt((a * a).sum() * (b * b).sum())
    if denom == 0:
        raise ValueError("pcc is undefined for a constant matrix")
    return float(np.clip((a * b).sum() / denom, -1.0, 1.0))


def pcc_range(A, B, tol_B) -> tuple[float, float]:
    """Smallest and largest ``pcc(A, B')`` over every ``B'`` with ``|B' - B| <= tol_B`` entrywise.

    Used to ask whether a correlation printed by the paper is consistent with the
    matrix it prints rounded (``tol_B`` = half a unit in the last printed digit).
    Both bounds are found by bounded quasi-Newton optimisation (L-BFGS-B) started
    from ``B``; they are local optima, so the true range contains the returned one.
    """
    from scipy.optimize import minimize

    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    tol = np.broadcast_to(np.asarray(tol_B, dtype=float), B.shape)
    if np.any(tol < 0):
        raise ValueError("tol_B must be non-negative")
    pcc(A, B)  # validates shapes and values
    bounds = list(zip((B - tol).ravel(), (B + tol).ravel()))
    out = []
    for sign in (1.0, -1.0):
        res = minimize(lambda b: sign * pcc(A, b.reshape(B.shape)), B.ravel(), method="L-BFGS-B", bounds=bounds)
        out.append(sign * float(res.fun))
    return min(out), max(out)


def is_success(theta, thetadot) -> bool:
    """Whether a game succeeded: upright (|th| <= 0.1 rad, |thdot| <= 0.5 rad/s) at every
    one of its last 20 steps. ``theta`` is wrapped to [-pi, pi) before the test."""
    theta = np.asarray(theta, dtype=float)
    thetadot = np.asarray(thetadot, dtype=float)
    if theta.shape != thetadot.shape or theta.ndim != 1 or theta.size < SUCCESS_STEPS:
        raise ValueError(f"need two 1-d series of at least {SUCCESS_STEPS} states")
    th = angle_normalize(theta[-SUCCESS_STEPS:])
    return bool(np.all(np.abs(th) <= SUCCESS_ANGLE) and np.all(np.abs(thetadot[-SUCCESS_STEPS:]) <= SUCCESS_SPEED))


def settling_step(theta, thetadot) -> int | None:
    """First step from which the state stays upright (|th| <= 0.1 rad, |thdot| <= 0.5 rad/s)
    to the end of the series; None if it is not upright at the end."""
    theta = angle_normalize(np.asarray(theta, dtype=float))
    inside = (np.abs(theta) <= SUCCESS_ANGLE) & (np.abs(np.asarray(thetadot, dtype=float)) <= SUCCESS_SPEED)
    if inside.size == 0 or not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    return 0 if outside.size == 0 else int(outside[-1] + 1)


def mean_ci(values, confidence: float = 0.95) -> tuple[float, float]:
    """Mean and half-width of its Student-t confidence interval (0 for one value)."""
    values = np.asarray(values, dtype=float).ravel()
    if values.size == 0:
        raise ValueError("mean_ci needs at least one value")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    mean = float(values.mean())
    if values.size == 1:
        return mean, 0.0
    from scipy import special  # Student's t quantile (scipy.stats.t.ppf's own; stats takes a second to import)

    sem = float(values.std(ddof=1) / np.sqrt(values.size))
    return mean, float(special.stdtrit(values.size - 1, 0.5 + confidence / 2) * sem)


def open_loop_errors(lift, step, read, data, horizons, coords: int | None = None) -> dict[int, float]:
    """Mean error of a model's open-loop prediction of the observation, k steps ahead: the book's one
    protocol of prediction error, for every model of either system.

    For every episode and start t, ``z = lift(x_t)`` is rolled k steps with ``z = step(z, u)``
    under the recorded inputs (never re-lifted) and ``read(z)``, the observation it predicts,
    compared with x_{t+k}; the error is the Euclidean norm in the observation's coordinates (the
    first ``coords`` of them, if given: the lander's flight coordinates). ``lift``, ``step`` and
    ``read`` work on batches (samples first); ``data`` has ``obs`` (episodes, T+1, d) and ``u``
    (episodes, T, m), as :class:`~dkrc_lib.learn.transitions.Transitions`. Returns ``{k: mean error}``.
    """
    horizons = sorted({check_int("horizon", h) for h in horizons})
    if not horizons:
        raise ValueError("horizons must name at least one horizon")
    T = data.u.shape[1]
    kmax = horizons[-1]
    if kmax > T:
        raise ValueError(f"horizon {kmax} exceeds the episode length {T}")
    d, m = data.obs.shape[2], data.u.shape[2]
    starts = np.arange(0, T - kmax + 1)
    z = lift(data.obs[:, starts].reshape(-1, d))
    u = np.stack([data.u[:, s:s + kmax] for s in starts], axis=1).reshape(-1, kmax, m)
    truth = np.stack([data.obs[:, s + 1:s + kmax + 1] for s in starts], axis=1).reshape(-1, kmax, d)
    out = {}
    for k in range(1, kmax + 1):
        z = step(z, u[:, k - 1])
        if k in horizons:
            out[k] = float(np.linalg.norm((read(z) - truth[:, k - 1])[:, :coords], axis=1).mean())
    return out
