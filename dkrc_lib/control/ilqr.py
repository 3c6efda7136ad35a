"""Iterative LQR: a receding-horizon planner that converges on a nonlinear model.

The plan minimises, over inputs ``u_0 .. u_{H-1}`` within ``|u| <= umax``,

.. math::
    J = \\sum_{k=1}^{H-1} \\ell(z_k) + V_H(z_H) + \\sum_{k=0}^{H-1} u_k^\\top R u_k,
    \\qquad z_{k+1} = f(z_k, u_k),

with the terminal cost ``V_H(z) = z^T P z`` (or a value beyond the horizon,
:mod:`dkrc_lib.control.value`), on a model with ``step`` (f) and ``linearise`` (its Jacobians along
a trajectory). Each iteration
linearises the model along the current plan, models the stage cost ``l`` as a quadratic there
(Gauss-Newton: the cost's ``(W_k, q_k)`` on the outputs ``y = C z``), solves that linear-quadratic
problem by a backward Riccati pass (gains ``k_k``, ``K_k``) and rolls the *model* out with the
feedback ``u_k = clip(u_bar_k + a k_k + K_k (z_k - z_bar_k))``, halving ``a`` until the exact cost
``J`` decreases. The feedback is what makes it converge where repeated open-loop QPs stall: the new
plan is rolled out around the old one instead of diverging along an unstable mode. Inputs that the
bounds clamp are held there (their feedback gain is zeroed, as in box-constrained DDP).

On a linear model with a quadratic cost and inactive bounds the first iteration is the exact
LQ solution (the finite-horizon LQR), and the second finds nothing to improve.

The backward pass, and for a bilinear model ``z' = A z + B u + sum_j u_j N_j z``
(:class:`~dkrc_lib.learn.bilinear.BilinearModel`) the rollouts, are compiled by numba
(``cache=True``: the first use on a machine compiles them, in a few seconds): the same operations
as plain numpy, without its cost per call on 30 small products per pass, which made a control step
of ``dkrc-mpc`` (one input) take about 4 ms instead of 1, and one of the lander's (two inputs)
about 4 ms instead of 1.5. One input has passes of its own, with scalars for the 1 x 1 matrices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["Plan", "QuadraticValue", "ilqr", "rollout", "compile_passes"]


@dataclass
class Plan:
    """What :func:`ilqr` found."""

    u: np.ndarray
    """Inputs (H, m)."""
    z: np.ndarray
    """The model's states under them (H+1, n)."""
    cost: float
    """Their cost J."""
    iterations: int
    """Backward passes made."""
    converged: bool
    """The last iteration moved no input by more than ``tol`` (or could not lower the cost)."""


def rollout(step, z0, us) -> np.ndarray:
    """The states (H+1, n) from ``z0`` under the inputs ``us`` (H, m) of a model's ``step(z, u)``."""
    z = np.empty((len(us) + 1, len(z0)))
    z[0] = z0
    for t, u in enumerate(us):
        z[t + 1] = step(z[t], u)
    return z


class QuadraticValue:
    """The terminal cost ``z^T P z`` as a value object (what :func:`ilqr` ends a plan on unless given
    another): with the Riccati solution as ``P``, a plan of any horizon solves the infinite-horizon
    linear-quadratic problem."""

    def __init__(self, P):
        self.P = np.asarray(P, dtype=float)

    def value(self, z) -> float:
        z = np.asarray(z, dtype=float)
        return float(z @ self.P @ z)

    def derivatives(self, z) -> tuple[np.ndarray, np.ndarray]:
        """Gradient (n,) and Hessian (n, n) of :meth:`value` at ``z``."""
        return 2.0 * self.P @ np.asarray(z, dtype=float), 2.0 * self.P


