"""Model predictive control of a (lifted) linear model with cvxpy.

The plan minimises

.. math::
    J = \\sum_{k=0}^{H-1} \\left( (C z_k)^\\top Q (C z_k) + R u_k^2 \\right) + z_H^\\top P z_H,
    \\quad z_{k+1} = A_k z_k + B_k u_k + c_k, \\quad |u_k| \\le u_{max},

For a linear model ``A_k = A``, ``B_k = B``, ``c_k = 0``; a time-varying affine
model (local models refitted along the plan, :mod:`dkrc_lib.local`) is passed to
:meth:`MPC.solve_ltv`.

The states are eliminated (the "condensed" form, :math:`Z = \\Phi z_0 + \\Gamma U + \\gamma`),
which leaves a QP in the H torques only,
``minimise ||L U||^2 + f^T U  s.t. |U| <= umax``. It is built once in cvxpy with
``L`` and ``f`` as Parameters (DPP), so a control step only sets ``Parameter.value``
and re-solves it with Clarabel, an interior-point solver.

Clarabel, not OSQP: with the pendulum's unstable mode the condensed Hessian is badly
conditioned at the book's horizon (condition number about 1e6 at H = 30), and OSQP
(first-order ADMM) at cvxpy's default tolerances then stops far from the optimum
while reporting success (a first torque of -1.36 where the optimum is -2.00, tested
in ``tests/test_policies.py``); an interior-point method solves it to optimality in
about ten iterations.

The terminal weight P comes from the discrete Riccati equation of (A, B) when it
has a stabilising solution, else it is 2 C^T Q C (the authors' choice).
"""

from __future__ import annotations

import time
import warnings

import cvxpy as cp
import numpy as np

from ..config import check_choice, check_int, check_positive
from .lqr import dlqr

__all__ = ["MPC"]

_OK = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)


