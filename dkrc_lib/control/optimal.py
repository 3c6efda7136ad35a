"""The true-model optimum of the 200-step pendulum game, by dynamic programming on a grid.

With the environment's exact update ``f`` and cost ``c`` (``envs.pendulum_step``,
``envs.pendulum_cost``), the finite-horizon Bellman recursion

.. math::
    V_T \\equiv 0, \\qquad V_t(x) = \\min_{|u| \\le 2} \\; c(x, u) + V_{t+1}(f(x, u))

is solved backwards on a grid of (theta, thetadot) in [-pi, pi) x [-8, 8], with V
between grid points by bilinear interpolation (periodic in theta) and u on a grid
of torques. The controller (:class:`DPController`) then acts by
one-step look-ahead on the exact model: ``u_t = argmin_u c(x_t, u) + V_{t+1}(f(x_t, u))``,
with x_t the true state recovered from the observation. Refining the grids shows
the returns converge.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from .. import artifacts
from ..config import check_int
from ..envs import MAX_SPEED, MAX_TORQUE, obs_to_state, pendulum_cost, pendulum_step
from .policy import Policy, check_obs

__all__ = ["ValueGrid", "solve_dp", "DPController", "value_grid", "optimal_controller"]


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


def solve_dp(n_theta: int, n_thetadot: int, n_actions: int = 41, steps: int = 200, progress: bool = False,
             predict=pendulum_step) -> ValueGrid:
    """Backward dynamic programming for the ``steps``-step game on a grid, with the exact update or
    another one-step map ``predict(theta, thetadot, u) -> (theta', thetadot')`` (a model's:
    :func:`dkrc_lib.control.value.model_transition`), evaluated once on the grid."""
    for name, v in (("n_theta", n_theta), ("n_thetadot", n_thetadot), ("n_actions", n_actions), ("steps", steps)):
        check_int(name, v, minimum=2)
    from tqdm import tqdm

    theta = -np.pi + 2 * np.pi * np.arange(n_theta) / n_theta
    thetadot = np.linspace(-MAX_SPEED, MAX_SPEED, n_thetadot)
    actions = np.linspace(-MAX_TORQUE, MAX_TORQUE, n_actions)
    TH, W, U = np.meshgrid(theta, thetadot, actions, indexing="ij")
    cost = pendulum_cost(TH, W, U)
    nth, nw = predict(TH, W, U)
    if not (np.all(np.isfinite(nth)) and np.all(np.isfinite(nw))):
        raise ValueError("the one-step map predicts non-finite states on the grid")
    grid = ValueGrid(theta, thetadot, np.zeros((steps + 1, n_theta, n_thetadot), dtype=np.float32), actions)
    for t in tqdm(range(steps - 1, -1, -1), desc="dynamic programming", disable=not progress, leave=False):
        q = cost + grid.interp(t + 1, nth, nw)
        grid.V[t] = q.min(axis=-1)
    return grid


class DPController(Policy):
    """Acts optimally for a :class:`~dkrc_lib.control.optimal.ValueGrid` by one-step look-ahead
    on the exact model, choosing among ``n_actions`` torques."""

    def __init__(self, grid, n_actions: int = 161):
        self.grid = grid
        self.actions = np.linspace(-MAX_TORQUE, MAX_TORQUE, check_int("n_actions", n_actions, minimum=2))
        self.t = 0

    def reset(self):
        self.t = 0

    def act(self, obs) -> np.ndarray:
        th, thd = obs_to_state(check_obs(obs))
        t_next = min(self.t + 1, self.grid.steps)
        nth, nw = pendulum_step(th, thd, self.actions)
        q = pendulum_cost(th, thd, self.actions) + self.grid.interp(t_next, nth, nw)
        self.t += 1
        return np.array([self.actions[int(np.argmin(q))]], dtype=np.float32)


@lru_cache(maxsize=4)
def value_grid(profile: str, shape: tuple[int, int], n_actions: int, steps: int) -> ValueGrid:
    """The optimum's value functions for a profile's grid, solved once and kept in
    ``data/results/<profile>/optimal/`` (a minute at the paper's grid, which every chapter that plays
    the optimum would otherwise spend again). They are keyed by the code that solves them (this
    module and what it imports, :mod:`dkrc_lib.codekeys`): solved again when that code changes."""
    from ..codekeys import library
    from ..paths import results_dir

    stem = results_dir(profile) / "optimal" / f"value-grid-{shape[0]}x{shape[1]}-a{n_actions}-s{steps}"
    key = {"code": library().key([__name__])}
    try:
        return ValueGrid.load(stem, expect=key)
    except artifacts.ArtifactError:  # none yet, of other code, or corrupt: solve it again
        grid = solve_dp(*shape, n_actions=n_actions, steps=steps)
        grid.save(stem, key)
        return grid


def optimal_controller(profile, seed: int = 0) -> DPController:
    """``optimal``: the true-model optimum for a profile's grid (:class:`~dkrc_lib.profiles.Profile`
    ``dp_grid``, ``dp_actions``, ``dp_policy_actions``)."""
    from ..profiles import get_profile

    prof = get_profile(profile)
    grid = value_grid(prof.name, tuple(prof.dp_grid), prof.dp_actions, prof.episode_steps)
    return DPController(grid, n_actions=prof.dp_policy_actions)
