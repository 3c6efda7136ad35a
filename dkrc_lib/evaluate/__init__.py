"""Playing games and measuring them: ``rollouts``, ``metrics``, ``analysis`` and ``strategies``."""

from . import analysis, metrics, rollouts, strategies  # noqa: F401

__all__ = ["analysis", "metrics", "rollouts", "strategies"]
