"""The discrete-time linear-quadratic regulator, with python-control."""

from __future__ import annotations

import numpy as np

__all__ = ["dlqr"]


def dlqr(A, B, Q, R) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Discrete-time LQR gain with python-control.

    Minimises :math:`\sum_t x_t^\top Q x_t + u_t^\top R u_t` subject to
    :math:`x_{t+1} = A x_t + B u_t`; the optimal law is :math:`u = -K x`.

    Returns
    -------
    (K, S, E)
        Gain, Riccati solution and closed-loop eigenvalues.

    Raises
    ------
    ValueError
        If the shapes do not fit.
    """
    A, B, Q, R = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, Q, R))
    Q, R = 0.5 * (Q + Q.T), 0.5 * (R + R.T)  # exactly symmetric (C^T Q C is only so up to rounding)
    n, m = B.shape
    if A.shape != (n, n) or Q.shape != (n, n) or R.shape != (m, m):
        raise ValueError(f"shapes do not fit: A {A.shape}, B {B.shape}, Q {Q.shape}, R {R.shape}")
    import control as ct  # here: python-control loads SciPy's signal and stats modules (seconds)

    K, S, E = ct.dlqr(A, B, Q, R)
    return np.asarray(K), np.asarray(S), np.asarray(E)
