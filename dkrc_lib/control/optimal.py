"""The true-model optimum of the 200-step pendulum game, by dynamic programming on a grid.

With the environment's exact update ``f`` and cost ``c`` (``envs.pendulum_step``,
``envs.pendulum_cost``), the finite-horizon Bellman recursion

.. math::
    V_T \\equiv 0, \\qquad V_t(x) = \\min_{|u| \\le 2} \\; c(x, u) + V_{t+1}(f(x, u))

is solved backwards on a grid of (theta, thetadot) in [-pi, pi) x [-8, 8], with V
between grid points by bilinear interpolation (periodic in theta) and u on a grid
of torques. The controller (:class:`dkrc_lib.control.policies.DPController`) then acts by
one-step look-ahead on the exact model: ``u_t = argmin_u c(x_t, u) + V_{t+1}(f(x_t, u))``,
with x_t the true state recovered from the observation. Refining the grids shows
the returns converge.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import artifacts
from ..config import check_int
from ..envs import MAX_SPEED, MAX_TORQUE, pendulum_cost, pendulum_step

__all__ = ["ValueGrid", "solve_dp"]


@dataclass
class ValueGrid:
    """Value functions V_t on a (theta, thetadot) grid, t = 0..T (V_T = 0)."""

    theta: np.ndarray
    thetadot: np.ndarray
    V: np.ndarray  # (T + 1, n_theta, n_thetadot), float32
    actions: np.ndarray

    @property
    def steps(self) -> int:
        return self.V.shape[0] - 1

    def save(self, stem: str | Path, meta: dict | None = None) -> Path:
        """Write the grid as an artifact (safetensors and JSON, atomically) with extra ``meta``."""
        import torch

        names = ("theta", "thetadot", "V", "actions")
        tensors = {k: torch.from_numpy(np.ascontiguousarray(getattr(self, k))) for k in names}
        return artifacts.save_tensors(stem, tensors, {"kind": "value-grid", **(meta or {})})

    @classmethod
    def load(cls, stem: str | Path, expect: dict | None = None) -> "ValueGrid":
        """Load a grid saved by :meth:`save`, refusing one whose metadata differ from ``expect``.

        Raises
        ------
        ArtifactError
            If the files are missing, corrupt, of another kind or do not match ``expect``.
        """
        tensors, _ = artifacts.load_tensors(stem, "value-grid", expect=expect)
        try:
            grid = cls(*(tensors[k].numpy() for k in ("theta", "thetadot", "V", "actions")))
        except KeyError as err:
            raise artifacts.ArtifactError(f"{stem}: no tensor {err} in the value grid") from None
        if grid.V.ndim != 3 or grid.V.shape[1:] != (grid.theta.size, grid.thetadot.size):
            raise artifacts.ArtifactError(f"{stem}: V has shape {grid.V.shape}, not (T + 1, theta, thetadot)")
        return grid

    def interp(self, t: int, th, thd) -> np.ndarray:
        """Bilinear interpolation of V_t at (th, thd), periodic in theta, clamped in thetadot."""
        V = self.V[t]
        nth, nw = V.shape
        dth = 2 * np.pi / nth
        x = ((np.asarray(th) + np.pi) % (2 * np.pi)) / dth
        i0 = np.floor(x).astype(int) % nth
        fx = x - np.floor(x)
        i1 = (i0 + 1) % nth
        dw = self.thetadot[1] - self.thetadot[0]
        y = np.clip((np.asarray(thd) - self.thetadot[0]) / dw, 0, nw - 1 - 1e-9)
        j0 = np.floor(y).astype(int)
        fy = y - j0
        j1 = j0 + 1
        return ((1 - fx) * (1 - fy) * V[i0, j0] + fx * (1 - fy) * V[i1, j0]
                + (1 - fx) * fy * V[i0, j1] + fx * fy * V[i1, j1])


def solve_dp(n_theta: int, n_thetadot: int, n_actions: int = 41, steps: int = 200, progress: bool = False) -> ValueGrid:
    """Backward dynamic programming for the ``steps``-step game on a grid."""
    for name, v in (("n_theta", n_theta), ("n_thetadot", n_thetadot), ("n_actions", n_actions), ("steps", steps)):
        check_int(name, v, minimum=2)
    from tqdm import tqdm

    theta = -np.pi + 2 * np.pi * np.arange(n_theta) / n_theta
    thetadot = np.linspace(-MAX_SPEED, MAX_SPEED, n_thetadot)
    actions = np.linspace(-MAX_TORQUE, MAX_TORQUE, n_actions)
    TH, W, U = np.meshgrid(theta, thetadot, actions, indexing="ij")
    cost = pendulum_cost(TH, W, U)
    nth, nw = pendulum_step(TH, W, U)
    grid = ValueGrid(theta, thetadot, np.zeros((steps + 1, n_theta, n_thetadot), dtype=np.float32), actions)
    for t in tqdm(range(steps - 1, -1, -1), desc="dynamic programming", disable=not progress, leave=False):
        q = cost + grid.interp(t + 1, nth, nw)
        grid.V[t] = q.min(axis=-1)
    return grid