def _backward(As, Bs, C, Ws, qs, z, u, terminal, R, umax, reg):
    """The gains (k (H, m), K (H, m, n)) of the LQ problem around (z, u); the stage cost of step 0 is a
    constant (the state is given) and is left out, as in :class:`dkrc_lib.control.mpc.MPC`; the
    terminal cost's ``derivatives`` at ``z_H`` start the pass."""
    H = As.shape[0]
    m = Bs.shape[2]
    y = z[:H] @ C.T
    WC = Ws @ C  # (H, p, n)
    lx = 2.0 * np.matmul(y[:, None, :], WC)[:, 0] + qs @ C
    lxx = 2.0 * (C.T @ WC)
    lx[0], lxx[0] = 0.0, 0.0
    Vx, Vxx = (np.ascontiguousarray(a, dtype=float) for a in terminal.derivatives(z[H]))
    if m == 1:
        return _backward_one(np.ascontiguousarray(As), np.ascontiguousarray(Bs[:, :, 0]), lx, lxx, Vx, Vxx,
                             np.ascontiguousarray(u[:, 0]), float(2.0 * R[0] + reg), float(R[0]), float(umax[0]))
    Ruu = 2.0 * np.diag(R) + reg * np.eye(m)
    return _backward_many(np.ascontiguousarray(As), np.ascontiguousarray(Bs), lx, lxx, Vx, Vxx,
                          np.ascontiguousarray(u), Ruu, 2.0 * R, umax)


@njit(cache=True)
def _backward_many(As, Bs, lx, lxx, Vx, Vxx, u, Ruu, R2, umax):  # pragma: no cover - compiled
    """:func:`_backward` for any number of inputs, compiled."""
    H, n = As.shape[0], As.shape[1]
    m = Bs.shape[2]
    k = np.zeros((H, m))
    K = np.zeros((H, m, n))
    Vx, Vxx = Vx.copy(), Vxx.copy()
    for t in range(H - 1, -1, -1):
        A, B = As[t], Bs[t]
        VxxA = Vxx @ A
        Qx = lx[t] + Vx @ A
        Qu = R2 * u[t] + Vx @ B
        Qxx = lxx[t] + A.T @ VxxA
        Quu = Ruu + (B.T @ Vxx) @ B
        Qux = B.T @ VxxA
        Quu_inv = np.linalg.inv(0.5 * (Quu + Quu.T))
        kt, Kt = -(Quu_inv @ Qu), -(Quu_inv @ Qux)
        for j in range(m):  # hold a clamped input at its bound, without feedback
            target = u[t, j] + kt[j]
            if abs(target) > umax[j]:
                kt[j] = min(max(target, -umax[j]), umax[j]) - u[t, j]
                Kt[j] = 0.0
        k[t], K[t] = kt, Kt
        QuuK = Quu @ Kt
        Vx = Qx + kt @ QuuK + Qu @ Kt + kt @ Qux
        Vxx = Qxx + Kt.T @ QuuK + Kt.T @ Qux + Qux.T @ Kt
        Vxx = 0.5 * (Vxx + Vxx.T)
    return k, K


@njit(cache=True)
def _backward_one(As, bs, lx, lxx, Vx, Vxx, u, ruu, r, umax):  # pragma: no cover - compiled
    """:func:`_backward` for one input (scalars where the general pass has 1 x 1 matrices), compiled:
    the same operations as the general pass, without numpy's cost per call on 30 small products."""
    H, n = bs.shape
    k = np.zeros((H, 1))
    K = np.zeros((H, 1, n))
    Vx, Vxx = Vx.copy(), Vxx.copy()
    for t in range(H - 1, -1, -1):
        A, b = As[t], bs[t]
        Vb = Vxx @ b
        Qx = lx[t] + Vx @ A
        Qu = 2.0 * r * u[t] + Vx @ b
        Qxx = lxx[t] + A.T @ (Vxx @ A)
        Quu = ruu + b @ Vb
        Qux = Vb @ A
        target = u[t] - Qu / Quu
        if abs(target) > umax:  # hold a clamped input at its bound, without feedback
            kt = (umax if target > 0 else -umax) - u[t]
            Kt = np.zeros(n)
        else:
            kt, Kt = -Qu / Quu, -Qux / Quu
        k[t, 0] = kt
        K[t, 0] = Kt
        Vx = Qx + Kt * (Quu * kt + Qu) + Qux * kt
        KQ = np.outer(Kt, Qux)
        Vxx = Qxx + Quu * np.outer(Kt, Kt) + KQ + KQ.T
    return k, K


