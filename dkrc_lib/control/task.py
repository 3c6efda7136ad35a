"""A task: all that a model-based controller needs to know of the system it controls.

One :class:`Task` per system and coding holds the map from an observation to the learned model's
coordinates, the goal, the stage cost, the input bounds and the map from planned inputs to actions,
with the sizes of the environment's spaces (no environment is made at import). The MPCs of :mod:`dkrc_lib.control.policies`
(``LiftedMPC``, ``BilinearRTI``) are written once against it, for both systems:

===================  ==========================================================================
task                 what the model sees and plans
===================  ==========================================================================
``PENDULUM``         ``[cos th, sin th, thdot]`` read on the unit circle (or raw, the paper's
                     reading), the torque; the environment's cost ``th^2 + 0.1 thdot^2 + 0.001 u^2``
``LANDER``           the paper's coding of the Lunar Lander: the 8 raw observations, the 2 raw
                     actions in [-1, 1]; a quadratic cost towards "on the pad at rest"
``LANDER_FLIGHT``    the working coding: the six flight coordinates and a constant
                     (:func:`~dkrc_lib.envs.flight_obs`), the engine powers
                     (:func:`~dkrc_lib.envs.model_inputs`), realised by
                     :func:`~dkrc_lib.envs.actions_from_inputs`; the engines cut on touchdown;
                     the quadratic cost ``"obs"``, or the reward's ``"reward"`` (its ablation)
===================  ==========================================================================
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..config import check_choice
from ..envs import (COST_THETA, COST_THETADOT, COST_TORQUE, FLIGHT_GOAL, GOAL_OBS, LANDER_ACT, LANDER_GOAL, LANDER_OBS,
                    MAX_TORQUE, actions_from_inputs, check_lander_obs, flight_obs, obs_to_state, unit_circle)
from ..models.costs import FUEL_SLOPE, OBS_Q, angle_stage_cost, flight_terminal_cost
from .policy import READINGS, check_obs, on_circle

__all__ = ["Task", "StageCost", "QuadraticCost", "AngleCost", "RewardCost", "PENDULUM", "LANDER", "LANDER_FLIGHT", "LANDER_HORIZON", "LANDER_Q", "LANDER_R",
           "MPC_HORIZON"]

MPC_HORIZON = 30
"""Planning steps of the pendulum's MPCs (1.5 s)."""
LANDER_HORIZON = 30
"""Planning steps of the lander's MPCs (0.6 s)."""
LANDER_Q = np.diag([5.0, 1.0, 1.0, 1.0, 1.0, 0.1])
"""Stage weights on the flight coordinates' distance to the goal (x, y, vx, vy, angle, angular
velocity): the pad's centre at rest. Chosen on the development games (seeds 0 and 1)."""
LANDER_R = np.array([0.1, 0.1])
"""Input weights (main, side)."""


class StageCost:
    """A planner's cost of the model's coordinates ``x`` (points (h, d)), with what a planner needs
    of it: :meth:`quadratic`, its quadratic model around each point as ``(Ws (h, d, d), qs (h, d))``
    on ``e = x - goal`` (``time_varying`` False: the constant weight ``Q`` of the task, which the
    QP keeps); :meth:`value`, the exact cost summed over the points; :meth:`terminal`, a terminal
    cost of its own around the plan's last point (None: the planner's terminal weight); and
    :attr:`input_slope`, a cost linear in the planned inputs per step (None: none)."""

    name: str = ""
    time_varying = True
    input_slope: np.ndarray | None = None

    def quadratic(self, x) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def value(self, x) -> float:
        raise NotImplementedError

    def terminal(self, x) -> tuple[np.ndarray, np.ndarray] | None:
        return None

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"


class QuadraticCost(StageCost):
    """``"obs"``: ``(x - goal)^T Q (x - goal)``, its own quadratic model everywhere."""

    name, time_varying = "obs", False

    def __init__(self, Q, goal):
        self.Q, self.goal = np.asarray(Q, dtype=float), np.asarray(goal, dtype=float)

    def quadratic(self, x):
        return np.repeat(self.Q[None], len(x), 0), np.zeros((len(x), len(self.goal)))

    def value(self, x) -> float:
        e = x - self.goal
        return float(np.einsum("hi,ij,hj->", e, self.Q, e))


