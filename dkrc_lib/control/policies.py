"""The model-based controllers as policies: ``reset()`` at a game's start, ``act(obs)``.

The lifted MPCs (``LiftedMPC``, ``BilinearRTI``, ``BilinearILQR``) control either system: a task
(:mod:`dkrc_lib.control.task`) says what the model's coordinates, cost, bounds and actions are.
The others are the pendulum's: ``obs`` is Gymnasium's observation ``[cos th, sin th, thdot]`` and
``act`` returns the torque as a float32 array of shape (1,), within [-2, 2] N m. Each policy also has
``name``, ``train_samples`` (environment transitions used to make it) and
``train_seconds``. The registry (:mod:`dkrc_lib.registry`) builds them by name.

============  ==========================================================================
policy        acts by
============  ==========================================================================
LiftedMPC     MPC on a DKRC model's global lifted model z' = A z + B u, cost on C_z z (either system)
LiftedLQR     u = -K z(x) with K the LQR of the lifted model
BilinearRTI   MPC on a bilinear lifted model: one QP along the previous plan (either system)
BilinearILQR  MPC on a bilinear lifted model by iterative LQR on the model itself (either system)
LocalMPC      MPC on local affine models refitted along the previous plan (LTV MPC)
StateMPC      MPC on a fixed linear model of x - x* in observation coordinates
AngleLQR      u = -K [theta, thetadot] with a gain from a model in (theta, thetadot)
============  ==========================================================================
"""

from __future__ import annotations

import time
from functools import partial

import numpy as np

from ..config import check_int, check_positive
from ..envs import GOAL_OBS, MAX_TORQUE, obs_to_state, unit_circle
from ..models.costs import OBS_Q, TORQUE_R
from .estimate import CANDIDATES, CHOSEN, ModelKalman
from .ilqr import QuadraticValue, ilqr
from .lqr import dlqr
from .mpc import MPC, terminal_weight
from .policy import Policy, check_obs as _obs
from .task import MPC_HORIZON, PENDULUM, Task

__all__ = [
    "MPC_HORIZON",
    "Policy",
    "paper_el_mpc",
    "el_lqr",
    "LiftedMPC",
    "LiftedLQR",
    "BilinearRTI",
    "BilinearILQR",
    "dkrc_mpc",
    "dkrc_mpc_kalman",
    "LocalMPC",
    "StateMPC",
    "AngleLQR",
]

_R = float(TORQUE_R[0, 0])


class LiftedMPC(Policy):
    """MPC on a DKRC model's global lifted model: z = z(x), plan with (A, B), cost on C_z z.

    ``task`` (:mod:`~dkrc_lib.control.task`) says what the model's coordinates, cost, bounds and
    actions are: the pendulum's by default, the lander's (``LANDER``, the paper's coding) for the
    lander's faithful DKRC.
    """

    def __init__(self, model, horizon: int | None = None, task: Task = PENDULUM):
        task.check_model(model, "LiftedMPC")
        self.model, self.task = model, task
        self.mpc = MPC(model.A, model.B, model.C_z, task.Q, task.R, task.horizon if horizon is None else horizon,
                       umax=task.umax, terminal=task.terminal)
        self.train_samples, self.train_seconds = model.n_samples, model.train_seconds

    def reset(self):
        self.mpc.reset()

    def act(self, obs):
        return self.task.action(self.mpc.solve(self.model.lift_obs(self.task.read(obs, self.reading))))

    def planned_obs(self) -> np.ndarray | None:
        """The current plan in observation space, through the decoder ((H+1, shown))."""
        if self.mpc.plan_z is None:
            return None
        return self.model.decode(self.mpc.plan_z)[:, :self.task.shown]


class LiftedLQR(Policy):
    """``u = clip(-K z(x))`` with K the discrete LQR of (A, B, C_z^T Q C_z, R).

    Raises
    ------
    ValueError
        At construction, when the Riccati equation has no stabilising solution for
        the learned model.
    """

    def __init__(self, model):
        self.model = model
        Qz = model.C_z.T @ OBS_Q @ model.C_z + 1e-8 * np.eye(model.A.shape[0])
        try:
            self.K, _, self.eigenvalues = dlqr(model.A, model.B, Qz, TORQUE_R)
        except Exception as err:
            raise ValueError(f"no LQR for this lifted model: {err}") from None
        self.train_samples, self.train_seconds = model.n_samples, model.train_seconds

    def act(self, obs):
        u = -self.K @ self.model.lift_obs(self.read(obs))
        return np.clip(u, -MAX_TORQUE, MAX_TORQUE).astype(np.float32)


