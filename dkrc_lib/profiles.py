"""Run profiles: the one place where the scale of every experiment is set.

A chapter asks for its settings by name (``get_profile(profile)``) instead of
copying numbers into its parameters cell. ``"paper"`` is the paper's scale;
``"quick"`` is a smoke-test scale for CI, chosen so that every chapter runs in
seconds while exercising the same code paths.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

__all__ = ["Profile", "PROFILES", "get_profile", "profile_names"]


@dataclass(frozen=True)
class Profile:
    """Scale of one build of the companion."""

    name: str
    """Identifier, used in artifact and result paths."""
    description: str
    """One line for humans."""
    n_eval_episodes: int
    """Games from random starts used to evaluate a controller."""
    n_train_seeds: int
    """Independent training seeds for learned controllers."""
    dkrc_transitions: int
    """Transitions of training data for DKRC (the paper's K)."""
    dkrc_epochs: int
    """DKRC training epochs (the paper: 70)."""
    ddpg_steps: int
    """DDPG environment steps (the paper: 5e4)."""
    sb3_steps: int
    """stable-baselines3 DDPG environment steps (rl-zoo: 2e4)."""
    dp_grid: tuple[int, int]
    """(angle, velocity) grid points of the dynamic-programming optimum."""
    episode_steps: int = 200
    """Steps of one game (Gymnasium's time limit)."""

    def replace(self, **changes) -> "Profile":
        """Return a copy with some fields changed (unknown fields are refused)."""
        return dataclasses.replace(self, **changes)


PROFILES: dict[str, Profile] = {
    "quick": Profile(
        name="quick",
        description="smoke test for CI: tiny budgets, same code paths",
        n_eval_episodes=4,
        n_train_seeds=1,
        dkrc_transitions=400,
        dkrc_epochs=3,
        ddpg_steps=600,
        sb3_steps=600,
        dp_grid=(61, 41),
    ),
    "paper": Profile(
        name="paper",
        description="the paper's scale, with several seeds",
        n_eval_episodes=100,
        n_train_seeds=5,
        dkrc_transitions=2000,
        dkrc_epochs=70,
        ddpg_steps=50_000,
        sb3_steps=20_000,
        dp_grid=(301, 201),
    ),
}


def profile_names() -> list[str]:
    """Names of the known profiles."""
    return list(PROFILES)


def get_profile(name: str | Profile) -> Profile:
    """Return the profile called ``name``.

    Raises
    ------
    ValueError
        If no profile has that name.
    """
    if isinstance(name, Profile):
        return name
    try:
        return PROFILES[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown profile {name!r}; choose one of {', '.join(PROFILES)}"
        ) from None
