"""Move blocking: an MPC whose plan reaches further at the same number of decisions (chapter 8).

:class:`MoveBlockedMPC` is :class:`~dkrc_lib.control.policies.BilinearRTI` with the real-time
iteration (one QP per step), except that its ``H`` planned inputs are each held for a number of
steps (``lengths``): with ``lengths = [1] * 10 + [4] * 20`` its 30 inputs span 90 steps (1.8 s of
the lander) instead of 30. The model stays the per-step bilinear model: it is linearised along the
nominal inputs step by step, and each block's affine map ``z -> Phi z + Gamma u + c`` is the
product of its steps' maps with the input held. The cost is charged at the end of every block (the
stage cost of the block ends, the terminal weight at the plan's end), so the QP has the size of the
unblocked one. ``lengths`` of all ones plans exactly as ``BilinearRTI`` does.
"""

from __future__ import annotations

import numpy as np

from .policies import BilinearRTI
from .task import PENDULUM, Task

__all__ = ["MoveBlockedMPC", "block_maps", "check_lengths"]


def check_lengths(lengths) -> np.ndarray:
    """``lengths`` as an int array: a non-empty sequence of whole numbers >= 1 (each block's steps).

    Raises
    ------
    ValueError
        For anything else (an empty sequence, a zero, a fraction, a string).
    """
    try:
        raw = list(lengths)
    except TypeError:
        raise ValueError(f"lengths must be a sequence of whole numbers >= 1, got {lengths!r}") from None
    if not raw or not all(isinstance(k, (int, np.integer)) and not isinstance(k, bool) and k >= 1
                          for k in raw):
        raise ValueError(f"lengths must be a non-empty sequence of whole numbers >= 1, got {lengths!r}")
    return np.asarray(raw, dtype=int)


def block_maps(As, Bs, cs, lengths) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The blocks' affine maps from the steps' ones: ``z_{k+1} = A_k z_k + B_k u + c_k`` for the
    ``sum(lengths)`` steps, with ``u`` held over each block, composed into one
    ``Phi_b z + Gamma_b u + c_b`` per block (arrays of shapes (H, n, n), (H, n, m), (H, n))."""
    lengths = check_lengths(lengths)
    As, Bs, cs = (np.asarray(a, dtype=float) for a in (As, Bs, cs))
    T, n, m = Bs.shape
    if T != lengths.sum() or As.shape != (T, n, n) or cs.shape != (T, n):
        raise ValueError(f"{T} steps' maps for blocks of {lengths.sum()} steps")
    H = len(lengths)
    Phi, Gam, c = np.empty((H, n, n)), np.empty((H, n, m)), np.empty((H, n))
    t = 0
    for b, k in enumerate(lengths):
        P, G, d = np.eye(n), np.zeros((n, m)), np.zeros(n)
        for _ in range(k):
            P, G, d = As[t] @ P, As[t] @ G + Bs[t], As[t] @ d + cs[t]
            t += 1
        Phi[b], Gam[b], c[b] = P, G, d
    return Phi, Gam, c


class MoveBlockedMPC(BilinearRTI):
    """:class:`~dkrc_lib.control.policies.BilinearRTI` (the task's quadratic cost
    ``"obs"``) with its inputs held in blocks of ``lengths`` steps (see the module's text).

    The next plan linearises along the previous one moved one *step* on (not one block): the
    previous plan's inputs are read per step, shifted, and read again at the new blocks' starts.
    """

    def __init__(self, model, lengths, task: Task = PENDULUM, override: bool = True, backend: str = "osqp"):
        self.lengths = check_lengths(lengths)
        super().__init__(model, len(self.lengths), "obs", backend=backend, task=task,
                         override=override)
        self._ends = np.concatenate([[0], np.cumsum(self.lengths)])  # the blocks' first steps, the end
        self.mpc.shifted_plan = self._moved_on  # the QP's warm start too

    @property
    def steps(self) -> int:
        """How many steps the plan spans."""
        return int(self._ends[-1])

    def _moved_on(self) -> np.ndarray | None:
        if self.mpc.plan_u is None:
            return None
        per_step = np.repeat(self.mpc.plan_u, self.lengths, axis=0)
        return np.vstack([per_step[1:], per_step[-1:]])[self._ends[:-1]]

    def _plan(self, z0) -> np.ndarray:
        per_step = np.repeat(self.nominal_inputs(), self.lengths, axis=0)
        _, As, Bs, cs = self.model.linearise_along(z0, per_step)
        self.iterations_used.append(1)
        return self.mpc.solve_ltv(z0, *block_maps(As, Bs, cs, self.lengths))

    def planned_z(self) -> np.ndarray | None:
        """The bilinear model's prediction at the blocks' ends under the planned inputs ((H+1, n))."""
        if self.mpc.plan_z is None:
            return None
        z = self.model.rollout(self._z0, np.repeat(self.mpc.plan_u, self.lengths, axis=0))
        return z[self._ends]
