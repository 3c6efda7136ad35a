"""A value beyond the horizon: the pendulum's cost-to-go on its two-dimensional state.

A receding plan of H steps that ends without a value of what lies beyond cannot tell a swing-up
that ends well from one that ends badly. The dynamic programming optimum
(:mod:`dkrc_lib.control.optimal`) can, because it values every state. This module gives a planner
the same knowledge from a *model*: :func:`value_iteration` runs the Bellman recursion

.. math::
    V_T \\equiv 0, \\qquad V_t(\\theta, \\dot\\theta) = \\min_{|u| \\le 2} \\; c(\\theta, \\dot\\theta, u)
    + V_{t+1}(\\hat f(\\theta, \\dot\\theta, u))

on a grid of the pendulum's (theta, thetadot), where :math:`\\hat f` is a model's one-step
prediction (:func:`model_transition`: a learned lifted model's lift, step and read-back, or the
exact update), and :class:`TerminalValue` turns one ``V_t`` into a smooth terminal cost with the
derivatives an iterative LQR needs (:func:`dkrc_lib.control.ilqr.ilqr`'s ``terminal``).

On the exact pendulum :func:`value_iteration` is :func:`~dkrc_lib.control.optimal.solve_dp`
(``tests/test_value.py``); on a learned model it needs nothing but that model.
"""

from __future__ import annotations

import numpy as np

from ..config import check_int
from ..envs import MAX_SPEED, MAX_TORQUE, obs_to_state, state_to_obs
from .optimal import ValueGrid, solve_dp

__all__ = ["value_iteration", "model_transition", "TerminalValue"]

CHUNK = 65_536
"""States a model predicts at once in :func:`model_transition` (its lift's activations fit in memory)."""


def model_transition(model):
    """A model's one-step prediction on the pendulum's state, batched:
    ``predict(theta, thetadot, u) -> (theta', thetadot')`` for arrays of one shape.

    The state is lifted (``model.lift_obs`` of ``[cos, sin, thetadot]``), stepped by the model and read
    back (``model.state_of``, then the angle of its (cos, sin)). A bilinear lifted model
    (:class:`~dkrc_lib.learn.bilinear.BilinearModel`, one input) and the exact pendulum
    (:class:`~dkrc_lib.control.local.ExactPendulum`) are stepped as batches.

    Raises
    ------
    ValueError
        If the model is neither, or has more than one input.
    """
    from .local import ExactPendulum

    if getattr(model, "m", None) != 1:
        raise ValueError(f"model_transition needs a model of one input, got {getattr(model, 'm', None)!r}")
    if isinstance(model, ExactPendulum):
        def step(z, u):
            return model._f(z + model.goal, u) - model.goal
    elif getattr(model, "N", None) is not None:
        from ..learn.bilinear import _step as bilinear_step  # the training's batched step

        def step(z, u):
            return bilinear_step(model.A, model.B, model.N, z, u[:, None])
    else:
        raise ValueError(f"model_transition cannot step a {type(model).__name__} as a batch")

    def predict(theta, thetadot, u):
        theta, thetadot, u = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (theta, thetadot, u)))
        obs = state_to_obs(theta.ravel(), thetadot.ravel())
        u = np.clip(u.ravel(), -MAX_TORQUE, MAX_TORQUE)
        th1, thd1 = np.empty(u.size), np.empty(u.size)
        for i in range(0, u.size, CHUNK):  # the lift's activations of a chunk at a time
            part = slice(i, i + CHUNK)
            th1[part], thd1[part] = obs_to_state(model.state_of(step(model.lift_obs(obs[part]), u[part])))
        return th1.reshape(theta.shape), np.clip(thd1, -MAX_SPEED, MAX_SPEED).reshape(theta.shape)

    return predict