class _BilinearPlanner(Policy):
    """What the planners on one global bilinear lifted model
    (:class:`~dkrc_lib.learn.bilinear.BilinearModel`) share: the task
    (:mod:`~dkrc_lib.control.task`: the pendulum's by default, ``LANDER_FLIGHT`` for the lander, its
    flight coordinates and engine powers), one of its stage costs (its first by default), the horizon
    (the task's by default), the reading, an optional state estimator and the task's hand rule. Each
    step reads the observation (through the estimator, if any), lifts it, plans (:meth:`_plan`, the
    planner's own) and acts with the plan's first input, unless the hand rule applies. The model is
    never refitted; any model with the bilinear model's interface can be planned on (e.g.
    :class:`~dkrc_lib.control.local.ExactPendulum`, the true dynamics).

    Parameters
    ----------
    cost
        The pendulum's ``"angle"``: the environment's angle cost made quadratic around the plan
        (:func:`~dkrc_lib.models.costs.angle_stage_cost`); ``"obs"``: the quadratic cost on x - x*
        (the task's ``Q``).
    override
        Apply the task's hand rule where it has one (the lander's engines cut on touchdown);
        ``False`` is its ablation.
    estimator
        A state estimator on the model (:class:`~dkrc_lib.control.estimate.ModelKalman`): the plan
        starts from z of its estimate instead of z of the reading alone; None (the default): no filter.
    """

    def __init__(self, model, horizon: int | None, cost: str | None, task: Task, override: bool, estimator):
        self.cost = task.cost(cost)
        task.check_model(model, type(self).__name__)
        self.model, self.task = model, task
        self.horizon = check_int("horizon", task.horizon if horizon is None else horizon)
        self.override = bool(override)
        self.estimator = estimator
        self.train_samples, self.train_seconds = model.n_samples, model.train_seconds

    def reset(self):
        self._reset_plan()
        self._z0 = self._u = None
        self.iterations_used: list[int] = []
        if self.estimator is not None:
            self.estimator.reset()

    def _reset_plan(self) -> None:
        raise NotImplementedError

    def shifted_plan(self) -> np.ndarray | None:
        raise NotImplementedError

    def nominal_inputs(self) -> np.ndarray:
        """The inputs (H, m) the next plan starts from: the previous plan shifted, or zeros."""
        shifted = self.shifted_plan()
        return np.zeros((self.horizon, self.model.m)) if shifted is None else shifted

    def _stage(self, z) -> tuple[np.ndarray, np.ndarray]:
        return self.cost.quadratic(self.model.state_of(z))

    def act(self, obs):
        x = self.task.read(obs, self.reading)
        if self.estimator is not None:
            x = self.estimator.update(x, self._u)
        z0 = self._z0 = self.model.lift_obs(x)
        u = self._u = self._plan(z0)
        held = self.task.override(obs) if self.override else None
        return self.task.action(u) if held is None else held

    def _plan(self, z0) -> np.ndarray:
        raise NotImplementedError

    def planned_z(self) -> np.ndarray | None:
        """The bilinear model's prediction under the planned inputs ((H+1, n))."""
        if self.plan_z is None:
            return None
        return self.model.rollout(self._z0, self.plan_u)

    def planned_obs(self) -> np.ndarray | None:
        """The current plan in the coordinates it is drawn in ((H+1, shown)), read off the lifted states."""
        z = self.planned_z()
        return None if z is None else self.task.shown_coordinates(self.model.state_of(z))


