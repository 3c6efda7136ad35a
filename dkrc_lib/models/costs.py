"""The environment's cost as the controllers use it: quadratic weights and a local quadratic model.

Every weight comes from :data:`dkrc_lib.envs.COST_THETA`, ``COST_THETADOT`` and
``COST_TORQUE``, the environment's own ``th^2 + 0.1 thdot^2 + 0.001 u^2``.
"""

from __future__ import annotations

import numpy as np

from ..envs import COST_THETA, COST_THETADOT, COST_TORQUE, GOAL_OBS, unit_circle

__all__ = ["STATE_Q", "OBS_Q", "TORQUE_R", "angle_stage_cost"]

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