class AngleCost(StageCost):
    """The pendulum's ``"angle"``: the environment's own ``COST_THETA th^2 + COST_THETADOT thdot^2`` on
    the angle of ``(cos, sin)``, made quadratic around each point
    (:func:`~dkrc_lib.models.costs.angle_stage_cost`)."""

    name = "angle"

    def quadratic(self, x):
        return angle_stage_cost(x)

    def value(self, x) -> float:
        th, thd = obs_to_state(x)
        return float(np.sum(COST_THETA * th**2 + COST_THETADOT * thd**2))


class RewardCost(StageCost):
    """The lander's ``"reward"``: over a plan of H steps the reward's shaping sums to the potential
    at its end minus that at its start, so its cost is ``-phi(x_H)``
    (:func:`~dkrc_lib.models.costs.flight_terminal_cost`, a terminal cost) plus the fuel, linear in
    the engine powers (:data:`~dkrc_lib.models.costs.FUEL_SLOPE`); its stage terms are zero."""

    name = "reward"

    def __init__(self, size: int):
        self.size = size
        self.input_slope = FUEL_SLOPE.copy()

    def quadratic(self, x):
        return np.zeros((len(x), self.size, self.size)), np.zeros((len(x), self.size))

    def value(self, x) -> float:
        return 0.0

    def terminal(self, x):
        return flight_terminal_cost(x)


@dataclass(frozen=True, eq=False)
class Task:
    """What a controller knows of its system (see the module's table).

    The cost is ``sum_k (x_k - goal)^T Q (x_k - goal) + u_k^T R u_k`` in the model's coordinates
    ``x`` (``cost = "obs"``), or another stage cost of :attr:`costs` (the pendulum's
    ``"angle"``: the environment's own angle cost).
    """

    name: str
    obs_size: int
    """Gymnasium's observation size (its observation space)."""
    input_size: int
    """Inputs the model is planned in (the environment's action size)."""
    model_size: int
    """Coordinates of the model's observation (what :meth:`read` returns)."""
    goal: np.ndarray
    """The goal in the model's coordinates."""
    Q: np.ndarray
    """Stage weights (model_size, model_size) on ``x - goal``."""
    R: np.ndarray
    """Input weights (input_size,)."""
    umax: np.ndarray
    """Input bounds (input_size,): the environment's action bounds."""
    horizon: int
    """The MPCs' default planning steps."""
    terminal: str
    """The MPCs' terminal weight (:class:`~dkrc_lib.control.mpc.MPC`): ``"riccati"`` or ``"double"``."""
    shown: int
    """The first ``shown`` model coordinates are those a plan is drawn in."""
    costs: tuple[StageCost, ...]
    """The stage costs a planner can use (:class:`StageCost`); the first is the default."""
    _coordinates: Callable[[np.ndarray], np.ndarray] = field(repr=False)
    _check: Callable[[np.ndarray], np.ndarray] = field(repr=False)
    _action: Callable[[np.ndarray], np.ndarray] = field(repr=False)
    _override: Callable[[np.ndarray], np.ndarray | None] | None = field(default=None, repr=False)
    _on_manifold: Callable[[np.ndarray], np.ndarray] | None = field(default=None, repr=False)

    # -- observations ------------------------------------------------------------------------
    def read(self, obs, reading: str = "projected") -> np.ndarray:
        """The model's coordinates of an observation. ``reading`` (:data:`~dkrc_lib.control.policy.READINGS`)
        says whether a measured angle is read on its circle (``"projected"``) or as it came
        (``"raw"``, the paper's reading); a task without angles reads both alike."""
        check_choice("reading", reading, READINGS)
        obs = self._check(obs)
        if self._on_manifold is not None and reading == "projected":
            obs = self._on_manifold(obs)
        return self._coordinates(obs)

    def shown_coordinates(self, x) -> np.ndarray:
        """Model coordinates ``x`` (..., model_size) as a plan is drawn: the first :attr:`shown`, a
        pendulum's (cos, sin) on the circle."""
        x = np.asarray(x)[..., :self.shown]
        return unit_circle(x) if self._on_manifold is not None else x

    # -- inputs --------------------------------------------------------------------------------
    def action(self, u) -> np.ndarray:
        """The environment's action (float32) that realises the planned input ``u`` (input_size,)."""
        return self._action(np.asarray(u, dtype=float).reshape(self.input_size))

    def override(self, obs) -> np.ndarray | None:
        """The action of the task's hand rule for this observation, if it has one and it applies
        (the lander's: engines off with both legs down), else None."""
        return None if self._override is None else self._override(obs)

    # -- cost ------------------------------------------------------------------------------------
    def cost(self, name: str | None = None) -> StageCost:
        """The stage cost called ``name`` (None: the default, the first of :attr:`costs`).

        Raises
        ------
        ValueError
            If the task has no such cost.
        """
        if name is None:
            return self.costs[0]
        by_name = {c.name: c for c in self.costs}
        return by_name[check_choice("cost", name, tuple(by_name))]

    def check_model(self, model, who: str) -> None:
        """Refuse a model of other sizes than the task's."""
        if model.d != self.model_size or model.m != self.input_size:
            raise ValueError(f"{who} on the task {self.name!r} needs a model of {self.model_size} coordinates and "
                             f"{self.input_size} inputs, got {model.d} and {model.m}")