def value_iteration(predict, n_theta: int, n_thetadot: int, n_actions: int = 41, steps: int = 200) -> ValueGrid:
    """The ``steps``-step Bellman recursion on a (theta, thetadot) grid for the one-step map
    ``predict`` (:func:`model_transition`), with Gymnasium's cost: the grid, torques and
    interpolation of the optimum's :func:`~dkrc_lib.control.optimal.solve_dp`."""
    return solve_dp(n_theta, n_thetadot, n_actions, steps, predict=predict)


class TerminalValue:
    """A smooth terminal cost ``V(theta, thetadot)`` on a model's lifted state ``z``.

    ``V`` is ``grid.V[t]`` (by default ``t = 0``: the most steps to go, the cost of the whole
    swing-up from each state), fitted by a bicubic spline, periodic in theta. The state is read from
    ``z`` by ``state_of`` (the model's: affine in ``z``, observation coordinates), its angle by
    ``atan2``. :meth:`derivatives` gives the gradient in ``z`` and a Gauss-Newton Hessian: the
    spline's Hessian in (theta, thetadot), its negative eigenvalues set to zero, carried through the
    first derivatives of the read-back (the terms of its second derivatives are left out), so that
    an iterative LQR's backward pass stays convex at the plan's end.
    """

    def __init__(self, grid: ValueGrid, state_of, n: int, t: int = 0, scale: float = 1.0):
        from scipy.interpolate import RectBivariateSpline

        t = check_int("t", t, minimum=0)
        if t > grid.steps:
            raise ValueError(f"t must be at most the grid's {grid.steps} steps, got {t}")
        self.state_of, self.n, self.scale = state_of, check_int("n", n), float(scale)
        V = np.asarray(grid.V[t], dtype=float)
        pad = 3  # periodic in theta: the spline sees three cells beyond each end
        dth = grid.theta[1] - grid.theta[0]
        theta = np.concatenate([grid.theta[0] + dth * np.arange(-pad, 0), grid.theta,
                                grid.theta[-1] + dth * np.arange(1, pad + 1)])
        V = np.concatenate([V[-pad:], V, V[:pad]], axis=0)
        self._spline = RectBivariateSpline(theta, grid.thetadot, V, kx=3, ky=3)
        self._theta0 = float(grid.theta[0])
        self._lo, self._hi = float(grid.thetadot[0]), float(grid.thetadot[-1])
        # the read-back's Jacobian: x = state_of(z) is affine in z
        z0 = np.zeros(self.n)
        x0 = np.asarray(state_of(z0), dtype=float)
        self._Jx = np.stack([np.asarray(state_of(np.eye(self.n)[j]), float) - x0 for j in range(self.n)], axis=1)

    def _state(self, z):
        x = np.asarray(self.state_of(np.asarray(z, dtype=float)), dtype=float)
        th = np.arctan2(x[1], x[0])
        th = (th - self._theta0) % (2 * np.pi) + self._theta0  # within the spline's periodic cell
        return x, th, float(np.clip(x[2], self._lo, self._hi))

    def value(self, z) -> float:
        """``scale * V`` at the state ``z`` encodes."""
        _, th, thd = self._state(z)
        return self.scale * float(self._spline.ev(th, thd))

    def derivatives(self, z) -> tuple[np.ndarray, np.ndarray]:
        """Gradient (n,) and Gauss-Newton Hessian (n, n) of :meth:`value` at ``z``."""
        x, th, thd = self._state(z)
        ev = self._spline.ev
        g = np.array([ev(th, thd, dx=1), ev(th, thd, dy=1)], dtype=float)
        h = np.array([[ev(th, thd, dx=2), ev(th, thd, dx=1, dy=1)],
                      [ev(th, thd, dx=1, dy=1), ev(th, thd, dy=2)]], dtype=float)
        w, Q = np.linalg.eigh(h)
        h = (Q * np.maximum(w, 0.0)) @ Q.T
        r2 = max(x[0] ** 2 + x[1] ** 2, 1e-12)
        J = np.array([[-x[1] / r2, x[0] / r2, 0.0], [0.0, 0.0, 1.0]]) @ self._Jx[:3]  # (2, n)
        return self.scale * (J.T @ g), self.scale * (J.T @ h @ J)
