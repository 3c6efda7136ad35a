"""State estimation on a learned model: a Kalman filter for readings that the projection cannot mend.

Reading (cos, sin) on the unit circle (:func:`dkrc_lib.control.policy.on_circle`) undoes what one
noise ratio per observation does to the angle, but not what it does to the angular velocity (read
up to 40% low under the paper's noise), nor what one ratio per *component* does to the angle. A
filter on the model can: it predicts the state with the learned model and the input applied, and
corrects the prediction with the reading, weighting each coordinate by how far it trusts it; a
velocity trusted little is inferred from how the measured angle moves.

:class:`ModelKalman` is an extended Kalman filter in the model's observation coordinates ``x`` (the
pendulum's ``[cos th, sin th, thdot]``): the prediction is the learned model's step through its lift,
``f(x, u) = state_of(step(z(x), u))``, with its Jacobian by central differences; the reading is
``y = x + v``. After each correction the estimate is put back on the observation's manifold (the
pendulum's unit circle), and the planner starts from ``z`` of the estimate.
"""

from __future__ import annotations

import numpy as np

from ..config import check_positive

__all__ = ["ModelKalman", "CANDIDATES", "CHOSEN", "DEV_TRAIN_SEEDS"]

CANDIDATES = {
    "W 1e-4, V (1e-4, 1e-4, 4)": {"process": 1e-4, "reading": (1e-4, 1e-4, 4.0)},
    "W 1e-4, V (1e-3, 1e-3, 4)": {"process": 1e-4, "reading": (1e-3, 1e-3, 4.0)},
    "W 1e-3, V (1e-2, 1e-2, 4)": {"process": 1e-3, "reading": (1e-2, 1e-2, 4.0)},
}
"""The pendulum filter's variances tried (process: every coordinate; reading: cos, sin, thdot):
(cos, sin) trusted, the velocity (read up to 40% low) trusted little."""
CHOSEN = "W 1e-4, V (1e-4, 1e-4, 4)"
"""The candidate ``dkrc-mpc-kalman`` uses by default (the command line, a sweep): chosen on
development games of training seeds :data:`DEV_TRAIN_SEEDS`, under the paper's noise and one ratio
per component, as the candidate with the highest success rate, then the highest mean return.
Chapter 7 makes that choice again on the tuning games (``comparison.TUNING_SEED``) of its own
build's models, and its evaluation plays the candidate that choice keeps."""
DEV_TRAIN_SEEDS = (0, 5)
"""Training seeds of the filter's choice: 0, and 5, the weakest under the paper's noise when the
observation was read raw."""


class ModelKalman:
    """Extended Kalman filter on a learned model's observation coordinates.

    Parameters
    ----------
    model
        Has ``lift_obs``, ``step(z, u)`` and ``state_of`` (a :class:`~dkrc_lib.learn.bilinear.BilinearModel`).
    process
        Variances of the model's one-step error, one per coordinate (``W = diag(process)``), or one for all.
    reading
        Variances of the reading's error, one per coordinate (``V = diag(reading)``).
    initial
        Variance of the first estimate (the first reading) on every coordinate.
    project
        Maps an estimate back onto the observation's manifold (e.g. :func:`dkrc_lib.envs.unit_circle`); None: none.
    """

    def __init__(self, model, process, reading, initial: float = 1.0, project=None, eps: float = 1e-5):
        self.model = model
        d = int(model.d)
        self.W = np.diag(self._variances("process", process, d))
        self.V = np.diag(self._variances("reading", reading, d))
        self.initial = check_positive("initial", initial) * np.eye(d)
        self.project = project
        self.eps = check_positive("eps", eps)
        self.reset()

    @staticmethod
    def _variances(name, values, d) -> np.ndarray:
        values = np.broadcast_to(np.asarray(values, dtype=float).reshape(-1), (d,)) \
            if np.size(values) in (1, d) else None
        if values is None:
            raise ValueError(f"{name} must give 1 or {d} variances")
        for v in values:
            check_positive(name, float(v))
        return values.copy()

    def reset(self) -> None:
        """Forget the estimate (a game's start)."""
        self.x: np.ndarray | None = None
        self.P: np.ndarray | None = None

    def predict(self, x, u) -> np.ndarray:
        """The model's prediction of the next observation from ``x`` under the input ``u``."""
        m = self.model
        return m.state_of(m.step(m.lift_obs(x), np.asarray(u, dtype=float).reshape(-1)))

    def jacobian(self, x, u) -> np.ndarray:
        """``d f / d x`` at ``(x, u)`` by central differences, (d, d)."""
        d = len(x)
        J = np.empty((d, d))
        for i in range(d):
            e = np.zeros(d)
            e[i] = self.eps
            J[:, i] = (self.predict(x + e, u) - self.predict(x - e, u)) / (2 * self.eps)
        return J

    def update(self, y, u_prev=None) -> np.ndarray:
        """The estimate of the observation after the reading ``y``, the input ``u_prev`` having been
        applied since the last reading (None at a game's start: the estimate is the reading)."""
        y = np.asarray(y, dtype=float)
        if self.x is None or u_prev is None:
            self.x, self.P = y.copy(), self.initial.copy()
            return self.x
        F = self.jacobian(self.x, u_prev)
        x = self.predict(self.x, u_prev)
        P = F @ self.P @ F.T + self.W
        K = np.linalg.solve(P + self.V, P).T  # P (P + V)^-1, both symmetric
        x = x + K @ (y - x)
        P = (np.eye(len(x)) - K) @ P
        self.P = 0.5 * (P + P.T)
        self.x = x if self.project is None else np.asarray(self.project(x), dtype=float)
        return self.x
