"""The environments' costs as the controllers use them: the pendulum's as quadratic weights and a
local quadratic model, the lander's reward as a potential and a fuel cost.

Every pendulum weight comes from :data:`dkrc_lib.envs.COST_THETA`, ``COST_THETADOT`` and
``COST_TORQUE``, the environment's own ``th^2 + 0.1 thdot^2 + 0.001 u^2``. The lander's reward of
a step that does not end the game is the change of a potential of the observation minus the fuel
burnt (:func:`lander_potential`, :func:`lander_step_reward`), so the reward of a stretch of steps
is the potential at its end minus that at its start, minus the fuel of its steps.
"""

from __future__ import annotations

import numpy as np

from ..envs import COST_THETA, COST_THETADOT, COST_TORQUE, GOAL_OBS, LANDER_OBS, MAIN_FUEL, fuel_cost, unit_circle

__all__ = ["STATE_Q", "OBS_Q", "TORQUE_R", "angle_stage_cost", "lander_potential", "lander_step_reward",
           "POTENTIAL_FLOOR", "FUEL_SLOPE", "flight_terminal_cost"]

STATE_Q = np.diag([COST_THETA, COST_THETADOT])
"""Weights on the state (theta, thetadot)."""
OBS_Q = np.diag([COST_THETA, COST_THETA, COST_THETADOT])
"""Weights on x - x* = [cos th - 1, sin th, thdot]: (cos th - 1)^2 + sin^2 th = 2 - 2 cos th ~ th^2."""
TORQUE_R = np.array([[COST_TORQUE]])
"""Weight on the torque."""


def angle_stage_cost(points) -> tuple[np.ndarray, np.ndarray]:
    r"""The environment's cost ``th^2 + 0.1 thdot^2`` as a quadratic in ``e = x - x*`` around each point.

    Parameters
    ----------
    points
        Observations ``x_k`` (h, 3) around which the cost is modelled.

    Returns
    -------
    (Ws, qs)
        ``Ws`` (h, 3, 3) and ``qs`` (h, 3): the stage cost near ``x_k`` is
        ``e^T W_k e + q_k^T e`` (plus a constant).

    Notes
    -----
    With :math:`\theta \approx \theta_k + g_k^\top (x - x_k)`, where
    :math:`g_k = [-\sin\theta_k, \cos\theta_k, 0]` is the gradient of atan2 on the unit
    circle, :math:`\theta^2 \approx (g_k^\top e + h_k)^2` with
    :math:`h_k = \theta_k - g_k^\top (x_k - x^*)`; so
    :math:`W_k = g_k g_k^\top + \mathrm{diag}(0, 0, 0.1)` and :math:`q_k = 2 h_k g_k`
    (a Gauss-Newton model of the cost).
    """
    points = unit_circle(points)
    th = np.arctan2(points[:, 1], points[:, 0])
    g = np.stack([-points[:, 1], points[:, 0], np.zeros(len(th))], axis=1)
    h = th - np.einsum("hi,hi->h", g, points - GOAL_OBS)
    Ws = COST_THETA * g[:, :, None] * g[:, None, :] + np.diag([0.0, 0.0, COST_THETADOT])[None]
    return Ws, 2 * COST_THETA * h[:, None] * g


def lander_potential(obs) -> np.ndarray:
    """Gymnasium's shaping potential of lander observation(s) (..., 8): ``-100 |(x, y)| - 100
    |(vx, vy)| - 100 |angle| + 10 (left leg + right leg)``; 0 on the pad's centre at rest, upright,
    both legs down +20."""
    obs = np.asarray(obs, dtype=float)
    if obs.shape[-1] != LANDER_OBS:
        raise ValueError(f"expected lander observations of length {LANDER_OBS}, got shape {obs.shape}")
    return (-100.0 * np.hypot(obs[..., 0], obs[..., 1]) - 100.0 * np.hypot(obs[..., 2], obs[..., 3])
            - 100.0 * np.abs(obs[..., 4]) + 10.0 * obs[..., 6] + 10.0 * obs[..., 7])


def lander_step_reward(obs, next_obs, action) -> np.ndarray:
    """The reward of lander step(s) that do not end the game: the potential's change minus the fuel
    (:func:`~dkrc_lib.envs.fuel_cost`: zero with the engines off). A step that ends the game is
    rewarded -100 (a crash, or out of the screen) or +100 (at rest) instead."""
    return lander_potential(next_obs) - lander_potential(obs) - fuel_cost(action)


POTENTIAL_FLOOR = 0.05
"""The smallest norm the quadratic bound of :func:`flight_terminal_cost` is taken at (its weight
``50 / norm`` would grow without bound at the goal)."""
FUEL_SLOPE = np.array([MAIN_FUEL / 2, 0.0])
"""The fuel per step as a linear cost on the model inputs ``[2 p_main - 1, p_side]``
(:func:`~dkrc_lib.envs.model_inputs`): ``0.3 p_main = 0.15 (u_0 + 1)``; the side engines' 0.03
``|p_side|`` is not linear and is left to the planner's small quadratic input weight."""


def flight_terminal_cost(x) -> tuple[np.ndarray, np.ndarray]:
    """The reward's terminal cost ``-phi`` (:func:`lander_potential`, in flight: no leg contact) as a
    convex quadratic in the flight coordinates ``x`` (7,) around a point: each norm ``|e|`` is
    bounded by ``|e|^2 / (2 r) + r / 2`` with ``r`` the norm at the point (at least
    :data:`POTENTIAL_FLOOR`), equal there (a majorise-minimise model, as in iteratively reweighted
    least squares). Returns ``(W (7, 7), q (7,))`` on ``e = x - goal`` (the goal is 0)."""
    x = np.asarray(x, dtype=float).reshape(-1)
    if x.shape != (7,):
        raise ValueError(f"expected flight coordinates of length 7, got shape {x.shape}")
    W = np.zeros((7, 7))
    for block in ([0, 1], [2, 3], [4]):
        r = max(float(np.linalg.norm(x[block])), POTENTIAL_FLOOR)
        W[block, block] = 100.0 / (2.0 * r)
    return W, np.zeros(7)