class MPC:
    """Receding-horizon controller for ``z' = A z + B u`` (or a time-varying affine model), |u| <= umax.

    Parameters
    ----------
    A, B
        Model matrices, (n, n) and (n, 1).
    Cz, Q
        Output map and its weight: the stage cost on z is ``(Cz z)^T Q (Cz z)``.
    R
        Torque weight (a positive scalar).
    horizon
        Planning steps, a positive integer.
    terminal
        ``"riccati"`` (falls back to ``"double"`` when the Riccati equation has no
        stabilising solution), ``"double"`` (2 Cz^T Q Cz) or ``"none"``.
    """

    def __init__(self, A, B, Cz, Q, R, horizon: int, umax: float = 2.0,
                 terminal: str = "riccati", solver: str = "CLARABEL"):
        horizon = check_int("horizon", horizon)
        check_choice("terminal", terminal, ("riccati", "double", "none"))
        check_positive("umax", umax)
        check_positive("R", float(np.asarray(R).reshape(-1)[0]))
        A, B, Cz, Q = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, Cz, Q))
        n = A.shape[0]
        if A.shape != (n, n) or B.shape != (n, 1) or Cz.shape[1] != n or Q.shape != (Cz.shape[0],) * 2:
            raise ValueError(f"shapes do not fit: A {A.shape}, B {B.shape}, Cz {Cz.shape}, Q {Q.shape}")
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
            raise ValueError("model matrices must be finite")
        self.n, self.A, self.B = n, A, B
        self.R, self.horizon, self.umax = float(np.asarray(R).reshape(-1)[0]), int(horizon), float(umax)
        self.solver = solver
        self.Qz = Cz.T @ Q @ Cz
        self.terminal = terminal
        P = np.zeros((n, n))
        if terminal == "riccati":
            try:
                _, P, _ = dlqr(A, B, self.Qz + 1e-8 * np.eye(n), [[self.R]])
                if not np.all(np.isfinite(P)):
                    raise ValueError("non-finite Riccati solution")
            except Exception:  # no stabilising solution: the authors' choice instead
                self.terminal = "double"
        if self.terminal == "double":
            P = 2 * self.Qz
        self.P = P
        # block-diagonal state weight over the horizon, terminal block last
        H = self.horizon
        self._W = np.zeros(((H + 1) * n, (H + 1) * n))
        for k in range(H):
            self._W[k * n:(k + 1) * n, k * n:(k + 1) * n] = self.Qz
        self._W[H * n:, H * n:] = P
        self.L = cp.Parameter((H, H), name="L")
        self.f = cp.Parameter(H, name="f")
        self.U = cp.Variable(H, name="U")
        self.problem = cp.Problem(cp.Minimize(cp.sum_squares(self.L @ self.U) + self.f @ self.U),
                                  [cp.abs(self.U) <= self.umax])
        if not self.problem.is_dpp():  # pragma: no cover
            raise RuntimeError("the MPC problem is not DPP")
        self._lti = self._condense(np.repeat(A[None], H, 0), np.repeat(B[None], H, 0), np.zeros((H, n)))
        self.reset()

    def reset(self):
        """Forget the previous plan (start of a game) and the statistics."""
        self.plan_z: np.ndarray | None = None
        self.plan_u: np.ndarray | None = None
        self.fallbacks = 0
        self.solves = 0
        self.solver_seconds: list[float] = []
        self.total_seconds: list[float] = []

    def _condense(self, As, Bs, cs, W=None):
        """Phi, Gamma, gamma with stacked Z = Phi z0 + Gamma U + gamma, and the QP's Hessian factor."""
        W = self._W if W is None else W
        n, H = self.n, self.horizon
        Phi = np.zeros(((H + 1) * n, n))
        Gamma = np.zeros(((H + 1) * n, H))
        gamma = np.zeros((H + 1) * n)
        Phi[:n] = np.eye(n)
        for k in range(H):
            rows, prev = slice((k + 1) * n, (k + 2) * n), slice(k * n, (k + 1) * n)
            Phi[rows] = As[k] @ Phi[prev]
            Gamma[rows] = As[k] @ Gamma[prev]
            Gamma[rows, k] = Bs[k][:, 0]
            gamma[rows] = As[k] @ gamma[prev] + cs[k]
        Hess = Gamma.T @ W @ Gamma + self.R * np.eye(H)
        L = np.linalg.cholesky(0.5 * (Hess + Hess.T)).T
        return Phi, Gamma, gamma, L

    def solve(self, z0) -> float:
        """Plan from ``z0`` with the model (A, B) and return the first torque.

        The plan is kept in ``plan_z`` (H+1, n) and ``plan_u`` (H,). If the solver
        does not return an optimal solution, the previous plan shifted by one step
        is used (zero torque when there is none) and ``fallbacks`` counts it.
        """
        return self.solve_ltv(z0, None, None, None)

    def solve_ltv(self, z0, As, Bs, cs, stage=None) -> float:
        """Plan from ``z0`` with a time-varying affine model ``z_{k+1} = A_k z_k + B_k u_k + c_k``.

        ``As`` (H, n, n), ``Bs`` (H, n, 1), ``cs`` (H, n); all None means the LTI model.
        ``stage``, if given, is ``(Ws, qs)`` with ``Ws`` (H, n, n) and ``qs`` (H, n): a
        time-varying stage cost ``z_k^T W_k z_k + q_k^T z_k`` replacing ``(C z_k)^T Q (C z_k)``.
        """
        start = time.perf_counter()
        z0 = np.asarray(z0, dtype=float).reshape(-1)
        if z0.shape != (self.n,) or not np.all(np.isfinite(z0)):
            raise ValueError(f"z0 must be a finite vector of length {self.n}")
        W, q = self._W, None
        if As is None:
            if stage is not None:
                raise ValueError("a time-varying stage cost needs a time-varying model")
            Phi, Gamma, gamma, L = self._lti
        else:
            As, Bs, cs = np.asarray(As, float), np.asarray(Bs, float), np.asarray(cs, float)
            if As.shape != (self.horizon, self.n, self.n) or Bs.shape != (self.horizon, self.n, 1) \
                    or cs.shape != (self.horizon, self.n):
                raise ValueError("As, Bs, cs must have shapes (H, n, n), (H, n, 1), (H, n)")
            W, q = self._W, None
            if stage is not None:
                Ws, qs = (np.asarray(a, float) for a in stage)
                if Ws.shape != (self.horizon, self.n, self.n) or qs.shape != (self.horizon, self.n):
                    raise ValueError("stage must be (Ws, qs) of shapes (H, n, n), (H, n)")
                W = self._W.copy()
                for k in range(self.horizon):
                    W[k * self.n:(k + 1) * self.n, k * self.n:(k + 1) * self.n] = Ws[k]
                q = np.concatenate([qs.reshape(-1), np.zeros(self.n)])
            Phi, Gamma, gamma, L = self._condense(As, Bs, cs, W)
        self.L.value = L
        self.f.value = 2 * Gamma.T @ W @ (Phi @ z0 + gamma) + (Gamma.T @ q if q is not None else 0.0)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                self.problem.solve(solver=self.solver, warm_start=True)
            status = self.problem.status
        except cp.error.SolverError:
            status = "solver_error"
        stats = self.problem.solver_stats
        self.solves += 1
        if status in _OK and self.U.value is not None:
            self.plan_u = np.clip(np.asarray(self.U.value).reshape(-1), -self.umax, self.umax)
            self.plan_z = (Phi @ z0 + Gamma @ self.plan_u + gamma).reshape(self.horizon + 1, self.n)
            u = float(self.plan_u[0])
        else:
            self.fallbacks += 1
            if self.plan_u is not None:
                self.plan_u = np.append(self.plan_u[1:], 0.0)
                u = float(self.plan_u[0])
            else:
                u = 0.0
            self.plan_z = None
        self.solver_seconds.append((stats.solve_time or 0.0) if stats is not None else 0.0)
        self.total_seconds.append(time.perf_counter() - start)
        return u