class BilinearRTI(_BilinearPlanner):
    """MPC on a bilinear lifted model by one convex QP per step (a real-time iteration): the previous
    plan's inputs, shifted by one step (the last one repeated), are rolled out with the model from
    z(x); the bilinear model linearised along that rollout
    (:meth:`~dkrc_lib.learn.bilinear.BilinearModel.linearise_along`) is the time-varying affine
    model of the QP (:meth:`~dkrc_lib.control.mpc.MPC.solve_ltv`), whose terminal weight is the
    task's (the pendulum's: the LQR value of the lifted model at the top) or its terminal cost (the
    lander's reward). The first step of a game linearises along zero inputs. The parameters are
    :class:`_BilinearPlanner`'s and ``backend`` (:data:`~dkrc_lib.control.mpc.BACKENDS`).
    """

    def __init__(self, model, horizon: int | None = None, cost: str | None = None, backend: str = "osqp",
                 task: Task = PENDULUM, override: bool = True, estimator=None):
        super().__init__(model, horizon, cost, task, override, estimator)
        self.mpc = MPC(model.A, model.B, model.C_z, task.Q, task.R, self.horizon, umax=task.umax,
                       terminal=task.terminal, backend=backend)
        self.reset()

    def _reset_plan(self) -> None:
        self.mpc.reset()

    @property
    def plan_u(self) -> np.ndarray | None:
        return self.mpc.plan_u

    @property
    def plan_z(self) -> np.ndarray | None:
        return self.mpc.plan_z

    def shifted_plan(self) -> np.ndarray | None:
        return self.mpc.shifted_plan()

    def _plan(self, z0) -> np.ndarray:
        """The first input of one QP along the shifted plan."""
        z_bar, As, Bs, cs = self.model.linearise_along(z0, self.nominal_inputs())
        stage = self._stage(z_bar) if self.cost.time_varying else None  # else the QP's own weight
        terminal = self.cost.terminal(self.model.state_of(z_bar[-1]))
        slope = self.cost.input_slope
        self.iterations_used.append(1)
        return self.mpc.solve_ltv(z0, As, Bs, cs, stage, terminal,
                                  None if slope is None else np.tile(slope, (self.horizon, 1)))