@njit(cache=True)
def _feedback_bilinear(A, b, N, z, u, k, K, a, umax):  # pragma: no cover - compiled
    """The forward pass on a one-input bilinear model ``z' = A z + u (N z + b)``: inputs
    ``clip(u_t + a k_t + K_t (z_new_t - z_t))`` and the states they give, compiled."""
    H = u.shape[0]
    u_new = np.empty_like(u)
    z_new = np.empty_like(z)
    z_new[0] = z[0]
    for t in range(H):
        v = u[t, 0] + a * k[t, 0] + K[t, 0] @ (z_new[t] - z[t])
        v = min(max(v, -umax), umax)
        u_new[t, 0] = v
        z_new[t + 1] = A @ z_new[t] + v * (N @ z_new[t] + b)
    return u_new, z_new


@njit(cache=True)
def _rollout_bilinear(A, b, N, z0, u):  # pragma: no cover - compiled
    """:func:`rollout` of a one-input bilinear model, compiled."""
    z = np.empty((u.shape[0] + 1, z0.shape[0]))
    z[0] = z0
    for t in range(u.shape[0]):
        z[t + 1] = A @ z[t] + u[t, 0] * (N @ z[t] + b)
    return z


@njit(cache=True)
def _feedback_bilinear_many(A, B, N, z, u, k, K, a, umax):  # pragma: no cover - compiled
    """:func:`_feedback_bilinear` for a bilinear model of any number of inputs
    ``z' = A z + B u + sum_j u_j N_j z``, compiled."""
    H, m = u.shape
    u_new = np.empty_like(u)
    z_new = np.empty_like(z)
    z_new[0] = z[0]
    for t in range(H):
        v = u[t] + a * k[t] + K[t] @ (z_new[t] - z[t])
        for j in range(m):
            v[j] = min(max(v[j], -umax[j]), umax[j])
        u_new[t] = v
        zn = A @ z_new[t] + B @ v
        for j in range(m):
            zn += v[j] * (N[j] @ z_new[t])
        z_new[t + 1] = zn
    return u_new, z_new


@njit(cache=True)
def _rollout_bilinear_many(A, B, N, z0, u):  # pragma: no cover - compiled
    """:func:`rollout` of a bilinear model of any number of inputs, compiled."""
    z = np.empty((u.shape[0] + 1, z0.shape[0]))
    z[0] = z0
    for t in range(u.shape[0]):
        zn = A @ z[t] + B @ u[t]
        for j in range(u.shape[1]):
            zn += u[t, j] * (N[j] @ z[t])
        z[t + 1] = zn
    return z


def _feedback(step, z, u, k, K, a, umax):
    """The forward pass of any model's ``step``: as :func:`_feedback_bilinear`."""
    u_new = np.empty_like(u)
    z_new = np.empty_like(z)
    z_new[0] = z[0]
    for t in range(len(u)):
        u_new[t] = np.minimum(np.maximum(u[t] + a * k[t] + K[t] @ (z_new[t] - z[t]), -umax), umax)
        z_new[t + 1] = step(z_new[t], u_new[t])
    return u_new, z_new


