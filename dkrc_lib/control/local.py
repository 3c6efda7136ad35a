"""Local linear models refitted around a point, for replanning along the MPC's plan.

The paper's introduction describes DKRC as "combining a global model of the
system dynamics and a local model for local replanning". This module is that
local model: around a query observation :math:`\\bar x` it fits an affine model

.. math::
    e_{t+1} = A(\\bar x)\\, e_t + B(\\bar x)\\, u_t + c(\\bar x), \\qquad e = x - x^*,

by the normal equations of eq. absol, weighted by a Gaussian kernel
:math:`w_i = \\exp(-\\lVert \\phi(x_i) - \\phi(\\bar x) \\rVert^2 / 2\\sigma^2)` over the
``k`` nearest training transitions (:math:`\\phi(x) = [\\cos\\theta, \\sin\\theta, \\dot\\theta/8]`),
with a small ridge pulling the fit towards the global least-squares model so
that it stays defined where data are sparse:

.. math::
    M(\\bar x) = \\arg\\min_M \\sum_i w_i \\lVert e_{i}' - M [e_i; u_i; 1] \\rVert^2
    + \\lambda \\lVert M - M_{global} \\rVert_F^2
    + w_* k(x^*, \\bar x) \\lVert M [0; 0; 1] \\rVert^2 .

The last term is the goal as a known equilibrium (zero torque keeps the
pendulum upright), the same prior knowledge DKRC builds into its lift with
:math:`z(x^*) = 0`: near the goal it removes the affine term's bias, which would
otherwise let the controller settle slightly off the top.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..config import check_int, check_positive
from ..envs import GOAL_OBS
from ..envs import OBS_SCALE, obs_to_state, pendulum_step, state_to_obs, unit_circle
from ..learn.transitions import Transitions
from .ilqr import rollout as step_rollout

__all__ = ["LocalModel", "TrueLocalModel", "ExactPendulum", "local_dkrc_data", "dkrc_local_mpc", "dkrc_local_controller"]


def _features(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x)
    return (x * OBS_SCALE).astype(x.dtype, copy=False)  # exact: the scale is a power of 2


class LocalModel:
    """Kernel-weighted affine models of the state, refitted on demand.

    Parameters
    ----------
    data
        Training transitions.
    k
        Nearest transitions used for each fit.
    sigma
        Kernel width in the feature space [cos th, sin th, thdot / 8].
    ridge
        Weight lambda of the pull towards the global model.
    goal_weight
        Weight w_* of the goal as a virtual transition x* -> x* under u = 0 (0: off).
    """

    def __init__(self, data: Transitions, k: int = 128, sigma: float = 0.1, ridge: float = 1e-3,
                 goal_weight: float = 100.0):
        if not isinstance(data, Transitions):
            raise TypeError(f"data must be Transitions, got {type(data).__name__}")
        x0, u, x1 = data.pairs()
        if check_int("k", k, minimum=4) > len(u):
            raise ValueError(f"k must be an integer in [4, {len(u)}], got {k!r}")
        self.k = k
        self.sigma, self.ridge = check_positive("sigma", sigma), check_positive("ridge", ridge)
        self.goal_weight = check_positive("goal_weight", goal_weight, allow_zero=True)
        self._phi = np.hstack([x0 - GOAL_OBS, u, np.ones((len(u), 1))])
        self._y = x1 - GOAL_OBS
        self._tree = cKDTree(_features(x0))
        self.M_global = np.linalg.lstsq(self._phi, self._y, rcond=None)[0].T  # (3, 5)
        self.n_samples = len(u)

    def fit(self, xq) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Local models at the observations ``xq`` (h, 3): ``As`` (h, 3, 3), ``Bs`` (h, 3, 1), ``cs`` (h, 3)."""
        xq = unit_circle(np.atleast_2d(xq))
        dist, idx = self._tree.query(_features(xq), k=self.k)
        w = np.exp(-0.5 * (dist / self.sigma) ** 2)
        P, Y = self._phi[idx], self._y[idx]  # (h, k, 5), (h, k, 3)
        Pw = P * w[:, :, None]
        G = np.matmul(Pw.transpose(0, 2, 1), P) + self.ridge * np.eye(5)
        if self.goal_weight:
            # the virtual transition e = 0, u = 0 -> e' = 0: regressor [0, 0, 0, 0, 1], target 0
            w_goal = self.goal_weight * np.exp(-0.5 * (np.linalg.norm(_features(xq) - _features(GOAL_OBS), axis=1) / self.sigma) ** 2)
            G[:, 4, 4] += w_goal
        V = np.matmul(Y.transpose(0, 2, 1), Pw) + self.ridge * self.M_global
        M = np.linalg.solve(G, V.transpose(0, 2, 1)).transpose(0, 2, 1)  # (h, 3, 5)
        return M[:, :, :3], M[:, :, 3:4], M[:, :, 4]

    def rollout(self, x0, us) -> np.ndarray:
        """Predict observations from ``x0`` under ``us``, refitting at every step ((k+1, 3))."""
        xs = [unit_circle(np.asarray(x0, dtype=float))]
        for u in np.asarray(us, dtype=float).reshape(-1):
            A, B, c = self.fit(xs[-1][None])
            e = xs[-1] - GOAL_OBS
            xs.append(unit_circle(A[0] @ e + B[0, :, 0] * u + c[0] + GOAL_OBS))
        return np.array(xs)


