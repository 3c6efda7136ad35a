"""Model predictive control of a (lifted) linear or time-varying affine model, box-bounded inputs.

The plan minimises

.. math::
    J = \\sum_{k=1}^{H-1} \\left( y_k^\\top W_k y_k + q_k^\\top y_k \\right) + z_H^\\top P z_H
        + \\sum_{k=0}^{H-1} u_k^\\top R u_k,
    \\quad y_k = C z_k, \\quad z_{k+1} = A_k z_k + B_k u_k + c_k, \\quad |u_k| \\le u_{max},

with ``W_k = Q`` and ``q_k = 0`` by default (the cost of ``y_0`` is a constant). For a linear
model ``A_k = A``, ``B_k = B``, ``c_k = 0``; a time-varying affine model (local models
refitted along the plan, :mod:`dkrc_lib.control.local`, or a bilinear lifted model
linearised along the previous plan, :mod:`dkrc_lib.learn.bilinear`) is passed to
:meth:`MPC.solve_ltv`, optionally with a time-varying stage cost ``(W_k, q_k)``.

The states are eliminated (the "condensed" form): with the sensitivities
:math:`z_k = s_k + T_k U` accumulated step by step, ``J = U^T G U + f^T U + const``,
a QP in the ``H m`` inputs only, with box bounds. It is solved in one of two ways,
which give the same plan (``tests/test_mpc.py``):

``"osqp"`` (the default, the fast path)
    When the unconstrained minimiser ``-G^{-1} f / 2`` is within the bounds it is the
    solution (one Cholesky solve). Otherwise OSQP is called directly, set up once with
    the sparsity pattern of ``G``; each step only updates its values, the linear term
    and the warm start (the previous plan shifted by one step), and OSQP's polishing
    step solves the equality-constrained QP of its active set exactly. Without
    polishing, OSQP (first-order ADMM) stops far from the optimum on these badly
    conditioned problems (condition number about 1e6 at H = 30 for the pendulum's
    unstable mode) while reporting success.
``"cvxpy"`` (the reference formulation)
    The same QP as a cvxpy problem, ``minimise ||L U||^2 + f^T U  s.t. |U| <= umax``
    with ``L`` (``G = L^T L``) and ``f`` as Parameters (DPP), solved by Clarabel, an
    interior-point method.

The terminal weight P comes from the discrete Riccati equation of (A, B) with the
stage weight ``C^T Q C`` (the LQR's value at the goal) when it has a stabilising
solution, else it is ``2 C^T Q C`` (the authors' choice).
"""

from __future__ import annotations

import contextlib
import time
import warnings

import numpy as np

from ..config import check_choice, check_int, check_positive
from .lqr import dlqr

__all__ = ["MPC", "BACKENDS", "terminal_weight"]

BACKENDS = ("osqp", "cvxpy")
"""How the condensed QP is solved (see the module's documentation)."""


def terminal_weight(A, B, Qz, R, terminal: str) -> tuple[np.ndarray, str]:
    """The terminal weight P (n, n) of a plan on ``(A, B)`` with the stage weight ``Qz`` and the
    input weights ``R`` (m,), and the kind given: ``"riccati"``, the discrete Riccati solution (the
    LQR's value at the goal), which falls back to ``"double"`` (``2 Qz``, the authors' choice) when
    it has no stabilising solution; ``"double"``; or ``"none"`` (zero)."""
    check_choice("terminal", terminal, ("riccati", "double", "none"))
    n = A.shape[0]
    P = np.zeros((n, n))
    if terminal == "riccati":
        try:
            _, P, _ = dlqr(A, B, Qz + 1e-8 * np.eye(n), np.diag(R))
            if not np.all(np.isfinite(P)):
                raise ValueError("non-finite Riccati solution")
        except Exception:  # no stabilising solution: the authors' choice instead
            terminal = "double"
    if terminal == "double":
        P = 2 * Qz
    return P, terminal


class _Sink:
    """A text stream that drops what is written to it."""

    def write(self, text: str) -> int:
        return len(text)

    def flush(self) -> None:
        pass


_SINK = _Sink()


def _quiet_osqp():
    """Silence OSQP's polishing message ("Polishing not needed ..."), which its Python build
    writes to ``sys.stdout`` whatever its ``verbose`` setting."""
    return contextlib.redirect_stdout(_SINK)


