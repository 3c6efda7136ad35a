"""Linear-quadratic regulators on linear models of the pendulum."""

from __future__ import annotations

import control as ct
import numpy as np

from .envs import MAX_TORQUE, obs_to_state

__all__ = ["PENDULUM_Q", "PENDULUM_R", "dlqr", "AngleLQR"]

PENDULUM_Q = np.diag([1.0, 0.1])
"""The environment's state weights on (theta, thetadot)."""
PENDULUM_R = np.array([[0.001]])
"""The environment's torque weight."""


def dlqr(A, B, Q, R) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Discrete-time LQR gain with python-control.

    Minimises :math:`\sum_t x_t^\top Q x_t + u_t^\top R u_t` subject to
    :math:`x_{t+1} = A x_t + B u_t`; the optimal law is :math:`u = -K x`.

    Returns
    -------
    (K, S, E)
        Gain, Riccati solution and closed-loop eigenvalues.
    """
    A, B, Q, R = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, Q, R))
    Q, R = 0.5 * (Q + Q.T), 0.5 * (R + R.T)  # exactly symmetric (C^T Q C is only so up to rounding)
    n, m = B.shape
    if A.shape != (n, n) or Q.shape != (n, n) or R.shape != (m, m):
        raise ValueError(f"shapes do not fit: A {A.shape}, B {B.shape}, Q {Q.shape}, R {R.shape}")
    K, S, E = ct.dlqr(A, B, Q, R)
    return np.asarray(K), np.asarray(S), np.asarray(E)


class AngleLQR:
    """State feedback ``u = clip(-K [wrap(th), thdot], -2, 2)`` from the observation."""

    def __init__(self, K):
        K = np.asarray(K, dtype=float).reshape(1, 2)
        self.K = K

    def reset(self):
        pass

    def act(self, obs) -> np.ndarray:
        th, thd = obs_to_state(obs)
        u = -self.K @ np.array([th, thd])
        return np.clip(u, -MAX_TORQUE, MAX_TORQUE).astype(np.float32)
