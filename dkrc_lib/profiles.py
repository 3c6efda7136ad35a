"""Run profiles: the one place where the scale of every experiment is set.

A chapter asks for its settings by name (``get_profile(profile)``) instead of
copying numbers into its parameters cell. ``"paper"`` is the paper's scale;
``"quick"`` is a smoke-test scale for CI, chosen so that every chapter runs in
seconds while exercising the same code paths.
"""

from __future__ import annotations

from dataclasses import dataclass

from .config import Config, check_choice, check_int

__all__ = ["Profile", "PROFILES", "DEV_SEED", "TUNING_SEED", "SEED_GROUPS", "WIDE_SEEDS", "get_profile", "profile_names"]


@dataclass(frozen=True)
class Profile(Config):
    """Scale of one build of the companion."""

    name: str
    """Identifier, used in artifact and result paths."""
    description: str
    """One line for humans."""
    n_eval_episodes: int
    """Games from random starts used to evaluate a controller."""
    n_train_seeds: int
    """Independent training seeds of the learned controllers of seed group ``"default"`` (:data:`SEED_GROUPS`)."""
    dkrc_transitions: int
    """Transitions of training data for DKRC (the paper's K)."""
    dkrc_epochs: int
    """DKRC training epochs (the paper: 70)."""
    bilinear_steps: int
    """Gradient steps of the bilinear lifted model of ``dkrc-mpc``."""
    ddpg_steps: int
    """DDPG environment steps (the paper: 5e4)."""
    sb3_steps: int
    """stable-baselines3 DDPG environment steps (rl-zoo: 2e4)."""
    dp_grid: tuple[int, int]
    """(angle, velocity) grid points of the dynamic-programming optimum."""
    n_ablation_episodes: int
    """Games of each row of an ablation or horizon study."""
    deployment_games: int
    """Games of the deployment figures (the paper: 50)."""
    test_episodes: int
    """Held-out episodes of the prediction-error study."""
    angle_step_deg: int
    """Step of the grids of starting angles from rest (degrees)."""
    first_seed: int = 0
    """The first training seed of every learned controller (the builds of two profiles that differ
    only in it, with disjoint seeds, check that the verdicts do not depend on the seeds drawn)."""
    verdict_seeds: int = 10
    """Training seeds of seed group ``"verdict"``: controllers whose verdicts depend on their seeds."""
    sweep_engine: str = "serial"
    """Engine of the book's sweeps: ``"serial"`` or ``"ray"`` (local Ray, or RAY_ADDRESS)."""
    sweep_episodes: int = 20
    """Evaluation games of each task of the book's sweeps."""
    curve_points: int = 10
    """Points of an RL agent's learning curve (the DDPGs', SB3's DDPG's): every ``curve_points``-th of its
    training steps, its policy plays ``curve_games`` games from the curve's own starts."""
    curve_games: int = 5
    """Games of each point of a learning curve."""
    animation_frames: int = 100
    """At most this many frames of each animation of games (an animation draws fewer when its own limit
    is lower)."""
    field_reps: int = 2_000
    """Bootstrap resamples of each of the field's intervals (rliable's IQM, performance profiles and
    probability of improvement: :mod:`~dkrc_lib.evaluate.rliable_stats`). The book's own intervals
    (:mod:`~dkrc_lib.evaluate.uncertainty`) are vectorised and keep their resamples in every profile."""
    dp_actions: int = 41
    """Torques on the grid of the dynamic-programming recursion."""
    dp_policy_actions: int = 161
    """Torques the optimum's one-step look-ahead chooses among."""
    episode_steps: int = 200
    """Steps of one game (Gymnasium's time limit)."""
    # -- the Lunar Lander (chapter 8) --
    lander_games: int = 150
    """Exploratory games whose transitions train lander-dkrc-mpc's model (about 90 transitions each;
    150 leave room in :attr:`lander_budget` for the games that choose its model)."""
    lander_faithful_games: int = 20
    """Exploratory games of the faithful lander DKRC (the DKRC paper: 5 games, 1,876 samples)."""
    lander_bilinear_steps: int = 250
    """Gradient steps of lander-dkrc-mpc's bilinear lifted model."""
    lander_dkrc_epochs: int = 70
    """Epochs of the faithful lander DKRC (the paper: 70)."""
    lander_ddpg_steps: int = 50_000
    """Environment steps of lander-ddpg (the paper: 5e4)."""
    lander_sb3_steps: int = 196_608
    """Environment steps of lander-sb3 (PPO; 12 whole rollouts of 16 x 1024 steps; rl-zoo: 1e6)."""
    lander_eval_games: int = 100
    """Evaluation games of each lander controller and training seed."""
    lander_train_seeds: int = 5
    """Training seeds of the lander's DKRC controllers (the paper profile: ten, as its verdicts
    rest on them)."""
    lander_rl_seeds: int = 3
    """Training seeds of lander-ddpg and lander-sb3, the lander's reference agents, on which no verdict
    rests: three; each seed costs minutes of
    DDPG and of PPO (chapter 8 prints this build's times per seed)."""
    lander_ablation_games: int = 10
    """Development games of each row and training seed of the lander's ablation."""
    lander_ablation_seeds: int = 5
    """Training seeds of the lander's ablation (the first of lander-dkrc-mpc's)."""
    # -- choosing among candidate models (dkrc_lib.choice) --
    candidates: int = 2
    """Candidate models per training seed of a controller that chooses its model (dkrc-mpc): the
    same data, another initialisation each. Two in the paper profile: each more costs about five
    minutes of a cold build on 2 cores (ten more trainings), which the 60-minute budget leaves no
    room for; with one training seed in ten weak, two candidates leave about one in a hundred."""
    choice_games: int = 10
    """Development games each candidate plays to be chosen (their transitions count as samples the
    controller used)."""

    lander_candidates: int = 8
    """At most this many candidate models per training seed of lander-dkrc-mpc (:mod:`dkrc_lib.choice`):
    they are played in turn until one lands every choice game or the budget is spent."""
    lander_choice_games: int = 3
    """Development games each lander candidate plays to be chosen."""
    lander_choice_steps: int = 500
    """Steps a lander choice game may last (one not landed by then counts as lost; the longest
    landing of the development games took about 470)."""
    lander_budget: int = 20_000
    """Environment transitions a training seed of lander-dkrc-mpc may use: its exploratory games and
    every choice game; a further candidate is played only if its games, at their longest, fit."""

    def verdict_seed_list(self) -> list[int]:
        """The ``verdict_seeds`` training seeds from ``first_seed`` on: those of the controllers of
        seed group ``"verdict"``, and of any other learned model a verdict rests on (e.g. the lifts whose
        matrices chapter 2 judges)."""
        return list(range(self.first_seed, self.first_seed + self.verdict_seeds))

    def seeds(self, group: str) -> list[int]:
        """The training seeds of a seed group (:data:`SEED_GROUPS`; each controller of the registry
        names its own): ``first_seed`` onwards, as many as this profile gives the group."""
        check_choice("seed group", group, SEED_GROUPS)
        n = {"verdict": self.verdict_seeds, "default": self.n_train_seeds,
             "lander": self.lander_train_seeds, "lander-rl": self.lander_rl_seeds}[group]
        return list(range(self.first_seed, self.first_seed + n))

    def __post_init__(self):
        for name in ("n_eval_episodes", "n_train_seeds", "dkrc_transitions", "dkrc_epochs", "bilinear_steps", "ddpg_steps",
                     "sb3_steps", "n_ablation_episodes", "deployment_games", "test_episodes", "angle_step_deg",
                     "episode_steps"):
            check_int(name, getattr(self, name))
        check_int("sweep_episodes", self.sweep_episodes)
        check_int("curve_points", self.curve_points)
        check_int("curve_games", self.curve_games)
        check_int("field_reps", self.field_reps, minimum=100)
        check_int("animation_frames", self.animation_frames, minimum=2)
        check_int("verdict_seeds", self.verdict_seeds)
        check_int("first_seed", self.first_seed, minimum=0)
        if self.sweep_engine not in ("serial", "ray"):
            raise ValueError(f"sweep_engine must be 'serial' or 'ray', got {self.sweep_engine!r}")
        for name in ("lander_games", "lander_faithful_games", "lander_bilinear_steps", "lander_dkrc_epochs",
                     "lander_ddpg_steps", "lander_sb3_steps", "lander_eval_games", "lander_train_seeds",
                     "lander_rl_seeds", "lander_ablation_games", "lander_ablation_seeds"):
            check_int(name, getattr(self, name))
        check_int("candidates", self.candidates)
        check_int("choice_games", self.choice_games)
        for name in ("lander_candidates", "lander_choice_games", "lander_choice_steps", "lander_budget"):
            check_int(name, getattr(self, name))
        if self.lander_sb3_steps % 16_384:
            raise ValueError(f"lander_sb3_steps must be whole PPO rollouts of 16 x 1024 steps, got {self.lander_sb3_steps}")
        for name in ("dp_actions", "dp_policy_actions"):
            check_int(name, getattr(self, name), minimum=2)
        if len(self.dp_grid) != 2:
            raise ValueError(f"dp_grid must be (angles, velocities), got {self.dp_grid!r}")
        for n in self.dp_grid:
            check_int("dp_grid", n, minimum=2)