class MPC:
    """Receding-horizon controller for ``z' = A z + B u`` (or a time-varying affine model), |u| <= umax.

    Parameters
    ----------
    A, B
        Model matrices, (n, n) and (n, m).
    Cz, Q
        Output map (p, n) and its weight (p, p): the stage cost is ``(Cz z)^T Q (Cz z)``.
    R
        Input weight: a positive scalar, or m positive weights (a diagonal).
    horizon
        Planning steps, a positive integer.
    umax
        Bound on each input, a positive scalar or m of them.
    terminal
        ``"riccati"`` (falls back to ``"double"`` when the Riccati equation has no
        stabilising solution), ``"double"`` (2 Cz^T Q Cz) or ``"none"``.
    backend
        ``"osqp"`` or ``"cvxpy"`` (:data:`BACKENDS`).
    """

    def __init__(self, A, B, Cz, Q, R, horizon: int, umax=2.0, terminal: str = "riccati",
                 backend: str = "osqp"):
        horizon = check_int("horizon", horizon)
        check_choice("terminal", terminal, ("riccati", "double", "none"))
        self.backend = check_choice("backend", backend, BACKENDS)
        A, B, Cz, Q = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, Cz, Q))
        n = A.shape[0]
        m = B.shape[1] if B.ndim == 2 else 0
        if A.shape != (n, n) or B.shape != (n, m) or m < 1 or Cz.shape[1] != n or Q.shape != (Cz.shape[0],) * 2:
            raise ValueError(f"shapes do not fit: A {A.shape}, B {B.shape}, Cz {Cz.shape}, Q {Q.shape}")
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
            raise ValueError("model matrices must be finite")
        R = np.broadcast_to(np.asarray(R, dtype=float).reshape(-1), (m,)).copy() \
            if np.size(R) in (1, m) else None
        if R is None:
            raise ValueError(f"R must be a scalar or {m} weights")
        for r in R:
            check_positive("R", float(r))
        umax = np.asarray(umax, dtype=float).reshape(-1)
        if umax.size not in (1, m):
            raise ValueError(f"umax must be a scalar or {m} bounds")
        for b in umax:
            check_positive("umax", float(b))
        self.n, self.m, self.A, self.B, self.Cz, self.Q = n, m, A, B, Cz, Q
        self.R, self.horizon = R, int(horizon)
        self.umax = np.broadcast_to(umax, (m,)).copy()
        self.Qz = Cz.T @ Q @ Cz
        self.P, self.terminal = terminal_weight(A, B, self.Qz, R, terminal)
        H, Hm = self.horizon, self.horizon * m
        self._bound = np.tile(self.umax, H)
        self._Rbig = np.diag(np.tile(R, H))
        self._lti = [np.repeat(A[None], H, 0), np.repeat(B[None], H, 0), np.zeros((H, n))]
        # the LTI QP: G is constant and f = F z0 is linear in z0
        self._G_lti, self._F_lti, self._X_lti = self._condense(np.eye(n), *self._lti)
        if self.backend == "osqp":
            from scipy import sparse

            pattern = sparse.triu(np.ones((Hm, Hm)), format="csc")
            self._rows, self._cols = pattern.nonzero()
            order = np.lexsort((self._rows, self._cols))  # CSC order: by column, then row
            self._rows, self._cols = self._rows[order], self._cols[order]
            self._osqp = None  # set up by reset()
        else:
            import cvxpy as cp

            self.L = cp.Parameter((Hm, Hm), name="L")
            self.f = cp.Parameter(Hm, name="f")
            self.U = cp.Variable(Hm, name="U")
            self.problem = cp.Problem(cp.Minimize(cp.sum_squares(self.L @ self.U) + self.f @ self.U),
                                      [cp.abs(self.U) <= self._bound])
            if not self.problem.is_dpp():  # pragma: no cover
                raise RuntimeError("the MPC problem is not DPP")
        self.reset()

    def _setup_osqp(self) -> None:
        """A new OSQP solver of the LTI QP (its sparsity pattern: the dense upper triangle)."""
        import osqp
        from scipy import sparse

        Hm = self.horizon * self.m
        self._osqp = osqp.OSQP()
        self._osqp.setup(sparse.csc_matrix((2 * self._G_lti[self._rows, self._cols], (self._rows, self._cols)),
                                           shape=(Hm, Hm)),
                         np.zeros(Hm), sparse.identity(Hm, format="csc"), -self._bound, self._bound,
                         verbose=False, polishing=True, polish_refine_iter=5, eps_abs=1e-4, eps_rel=1e-4,
                         max_iter=20_000)
        self._status_ok = (osqp.SolverStatus.OSQP_SOLVED,)
        self._loaded_lti = True

    def __getstate__(self) -> dict:
        """The MPC without its OSQP solver, which does not pickle: the copy (:meth:`__setstate__`)
        is the MPC as its next :meth:`reset` leaves it, and every game starts with one, so a copy
        sent to another process (a Ray task) plays each game as the original would."""
        state = self.__dict__.copy()
        state.pop("_status_ok", None)
        state["_osqp"] = None
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if self.backend == "osqp":
            self._setup_osqp()

    def reset(self):
        """Forget the previous plan (start of a game) and the statistics; a new OSQP solver, so that
        a game does not depend on the games played before it (the solver keeps its duals and
        step size from one solve to the next)."""
        if self.backend == "osqp":
            self._setup_osqp()
        self.plan_z: np.ndarray | None = None
        self.plan_u: np.ndarray | None = None
        self.fallbacks = 0
        self.solves = 0
        self.qp_solves = 0
        self.tight_solves = 0
        self.solver_seconds: list[float] = []
        self.total_seconds: list[float] = []

    def _condense(self, s0, As, Bs, cs, Ws=None, qs=None, terminal=None, linear=None):
        """The QP's ``G`` (Hm, Hm) and linear term ``f`` for the free response starting at ``s0``,
        and ``X`` (H+1, n, Hm + r): ``z_k = X[k, :, Hm:] @ s0' + X[k, :, :Hm] @ U``.

        ``s0`` is z0 (n,) (then r = 1 and ``X[k, :, Hm]`` is the free response, ``c_k`` included),
        or the identity (n, n) with ``cs = 0`` and ``qs = None`` (then r = n and f (Hm, n) is the
        linear map from z0). The sensitivities and the free response are propagated together, one
        matrix product per step; the stage terms are then summed in a few batched products.
        """
        n, m, H = self.n, self.m, self.horizon
        Hm = H * m
        vector = s0.ndim == 1
        r = 1 if vector else s0.shape[1]
        X = np.zeros((H + 1, n, Hm + r))
        X[0, :, Hm:] = s0[:, None] if vector else s0
        for k in range(H):
            np.matmul(As[k], X[k], out=X[k + 1])
            X[k + 1, :, k * m:(k + 1) * m] += Bs[k]
            if vector:
                X[k + 1, :, Hm] += cs[k]
        Y = self.Cz @ X[1:H]  # outputs of steps 1..H-1: (H-1, p, Hm + r)
        WY = (self.Q if Ws is None else Ws[1:H]) @ Y
        Yu = Y[..., :Hm].reshape(-1, Hm)
        G = self._Rbig + Yu.T @ WY[..., :Hm].reshape(-1, Hm)
        f = 2 * (Yu.T @ WY[..., Hm:].reshape(-1, r))
        if qs is not None:
            f += (Yu.T @ qs[1:H].reshape(-1))[:, None]
        if terminal is None:  # z_H^T P z_H
            TH, sH = X[H, :, :Hm], X[H, :, Hm:]
            PT = self.P @ TH
            G += TH.T @ PT
            f += 2 * (PT.T @ sH)
        else:  # y_H^T W y_H + q^T y_H on the outputs y_H = Cz z_H
            W, q = terminal
            Y_H = self.Cz @ X[H]
            WT = W @ Y_H[:, :Hm]
            G += Y_H[:, :Hm].T @ WT
            f += 2 * (WT.T @ Y_H[:, Hm:]) + (Y_H[:, :Hm].T @ q)[:, None]
        if linear is not None:
            f += linear.reshape(-1)[:, None]
        return 0.5 * (G + G.T), (f[:, 0] if vector else f), X

    def solve(self, z0) -> np.ndarray:
        """Plan from ``z0`` with the model (A, B) and return the first input, shape (m,).

        The plan is kept in ``plan_z`` (H+1, n) and ``plan_u`` (H, m). If the solver
        does not return an optimal solution, the previous plan shifted by one step
        is used (zero input when there is none) and ``fallbacks`` counts it.
        """
        return self.solve_ltv(z0, None, None, None)

    def solve_ltv(self, z0, As, Bs, cs, stage=None, terminal=None, linear=None) -> np.ndarray:
        """Plan from ``z0`` with a time-varying affine model ``z_{k+1} = A_k z_k + B_k u_k + c_k``.

        ``As`` (H, n, n), ``Bs`` (H, n, m), ``cs`` (H, n); all None means the LTI model.
        ``stage``, if given, is ``(Ws, qs)`` with ``Ws`` (H, p, p) and ``qs`` (H, p): a
        time-varying stage cost ``y_k^T W_k y_k + q_k^T y_k`` on the outputs ``y = Cz z``,
        replacing ``y^T Q y``; ``terminal``, if given, is ``(W (p, p), q (p,))``: the terminal cost
        ``y_H^T W y_H + q^T y_H`` instead of ``z_H^T P z_H``; ``linear`` (H, m), if given, adds
        ``sum_k linear_k^T u_k`` to the input cost (a fuel cost).
        """
        start = time.perf_counter()
        z0 = np.asarray(z0, dtype=float).reshape(-1)
        if z0.shape != (self.n,) or not np.all(np.isfinite(z0)):
            raise ValueError(f"z0 must be a finite vector of length {self.n}")
        H, n, m = self.horizon, self.n, self.m
        if As is None:
            if stage is not None or terminal is not None or linear is not None:
                raise ValueError("a time-varying cost needs a time-varying model")
            G, f, X = self._G_lti, self._F_lti @ z0, self._X_lti
            free = X[:, :, H * m:] @ z0
        else:
            As, Bs, cs = np.asarray(As, float), np.asarray(Bs, float), np.asarray(cs, float)
            if As.shape != (H, n, n) or Bs.shape != (H, n, m) or cs.shape != (H, n):
                raise ValueError(f"As, Bs, cs must have shapes (H, n, n), (H, n, m), (H, n) = {(H, n, n)}, {(H, n, m)}, {(H, n)}")
            Ws = qs = None
            if stage is not None:
                Ws, qs = (np.asarray(a, float) for a in stage)
                p = self.Cz.shape[0]
                if Ws.shape != (H, p, p) or qs.shape != (H, p):
                    raise ValueError(f"stage must be (Ws, qs) of shapes (H, p, p), (H, p) = {(H, p, p)}, {(H, p)}")
            if terminal is not None:
                terminal = tuple(np.asarray(a, float) for a in terminal)
                if terminal[0].shape != (p := self.Cz.shape[0], p) or terminal[1].shape != (p,):
                    raise ValueError(f"terminal must be (W, q) of shapes (p, p), (p,) = {(p, p)}, {(p,)}")
            if linear is not None:
                linear = np.asarray(linear, float)
                if linear.shape != (H, m):
                    raise ValueError(f"linear must have shape (H, m) = {(H, m)}, got {linear.shape}")
            G, f, X = self._condense(z0, As, Bs, cs, Ws, qs, terminal, linear)
            free = X[:, :, H * m]
        U, solver_seconds = self._solve_qp(G, f, As is None)
        self.solves += 1
        if U is not None:
            U = np.clip(U, -self._bound, self._bound)
            self.plan_u = U.reshape(H, m)
            self.plan_z = free + X[:, :, :H * m] @ U  # the model's states under the plan
        else:
            self.fallbacks += 1
            if self.plan_u is not None:
                self.plan_u = np.vstack([self.plan_u[1:], np.zeros((1, m))])
            self.plan_z = None
        u = self.plan_u[0].copy() if self.plan_u is not None else np.zeros(m)
        self.solver_seconds.append(solver_seconds)
        self.total_seconds.append(time.perf_counter() - start)
        return u

    def shifted_plan(self) -> np.ndarray | None:
        """The previous plan's inputs (H, m) moved one step on, the last one repeated (None before
        the first plan): the warm start of the next QP, and the inputs an LTV MPC linearises along."""
        if self.plan_u is None:
            return None
        return np.vstack([self.plan_u[1:], self.plan_u[-1:]])

    def _warm(self) -> np.ndarray:
        shifted = self.shifted_plan()
        return np.zeros(self.horizon * self.m) if shifted is None else shifted.reshape(-1)

    def _solve_qp(self, G, f, lti: bool):
        """The minimiser of ``U^T G U + f^T U`` within the bounds (None when the solver fails), and the
        solver's seconds."""
        start = time.perf_counter()
        if self.backend == "osqp":
            try:
                U = np.linalg.solve(G, -0.5 * f)
            except np.linalg.LinAlgError:
                return None, time.perf_counter() - start
            if np.all(np.abs(U) <= self._bound * (1 + 1e-9)):
                return U, time.perf_counter() - start
            self.qp_solves += 1
            if lti and self._loaded_lti:
                self._osqp.update(q=f)
            else:  # the values of G change; its sparsity pattern (dense upper triangle) does not
                self._osqp.update(q=f, Px=2 * G[self._rows, self._cols])
            self._loaded_lti = lti
            self._osqp.warm_start(x=self._warm())
            with _quiet_osqp():
                res = self._osqp.solve(raise_error=False)
                if res.info.status_polish != 1:  # polishing failed: tighten, go on from where it stopped
                    self._osqp.update_settings(eps_abs=1e-8, eps_rel=1e-8)
                    res = self._osqp.solve(raise_error=False)
                    self._osqp.update_settings(eps_abs=1e-4, eps_rel=1e-4)
                    self.tight_solves += 1
            ok = res.info.status_val in self._status_ok and res.x is not None and np.all(np.isfinite(res.x))
            return (np.asarray(res.x) if ok else None), time.perf_counter() - start
        import cvxpy as cp

        self.qp_solves += 1
        try:
            self.L.value = np.linalg.cholesky(G).T
        except np.linalg.LinAlgError:
            return None, time.perf_counter() - start
        self.f.value = f
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                self.problem.solve(solver="CLARABEL", warm_start=True)
            status = self.problem.status
        except cp.error.SolverError:
            status = "solver_error"
        ok = status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and self.U.value is not None
        return (np.asarray(self.U.value).reshape(-1) if ok else None), time.perf_counter() - start