class TrueLocalModel:
    """The exact local models of Gymnasium's update (finite-difference Jacobians), same interface as
    :class:`LocalModel`: a reference that separates the planner's own limits from the learned models' errors."""

    n_samples = 0

    def __init__(self, h: float = 1e-6):
        self.h = h

    @staticmethod
    def _f(x, u):
        th, thd = obs_to_state(x)
        return state_to_obs(*pendulum_step(th, thd, u))

    def fit(self, xq):
        xq = unit_circle(np.atleast_2d(xq))
        h, n = self.h, len(xq)
        u0 = np.zeros(n)
        f0 = self._f(xq, u0)
        A = np.empty((n, 3, 3))
        for j in range(3):
            e = np.zeros(3)
            e[j] = h
            A[:, :, j] = (self._f(unit_circle(xq + e), u0) - self._f(unit_circle(xq - e), u0)) / (2 * h)
        B = ((self._f(xq, u0 + h) - self._f(xq, u0 - h)) / (2 * h))[:, :, None]
        # affine term in e = x - x*: f(x) ~= f0 + A (x - xq)  =>  e' = A e + (f0 - A (xq - x*) - x*)
        c = f0 - np.einsum("hij,hj->hi", A, xq - GOAL_OBS) - GOAL_OBS
        return A, B, c

    def rollout(self, x0, us):
        xs = [unit_circle(np.asarray(x0, dtype=float))]
        for u in np.asarray(us, dtype=float).reshape(-1):
            xs.append(self._f(xs[-1][None], np.array([u]))[0])
        return np.array(xs)


class ExactPendulum:
    """Gymnasium's update as a model with the interface of a bilinear lifted model (``lift_obs``,
    ``state_of``, ``step``, ``rollout``, ``linearise``, ``A``, ``B``, ``C_z``): its state is
    ``e = x - x*`` in observation coordinates, its Jacobians are central finite differences at each
    ``(x_k, u_k)``. A planner run on it shows what the planner itself can reach, with no model error.
    """

    d, m, n = 3, 1, 3
    n_samples, train_seconds = 0, 0.0
    goal = GOAL_OBS

    def __init__(self, h: float = 1e-6):
        self.h = h
        self.C_z = np.eye(3)
        A, B = self.linearise(np.zeros((1, 3)), np.zeros((1, 1)))[:2]
        self.A, self.B = A[0], B[0]

    _f = staticmethod(TrueLocalModel._f)  # Gymnasium's update in observation coordinates

    def lift_obs(self, obs) -> np.ndarray:
        return unit_circle(np.asarray(obs, dtype=float)) - GOAL_OBS

    def state_of(self, z) -> np.ndarray:
        return np.asarray(z) + GOAL_OBS

    def step(self, z, u) -> np.ndarray:
        return self._f(np.asarray(z) + GOAL_OBS, np.asarray(u, dtype=float).reshape(-1)[0]) - GOAL_OBS

    def rollout(self, z0, us) -> np.ndarray:
        return step_rollout(self.step, np.asarray(z0, dtype=float), np.asarray(us, dtype=float).reshape(-1, 1))

    def linearise(self, z_bar, u_bar):
        """``(As (h, 3, 3), Bs (h, 3, 1), cs (h, 3))`` with ``e' ~= A_k e + B_k u + c_k`` near each point."""
        x = np.atleast_2d(z_bar) + GOAL_OBS
        u = np.asarray(u_bar, dtype=float).reshape(-1)
        h = self.h
        A = np.empty((len(x), 3, 3))
        for j in range(3):
            dx = np.zeros(3)
            dx[j] = h
            A[:, :, j] = (self._f(x + dx, u) - self._f(x - dx, u)) / (2 * h)
        B = ((self._f(x, u + h) - self._f(x, u - h)) / (2 * h))[:, :, None]
        c = self._f(x, u) - GOAL_OBS - np.einsum("hij,hj->hi", A, x - GOAL_OBS) - B[:, :, 0] * u[:, None]
        return A, B, c

    def linearise_along(self, z0, u_bar):
        z = self.rollout(z0, np.asarray(u_bar)[:-1])
        return (z, *self.linearise(z, u_bar))


def local_dkrc_data(profile, seed: int, transitions: int | None = None) -> Transitions:
    """The transitions of the DKRC models of this profile and seed (all of them, K = n_transitions),
    which DKRC-local fits its local models to."""
    from ..learn.transitions import collect_transitions
    from ..recipes import dkrc_config

    cfg = dkrc_config("state-kept", profile, transitions=transitions)
    return collect_transitions(cfg.n_transitions, cfg.episode_steps, seed, cfg.starts)


def dkrc_local_mpc(data: Transitions, horizon: int | None = None, **local_options):
    """DKRC-local on these transitions: local models (:class:`LocalModel`) refitted along the plan,
    the environment's angle cost. ``local_options`` go to :class:`LocalModel` (``k`` is capped
    at the number of transitions)."""
    import time

    from .policies import LocalMPC

    start = time.perf_counter()
    local_options.setdefault("k", min(128, data.n))
    local = LocalModel(data, **local_options)
    kwargs = {} if horizon is None else {"horizon": horizon}
    return LocalMPC(local, cost="angle", train_samples=data.n, train_seconds=time.perf_counter() - start, **kwargs)


def dkrc_local_controller(profile, seed: int, transitions: int | None = None, horizon: int | None = None):
    """``dkrc-local-mpc``: DKRC-local on its profile's transitions (``train_seconds`` includes collecting them)."""
    import time

    start = time.perf_counter()
    controller = dkrc_local_mpc(local_dkrc_data(profile, seed, transitions), horizon)
    controller.train_seconds = time.perf_counter() - start
    return controller