def ilqr(model, z0, u_init, cost, stage, P, R, umax, C, iterations: int = 10, tol: float = 1e-3,
         reg: float = 1e-6, steps=(1.0, 0.5, 0.25, 0.125, 0.0625), terminal=None) -> Plan:
    """Plan from ``z0`` by iterative LQR, starting from the inputs ``u_init`` (H, m).

    Parameters
    ----------
    model
        Has ``step(z, u) -> z'`` (one state (n,), one input (m,)) and ``linearise(z_bar, u_bar) ->
        (As, Bs, cs)`` (the affine models around each ``(z_k, u_k)``, H of them).
    cost
        ``cost(z, u) -> float``: the exact J of states (H+1, n) and inputs (H, m).
    stage
        ``stage(z) -> (Ws (H, p, p), qs (H, p))``: the stage cost as a quadratic in ``y = C z``
        around each state ``z_k`` (row 0 is not used).
    P, R, umax, C
        Terminal weight (n, n), input weights (m,), bounds (m,) and output map (p, n).
    terminal
        A terminal cost other than ``z^T P z`` (:class:`QuadraticValue`; then ``P`` is not used): an object whose
        ``derivatives(z)`` gives its gradient (n,) and a positive semidefinite Hessian (n, n) at the
        plan's last state (:mod:`dkrc_lib.control.value`); ``cost`` must include its value.
    iterations, tol
        At most ``iterations`` backward passes; stop when no input moved by more than ``tol``.
    """
    terminal = QuadraticValue(P) if terminal is None else terminal
    step = model.step
    N = getattr(model, "N", None)
    R, umax = np.asarray(R, float).reshape(-1), np.asarray(umax, float).reshape(-1)
    u = np.clip(np.asarray(u_init, float), -umax, umax)
    one = u.shape[1] == 1
    bilinear = None  # a bilinear model: the compiled forward passes
    if N is not None and np.shape(N)[0] == np.shape(model.B)[1] == u.shape[1]:
        A, B, N = (np.ascontiguousarray(x, float) for x in (model.A, model.B, N))
        bilinear = (A, B[:, 0], N[0]) if one else (A, B, N)
    if bilinear is None:
        z = rollout(step, z0, u)
    else:
        z = (_rollout_bilinear if one else _rollout_bilinear_many)(*bilinear, np.asarray(z0, float), u)
    J = cost(z, u)
    done = 0
    for done in range(1, iterations + 1):
        As, Bs, _ = model.linearise(z[:-1], u)
        Ws, qs = stage(z[:-1])
        k, K = _backward(As, Bs, C, Ws, qs, z, u, terminal, R, umax, reg)
        for a in steps:
            if bilinear is None:
                u_new, z_new = _feedback(step, z, u, k, K, a, umax)
            elif one:
                u_new, z_new = _feedback_bilinear(*bilinear, z, u, k, K, float(a), float(umax[0]))
            else:
                u_new, z_new = _feedback_bilinear_many(*bilinear, z, u, k, K, float(a), umax)
            J_new = cost(z_new, u_new)
            if J_new < J:
                break
        else:  # no step lowers the cost: a (local) optimum
            return Plan(u, z, J, done, True)
        moved = float(np.max(np.abs(u_new - u)))
        u, z, J = u_new, z_new, J_new
        if moved <= tol:
            return Plan(u, z, J, done, True)
    return Plan(u, z, J, done, False)


class _TinyBilinear:
    """z' = A z + B u + sum_j u_j N_j z, small and stable: what :func:`compile_passes` plans with."""

    def __init__(self, m: int, n: int = 3):
        rng = np.random.default_rng(0)
        self.A = 0.9 * np.eye(n)
        self.B = 0.1 * rng.standard_normal((n, m))
        self.N = 0.05 * rng.standard_normal((m, n, n))

    def step(self, z, u):
        return self.A @ z + self.B @ u + np.einsum("j,jik,k->i", u, self.N, z)

    def linearise(self, z, u):
        As = self.A[None] + np.einsum("hj,jik->hik", u, self.N)
        Bs = self.B[None] + np.einsum("jik,hk->hij", self.N, z)
        return As, Bs, -np.einsum("hij,hj->hi", Bs - self.B[None], u)


def compile_passes() -> None:
    """Compile the passes of bilinear models (one input and several), or load them from numba's
    cache, by planning once with a tiny model of each: the set-up calls it once (``make``), so that
    the processes a build or the tests start together do not each compile them (seconds each)."""
    n, H = 3, 4
    for m in (1, 2):
        P, R = np.eye(n), np.full(m, 0.1)
        ilqr(_TinyBilinear(m, n), np.ones(n), np.zeros((H, m)),
             lambda z, u: float(np.sum(z**2) + np.sum(R * u**2)),
             lambda z: (np.repeat(np.eye(n)[None], len(z), 0), np.zeros((len(z), n))), P, R, np.ones(m), np.eye(n),
             iterations=2)