class BilinearILQR(_BilinearPlanner):
    """MPC on a bilinear lifted model by iterative LQR (:func:`~dkrc_lib.control.ilqr.ilqr`) on the
    model itself: the task's stage cost, the input cost and a terminal cost, warm-started from the
    shifted plan, at most ``iterations`` iterations per step (``first_iterations`` at a game's start)
    until no input moves by more than ``tol``. With ``directions``, a game's first plan is made from
    several guesses (:meth:`first_guesses`: full input one way then the other, zero, the model's
    LQR), each iterated ``iterations`` times; the cheapest is refined and kept (the swing-up can go
    either way). The terminal cost is ``z^T P z`` with the task's terminal weight
    (:func:`~dkrc_lib.control.mpc.terminal_weight`), or ``terminal_value``'s, a value beyond the
    horizon (:class:`~dkrc_lib.control.value.TerminalValue`). The other parameters are
    :class:`_BilinearPlanner`'s.
    """

    def __init__(self, model, horizon: int | None = None, cost: str | None = None, iterations: int = 3,
                 first_iterations: int = 30, tol: float = 1e-3, directions: bool = False, task: Task = PENDULUM,
                 override: bool = True, estimator=None, terminal_value=None):
        super().__init__(model, horizon, cost, task, override, estimator)
        if self.cost.terminal(task.goal) is not None:
            raise ValueError(f"the cost {self.cost.name!r} needs a terminal cost iterative LQR does not take: "
                             "plan it with BilinearRTI")
        self.iterations = check_int("iterations", iterations)
        self.first_iterations = check_int("first_iterations", first_iterations)
        self.tol = check_positive("tol", tol)
        self.directions = bool(directions)
        A, B, Cz, Q = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (model.A, model.B, model.C_z, task.Q))
        m = B.shape[1]
        self.R = np.broadcast_to(np.asarray(task.R, dtype=float).reshape(-1), (m,)).copy()
        self.umax = np.broadcast_to(np.asarray(task.umax, dtype=float).reshape(-1), (m,)).copy()
        self.Qz = Cz.T @ Q @ Cz
        self.P, _ = terminal_weight(A, B, self.Qz, self.R, task.terminal)
        self.terminal_value = QuadraticValue(self.P) if terminal_value is None else terminal_value
        try:  # the model's LQR at the goal: a first plan that holds the goal where it can
            self._K = dlqr(model.A, model.B, self.Qz + 1e-8 * np.eye(model.n), np.diag(self.R))[0]
        except Exception:  # no stabilising solution: no such first plan
            self._K = None
        self._step = model.step
        if getattr(model, "N", None) is not None and model.m == 1:  # the bilinear step of one input
            A1, b, N = model.A, model.B[:, 0], model.N[0]
            self._step = lambda z, u: A1 @ z + u[0] * (N @ z + b)
        self.reset()

    def _reset_plan(self) -> None:
        self.plan_u: np.ndarray | None = None
        self.plan_z: np.ndarray | None = None
        self.solves = 0
        self.solver_seconds: list[float] = []

    def shifted_plan(self) -> np.ndarray | None:
        """The previous plan's inputs (H, m) moved one step on, the last one repeated (None before
        the first plan)."""
        return None if self.plan_u is None else np.vstack([self.plan_u[1:], self.plan_u[-1:]])

    def first_guesses(self, z0) -> list[np.ndarray]:
        """The inputs a game's first plan also starts from (with ``directions``): full input one way
        for ``j`` steps and the other way after, for both signs and ``j`` = 0, H/6, 2H/6 ... (the
        swing-up can go either way, with a pump or without), and the model's LQR rolled out."""
        H, umax = self.horizon, self.umax
        out = []
        for j in range(0, H, max(1, H // 6)):
            for sign in (1.0, -1.0):
                u = np.tile(-sign * umax, (H, 1))
                u[:j] = sign * umax
                out.append(u)
        if self._K is not None:
            out.append(self._lqr_inputs(z0))
        return out

    def _lqr_inputs(self, z0) -> np.ndarray:
        """The inputs (H, m) of the model's LQR, ``clip(-K z)``, rolled out on the model from z0."""
        umax, z, us = self.umax, np.asarray(z0, float), np.empty((self.horizon, self.model.m))
        for t in range(self.horizon):
            us[t] = np.clip(-self._K @ z, -umax, umax)
            z = self._step(z, us[t])
        return us

    def trajectory_cost(self, z, us) -> float:
        """The cost the planner minimises, of states z (H+1, n) and inputs us (H, m): the task's stage
        cost of steps 1..H-1, the terminal value (``z_H^T P z_H``, or :attr:`terminal_value`'s) and
        the input cost."""
        stage = self.cost.value(self.model.state_of(z[1:self.horizon]))
        return stage + self.terminal_value.value(z[-1]) + float(np.sum(self.R * us**2))

    def _plan(self, z0) -> np.ndarray:
        """The first input of the plan iterated from the shifted one (from every guess, at a game's
        start with ``directions``)."""
        first, started = self.plan_u is None, time.perf_counter()
        plan = partial(ilqr, self.model, z0, cost=self.trajectory_cost, stage=self._stage, P=self.P,
                       R=self.R, umax=self.umax, C=self.model.C_z, tol=self.tol, terminal=self.terminal_value)
        if first and self.directions:  # a few iterations from every guess, then the cheapest refined
            tried = [plan(u0, iterations=self.iterations)
                     for u0 in [self.nominal_inputs(), *self.first_guesses(z0)]]
            best = min(tried, key=lambda p: p.cost)
            refined = plan(best.u, iterations=self.first_iterations)
            self.iterations_used.append(sum(p.iterations for p in tried) + refined.iterations)
            best = refined
        else:
            best = plan(self.nominal_inputs(), iterations=self.first_iterations if first else self.iterations)
            self.iterations_used.append(best.iterations)
        self.plan_u, self.plan_z = best.u, best.z
        self.solves += 1
        self.solver_seconds.append(time.perf_counter() - started)  # the planner's own time
        return best.u[0]


def dkrc_mpc(model, horizon: int | None = None, estimator=None) -> "BilinearILQR":
    """``dkrc-mpc`` (and ``dkrc-linear-mpc``): MPC on the lifted model by iterative LQR, from both
    directions at a game's start (chosen on the development games, chapter 4); with ``estimator``,
    planned from its estimate (:class:`BilinearRTI`)."""
    return BilinearILQR(model, horizon, directions=True, estimator=estimator)


def dkrc_mpc_kalman(model, horizon: int | None = None, variances: dict | None = None) -> "BilinearILQR":
    """``dkrc-mpc-kalman``: ``dkrc-mpc`` planning from the estimate of an extended Kalman filter on its
    learned model (:class:`~dkrc_lib.control.estimate.ModelKalman`), put back on the unit circle
    after each reading; ``variances`` (``process``, ``reading``) are those of
    :data:`~dkrc_lib.control.estimate.CHOSEN` by default."""
    variances = CANDIDATES[CHOSEN] if variances is None else variances
    return dkrc_mpc(model, horizon, ModelKalman(model, **variances, project=unit_circle))


class LocalMPC(Policy):
    """MPC with local models refitted at every point of the plan (a time-varying affine model).

    At each step the previous plan, shifted by one step and started from the
    measured state, is the linearisation trajectory; the first step (no plan yet)
    rolls the local model out under zero torque. One convex QP per step
    (a real-time iteration of sequential convex programming).

    Parameters
    ----------
    local
        A :class:`~dkrc_lib.control.local.LocalModel` (or ``TrueLocalModel``).
    cost
        ``"obs"``: the quadratic cost on x - x* (``OBS_Q``); ``"angle"``: the
        environment's angle cost made quadratic around the plan
        (:func:`~dkrc_lib.models.costs.angle_stage_cost`).
    """

    def __init__(self, local, horizon: int = MPC_HORIZON, cost: str = "obs",
                 train_samples: int = 0, train_seconds: float = 0.0, backend: str = "osqp"):
        self.cost = PENDULUM.cost(cost)
        self.local = local
        A0, B0, _ = local.fit(GOAL_OBS[None])
        self.horizon = check_int("horizon", horizon)
        self.mpc = MPC(A0[0], B0[0], np.eye(3), OBS_Q, _R, self.horizon, backend=backend)
        self.train_samples, self.train_seconds = train_samples, train_seconds

    def reset(self):
        self.mpc.reset()

    def linearisation_points(self, x0) -> np.ndarray:
        """The H observations the next QP linearises at: the previous plan shifted by one step,
        started at ``x0`` (the local model's zero-torque rollout when there is no plan)."""
        if self.mpc.plan_z is None:
            return self.local.rollout(x0, np.zeros(self.horizon))[:-1]
        return np.vstack([x0[None], self.mpc.plan_z[2:] + GOAL_OBS])

    def act(self, obs):
        x0 = unit_circle(_obs(obs))  # always on the circle, whatever its reading
        points = self.linearisation_points(x0)
        As, Bs, cs = self.local.fit(points)
        stage = self.cost.quadratic(points) if self.cost.time_varying else None  # else the QP's own weight
        return self.mpc.solve_ltv(x0 - GOAL_OBS, As, Bs, cs, stage).astype(np.float32)

    def planned_obs(self) -> np.ndarray | None:
        """The current plan in observation space ((H+1, 3))."""
        return None if self.mpc.plan_z is None else unit_circle(self.mpc.plan_z + GOAL_OBS)


class StateMPC(Policy):
    """MPC on a fixed linear model of e = x - x* in observation coordinates."""

    def __init__(self, A, B, horizon: int = MPC_HORIZON):
        self.mpc = MPC(A, B, np.eye(3), OBS_Q, _R, horizon)

    def reset(self):
        self.mpc.reset()

    def act(self, obs):
        return self.mpc.solve(self.read(obs) - GOAL_OBS).astype(np.float32)


class AngleLQR(Policy):
    """State feedback ``u = clip(-K [wrap(th), thdot], -2, 2)`` from the observation."""

    def __init__(self, K):
        self.K = np.asarray(K, dtype=float).reshape(1, 2)

    def act(self, obs) -> np.ndarray:
        th, thd = obs_to_state(_obs(obs))
        u = -self.K @ np.array([th, thd])
        return np.clip(u, -MAX_TORQUE, MAX_TORQUE).astype(np.float32)


def paper_el_mpc(profile=None, seed: int = 0, horizon: int | None = None) -> StateMPC:
    """el-mpc: MPC on the Euler-Lagrange ZOH model as the paper prints it (eq. zoh_mat)."""
    from .. import paper

    return StateMPC(paper.matrix("A_d"), paper.matrix("B_d"), **({} if horizon is None else {"horizon": horizon}))


def el_lqr(profile=None, seed: int = 0) -> AngleLQR:
    """el-lqr: LQR on the ZOH of the Euler-Lagrange linearisation in (th, thdot)."""
    from ..models import theta_zoh
    from ..models.costs import STATE_Q, TORQUE_R

    K, _, _ = dlqr(*theta_zoh(), STATE_Q, TORQUE_R)
    return AngleLQR(K)