def _pendulum() -> Task:
    obs, act, high = len(GOAL_OBS), 1, np.array([MAX_TORQUE])  # Pendulum-v1's spaces (tests/test_control_stack.py)
    return Task("pendulum", obs, act, obs, GOAL_OBS.copy(), OBS_Q, np.full(act, COST_TORQUE), high, MPC_HORIZON,
                "riccati", obs, (AngleCost(), QuadraticCost(OBS_Q, GOAL_OBS)), _coordinates=lambda x: x,
                _check=check_obs, _action=lambda u: np.clip(u, -high, high).astype(np.float32),
                _on_manifold=on_circle)


def _padded(Q, size) -> np.ndarray:
    out = np.zeros((size, size))
    out[:len(Q), :len(Q)] = Q
    return out


def _cut_on_touchdown(obs) -> np.ndarray | None:
    """Both legs on the ground: the engines off (``[-1, 0]``). The flight model knows only the flight
    (its data leave out ground contact), so on the ground it would keep hovering and the lander
    would never come to rest; cutting on the first leg's contact, or only the side engines, landed
    fewer of the development games."""
    return np.array([-1.0, 0.0], dtype=np.float32) if obs[6] > 0.5 and obs[7] > 0.5 else None


def _landers() -> tuple[Task, Task]:
    obs, act, high = LANDER_OBS, LANDER_ACT, np.ones(LANDER_ACT)  # LunarLander-v3's (continuous) spaces
    Q_raw = _padded(LANDER_Q, obs)
    raw = Task("lander", obs, act, obs, LANDER_GOAL.copy(), Q_raw, LANDER_R, high, LANDER_HORIZON,
               "riccati", 6, (QuadraticCost(Q_raw, LANDER_GOAL),), _coordinates=lambda x: x,
               _check=check_lander_obs, _action=lambda u: np.clip(u, -high, high).astype(np.float32))
    size = FLIGHT_GOAL.shape[0]
    Q_flight = _padded(LANDER_Q, size)
    flight = Task("lander-flight", obs, act, size, FLIGHT_GOAL.copy(), Q_flight, LANDER_R, high,
                  LANDER_HORIZON, "double", 6, (QuadraticCost(Q_flight, FLIGHT_GOAL), RewardCost(size)),
                  _coordinates=flight_obs, _check=check_lander_obs, _action=actions_from_inputs,
                  _override=_cut_on_touchdown)
    return raw, flight


PENDULUM = _pendulum()
LANDER, LANDER_FLIGHT = _landers()
