"""Each learned model's configuration at a profile's scale: the one place that maps a
:class:`~dkrc_lib.profiles.Profile` (and a controller's settings) to the configurations of
:mod:`dkrc_lib.learn`.

A trained model is keyed by the configuration it returns (:mod:`dkrc_lib.trained`), not by
this code: a change here that leaves the configurations as they were retrains nothing.
"""

from __future__ import annotations

from .config import check_choice, check_int
from .learn.bilinear import BilinearConfig
from .learn.ddpg import DDPGConfig, LanderDDPGConfig
from .learn.dkrc import DKRCConfig
from .learn.sb3 import SB3Config, SB3LanderConfig
from .learn.transitions import lander_transitions
from .profiles import Profile, get_profile

__all__ = ["DKRC_VARIANTS", "BILINEAR_VARIANTS", "LANDER_BILINEAR", "dkrc_config", "bilinear_config",
           "ddpg_config", "sb3_config", "lander_dkrc_config", "lander_bilinear_config", "lander_ddpg_config",
           "lander_ppo_config"]

DKRC_VARIANTS = {
    "faithful": {},
    "state-kept": {"keep_state": True, "pred_steps": 10, "pred_weight": 1.0},
    "no-l2": {"rank_weight": 0.0, "norm_weight": 0.0},
}
"""Model variants: the paper's method, the state kept in the lift with a 10-step prediction loss,
and the paper's method without its second loss L2 (the claim that L2 makes the lifted pair
controllable is measured against it)."""
BILINEAR_VARIANTS = {"bilinear": {}, "linear": {"form": "linear"}}
"""Global lifted models of dkrc-mpc: bilinear in the input, and its linear ablation."""
LANDER_BILINEAR = {"lift_dim": 8, "hidden": (32, 32)}
"""The lander's bilinear lifted model: 8 learned coordinates, a 32-32 tanh lift (the rest: dkrc-mpc's)."""


def _lifted_config(cls, variants: dict, what: str, variant: str, profile: str | Profile, lift_dim: int | None,
                   transitions: int | None, **profile_fields):
    """A lifted model's configuration ``cls(...)`` for a variant at a profile's scale, with the
    ``lift_dim`` and ``transitions`` settings; transitions must fill whole episodes."""
    prof = get_profile(profile)
    extra = dict(variants[check_choice(f"{what} variant", variant, variants)])
    if lift_dim is not None:
        extra["lift_dim"] = check_int("lift_dim", lift_dim)
    n = prof.dkrc_transitions if transitions is None else check_int("transitions", transitions)
    cfg = cls(n_transitions=n, **profile_fields, **extra)
    if cfg.n_transitions % cfg.episode_steps:
        raise ValueError(f"transitions must be a multiple of the {cfg.episode_steps}-step episodes, "
                         f"got {cfg.n_transitions}")
    return cfg


def dkrc_config(variant: str, profile: str | Profile, lift_dim: int | None = None,
                transitions: int | None = None) -> DKRCConfig:
    """The DKRC configuration of a model variant at a profile's scale (``lift_dim``, ``transitions``: settings)."""
    return _lifted_config(DKRCConfig, DKRC_VARIANTS, "DKRC", variant, profile, lift_dim, transitions,
                          epochs=get_profile(profile).dkrc_epochs)


def bilinear_config(variant: str, profile: str | Profile, lift_dim: int | None = None,
                    transitions: int | None = None, candidate: int = 0) -> BilinearConfig:
    """The configuration of dkrc-mpc's bilinear lifted model (or its linear ablation) at a profile's
    scale; ``candidate``: which of a training seed's candidates (:mod:`dkrc_lib.choice`)."""
    return _lifted_config(BilinearConfig, BILINEAR_VARIANTS, "bilinear", variant, profile, lift_dim, transitions,
                          steps=get_profile(profile).bilinear_steps, candidate=check_int("candidate", candidate, 0))