DEV_SEED = 0
"""Seed of the development games' random starts (``random_starts(n, DEV_SEED)``, the games the
controllers were developed on): the book's choices (the ablation, the horizon study, the planner's
settings, which candidate model a training seed keeps) are made on them, never on the evaluation
games of :data:`~dkrc_lib.evaluate.rollouts.EVAL_SEED` that the verdicts rest on."""

TUNING_SEED = DEV_SEED + 1
"""Seed of the development games of the book's tuning tables (the ablations, the horizon study,
the Kalman filter's setting): starts that no choice among candidate models plays (those play the
games of :data:`DEV_SEED`), so that no row of a tuning table scores a model on the games that
chose it, and none are evaluation games."""

SEED_GROUPS = {
    "verdict": "controllers whose verdicts compare them with a threshold or with each other "
               "(the faithful DKRC and dkrc-mpc, the paper's DDPG and SB3's): ``verdict_seeds``",
    "default": "the other learned pendulum controllers: ``n_train_seeds``",
    "lander": "the lander's DKRC controllers: ``lander_train_seeds``",
    "lander-rl": "the lander's RL agents (minutes per seed): ``lander_rl_seeds``",
}
"""The groups of training seeds a profile sets. A seed of dkrc-mpc costs about a minute on 2 cores,
one of DDPG with the paper's settings about four, one of SB3's DDPG about three; the paper profile
pays for the two DDPGs' ten with fewer games per ablation row (``n_ablation_episodes``)."""

PROFILES: dict[str, Profile] = {
    "quick": Profile(
        name="quick",
        description="smoke test for CI: tiny budgets, same code paths",
        n_eval_episodes=4,
        n_train_seeds=1,
        verdict_seeds=2,
        dkrc_transitions=400,
        dkrc_epochs=3,
        bilinear_steps=60,
        ddpg_steps=600,
        sb3_steps=600,
        dp_grid=(61, 41),
        n_ablation_episodes=2,
        deployment_games=4,
        test_episodes=4,
        angle_step_deg=10,
        sweep_engine="serial",
        sweep_episodes=2,
        curve_points=3,
        curve_games=2,
        field_reps=200,
        animation_frames=25,
        lander_games=30,
        lander_faithful_games=10,
        lander_bilinear_steps=20,
        lander_dkrc_epochs=3,
        lander_ddpg_steps=400,
        lander_sb3_steps=16_384,
        lander_eval_games=3,
        lander_train_seeds=1,
        lander_rl_seeds=1,
        lander_ablation_games=2,
        lander_ablation_seeds=1,
        choice_games=1,
        lander_candidates=2,
        lander_choice_games=1,
        lander_choice_steps=60,
    ),
    "paper": Profile(
        name="paper",
        description="the paper's scale, with several seeds",
        n_eval_episodes=100,
        n_train_seeds=5,
        dkrc_transitions=2000,
        dkrc_epochs=70,
        bilinear_steps=3000,
        ddpg_steps=50_000,
        sb3_steps=20_000,
        dp_grid=(301, 201),
        n_ablation_episodes=30,
        deployment_games=50,
        test_episodes=20,
        angle_step_deg=1,
        sweep_engine="ray",
        sweep_episodes=20,
        lander_train_seeds=10,
        lander_eval_games=50,
    ),
}


PROFILES["paper-alt-seeds"] = PROFILES["paper"].replace(
    name="paper-alt-seeds",
    description="the paper's scale on training seeds disjoint from the paper profile's (from 10 on)",
    first_seed=10,
)
"""Its chapters show seed 10 by default (``first_seed``); ``python -m dkrc_lib ledger-check paper
paper-alt-seeds`` then compares the two builds' verdicts."""

WIDE_SEEDS = 30
"""Training seeds of every seed group a verdict rests on in the ``paper-wide`` profile."""
PROFILES["paper-wide"] = PROFILES["paper"].replace(
    name="paper-wide",
    description=f"the paper profile with {WIDE_SEEDS} training seeds for every learned controller a verdict"
                " rests on (a cluster's build)",
    verdict_seeds=WIDE_SEEDS,
    n_train_seeds=WIDE_SEEDS,
    lander_train_seeds=WIDE_SEEDS,
)
"""The paper profile at 30 seeds in the groups ``verdict``, ``default`` and ``lander``; the lander's RL
agents, on which no verdict rests, keep theirs. The intervals of the verdicts narrow by about
sqrt(3) to sqrt(6); the report says, per inconclusive verdict, whether that is enough
(:func:`dkrc_lib.book.ledger.undecided_frame`)."""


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