def _curve(prof: Profile, steps: int) -> dict:
    """A learning curve's settings at a profile's scale: ``curve_points`` evaluations of ``curve_games`` games."""
    return {"eval_every": max(steps // prof.curve_points, 1), "eval_games": prof.curve_games}


def ddpg_config(profile: str | Profile, steps: int | None = None) -> DDPGConfig:
    """The paper's DDPG settings at a profile's scale (``learning_starts`` at most half the steps)."""
    prof = get_profile(profile)
    steps = prof.ddpg_steps if steps is None else check_int("steps", steps)
    return DDPGConfig(total_steps=steps, learning_starts=min(1_000, steps // 2), **_curve(prof, steps))


def sb3_config(profile: str | Profile, steps: int | None = None) -> SB3Config:
    """rl-zoo's SB3 DDPG settings at a profile's scale (``learning_starts`` at most half the steps)."""
    prof = get_profile(profile)
    steps = prof.sb3_steps if steps is None else check_int("steps", steps)
    return SB3Config(total_steps=steps, learning_starts=min(10_000, max(steps // 2, 1)), **_curve(prof, steps))


def sb3_paper_config(profile: str | Profile, steps: int | None = None) -> SB3Config:
    """SB3's DDPG configured with the paper's DDPG table as :func:`ddpg_config` sets it (its steps,
    discount, buffer, batch, target rate, the actor's and the critic's learning rates, networks,
    Ornstein-Uhlenbeck noise, random steps and learning curve): the second implementation that
    checks the book's own."""
    paper = ddpg_config(profile, steps)
    return SB3Config(total_steps=paper.total_steps, gamma=paper.gamma, buffer_size=paper.buffer_size,
                     learning_starts=paper.learning_starts, learning_rate=paper.actor_lr,
                     critic_learning_rate=paper.critic_lr, batch_size=paper.batch_size, tau=paper.tau,
                     noise=paper.noise, noise_std=paper.noise_sigma, ou_theta=paper.ou_theta, net_arch=paper.hidden,
                     eval_every=paper.eval_every, eval_games=paper.eval_games)


def lander_dkrc_config(profile: str | Profile, seed: int = 0) -> DKRCConfig:
    """The faithful lander DKRC's configuration (the pendulum's defaults, the profile's epochs; K is
    the number of transitions its exploratory games give)."""
    prof = get_profile(profile)
    data = lander_transitions(prof.lander_faithful_games, seed, "raw")
    return DKRCConfig(n_transitions=data.n, epochs=prof.lander_dkrc_epochs)


def lander_bilinear_config(variant: str, profile: str | Profile, seed: int = 0, candidate: int = 0) -> BilinearConfig:
    """lander-dkrc-mpc's bilinear lifted model (or its linear ablation) at a profile's scale: one
    of a training seed's candidates (:mod:`dkrc_lib.choice`)."""
    prof = get_profile(profile)
    extra = dict(BILINEAR_VARIANTS[check_choice("bilinear variant", variant, BILINEAR_VARIANTS)])
    data = lander_transitions(prof.lander_games, seed, "flight")
    return BilinearConfig(n_transitions=data.n, steps=prof.lander_bilinear_steps, candidate=candidate,
                          **LANDER_BILINEAR, **extra)


def lander_ddpg_config(profile: str | Profile) -> LanderDDPGConfig:
    """lander-ddpg's configuration: the paper's DDPG table at a profile's scale."""
    prof = get_profile(profile)
    steps = prof.lander_ddpg_steps
    return LanderDDPGConfig(total_steps=steps, learning_starts=min(1_000, steps // 2), **_curve(prof, steps))


def lander_ppo_config(profile: str | Profile) -> SB3LanderConfig:
    """lander-sb3's configuration: rl-zoo's PPO for the continuous lander at a profile's scale."""
    prof = get_profile(profile)
    steps = prof.lander_sb3_steps
    return SB3LanderConfig(total_steps=steps, eval_every=min(65_536, steps), eval_games=prof.curve_games)
