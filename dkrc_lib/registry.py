"""Every controller of the companion, by name: ``load(name, profile, seed)``.

A controller is a policy of :mod:`dkrc_lib.control.policies`: ``reset()`` at a
game's start, ``act(obs) -> np.ndarray`` of shape (1,), and the attributes
``name``, ``train_samples`` and ``train_seconds``. Learned controllers are loaded
from their artifacts in ``data/artifacts/<profile>/code-<hash>/`` (safetensors + JSON, keyed by
their full configuration, seed and training code), and trained and saved first when there is none.

===========================  ============================================================
name                         what it is
===========================  ============================================================
``dkrc-faithful-mpc``        the paper's DKRC: lifted linear model, MPC on C^T Q C
``dkrc-faithful-lqr``        LQR on the faithful lifted model
``dkrc-state-kept-mpc``      DKRC variant: state kept in the lift, 10-step loss; MPC on it
``dkrc-state-kept-lqr``      LQR on that state-kept lifted model
``dkrc-mpc``                 DKRC with one global bilinear lifted model (state kept, 20-step
                             loss), LTV MPC along the previous plan, the environment's angle cost
``dkrc-linear-mpc``          the same lift and training with a linear model (its ablation)
``dkrc-local-mpc``           DKRC-local: local models refitted along the plan at run time
                             (LTV MPC), with the environment's angle cost
``el-mpc``                   MPC on the Euler-Lagrange ZOH model as printed (eq. zoh_mat)
``el-lqr``                   LQR on the ZOH of the Euler-Lagrange linearisation in (th, thdot)
``optimal``                  the true-model optimum, dynamic programming on a grid
``ddpg``                     DDPG with the paper's hyperparameters (table my-label)
``sb3-ddpg``                 stable-baselines3 DDPG with the rl-zoo hyperparameters
``lander-dkrc-faithful-mpc`` the Lunar Lander (chapter 7): the paper's DKRC, MPC on its lifted model
``lander-dkrc-mpc``          the lander's best DKRC variant: a bilinear lifted model of the flight,
                             LTV MPC along the previous plan in engine powers, engines off on touchdown
``lander-dkrc-linear-mpc``   the same with a linear lifted model (its ablation)
``lander-heuristic``         Gymnasium's own ``heuristic`` for the lander (no learning)
``lander-ddpg``              the paper's DDPG table on the lander
``lander-sb3``               stable-baselines3 PPO with rl-zoo's LunarLanderContinuous hyperparameters
===========================  ============================================================

The lander's controllers act on Gymnasium's 8 observations and return 2 actions in [-1, 1]
(:mod:`dkrc_lib.control.lander`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Callable

from . import artifacts
from .book import paper
from .book.inputs import library_hash, record_read, training_code_hash
from .book.paths import artifacts_dir, results_dir
from .book.profiles import Profile, get_profile
from .config import check_choice, check_int, check_seed
from .control.local import LocalModel
from .control.lqr import dlqr
from .control.optimal import ValueGrid, solve_dp
from .control.lander import HeuristicLander, LanderBilinearMPC, LanderLiftedMPC
from .control.policies import AngleLQR, BilinearMPC, DPController, LiftedLQR, LiftedMPC, LocalMPC, StateMPC
from .learn.transitions import Transitions, collect_lander_transitions, collect_transitions
from .models import theta_zoh
from .models.costs import STATE_Q, TORQUE_R

__all__ = [
    "SETTINGS",
    "check_settings",
    "DKRC_VARIANTS",
    "CONTROLLERS",
    "Spec",
    "names",
    "load",
    "available",
    "artifact_stem",
    "controller_artifacts",
    "dkrc_config",
    "load_dkrc_model",
    "bilinear_config",
    "load_bilinear_model",
    "ddpg_config",
    "sb3_config",
    "load_ddpg",
    "local_dkrc_data",
    "dkrc_local_mpc",
    "train_missing",
    "train_jobs",
    "lander_data",
    "lander_dkrc_config",
    "lander_bilinear_config",
    "load_lander_model",
    "lander_rl_config",
    "load_lander_rl",
]

DKRC_VARIANTS = {
    "faithful": {},
    "state-kept": {"keep_state": True, "pred_steps": 10, "pred_weight": 1.0},
}
"""Model variants: the paper's method, and the state kept in the lift with a 10-step prediction loss."""
BILINEAR_VARIANTS = {"bilinear": {}, "linear": {"form": "linear"}}
"""Global lifted models of dkrc-mpc: bilinear in the input, and its linear ablation."""
DDPG_VARIANTS = ("paper", "sb3")
"""DDPG policies: the paper's settings (this library's DDPG) and stable-baselines3 with rl-zoo's."""
LANDER_BILINEAR = {"lift_dim": 8, "hidden": (32, 32)}
"""The lander's bilinear lifted model: 8 learned coordinates, a 32-32 tanh lift (the rest: dkrc-mpc's)."""
_VARIANTS = {"dkrc": tuple(DKRC_VARIANTS), "bilinear": tuple(BILINEAR_VARIANTS), "ddpg": DDPG_VARIANTS,
             "lander-dkrc": ("faithful",), "lander-bilinear": tuple(BILINEAR_VARIANTS), "lander-ddpg": ("paper",),
             "lander-sb3": ("ppo",)}


SETTINGS = {
    "lift_dim": "DKRC lift dimension N (the paper: 8)",
    "transitions": "DKRC training transitions K, a multiple of the 20-step episodes (the paper: 2000)",
    "horizon": "MPC planning horizon in steps (the book: 30)",
    "steps": "DDPG environment steps (the paper: 5e4)",
}
"""The settings a controller can be made with, instead of its profile's defaults."""


def _tag(settings: dict) -> str:
    return "".join(f"-{k}{settings[k]}" for k in sorted(settings))


def artifact_stem(kind: str, variant: str, profile: str | Profile, seed: int, settings: dict | None = None) -> Path:
    """Where the artifact of a learned model lives:
    ``data/artifacts/<profile>/code-<hash>/<kind>-<variant>[-<settings>]-seed<seed>``.

    It is keyed by what trained it: the configuration (profile, variant, ``settings``, seed)
    and the training code (:func:`~dkrc_lib.book.inputs.training_code_hash`). ``settings``
    are those that change the trained model (see :func:`_trained_settings`).
    """
    check_choice("artifact kind", kind, _VARIANTS)
    check_choice(f"{kind} variant", variant, _VARIANTS[kind])
    folder = artifacts_dir(get_profile(profile).name) / f"code-{training_code_hash()}"
    return folder / f"{kind}-{variant}{_tag(settings or {})}-seed{check_seed(seed)}"


def _trained_settings(kind: str, variant: str, profile: str | Profile, settings: dict | None) -> dict:
    """The settings that change a learned model from its profile's default (they name its artifact).

    A setting equal to the default shares the default's artifact; the MPC horizon never enters.
    """
    if kind.startswith("lander-"):
        return {}  # the lander's controllers take no settings
    if kind in ("dkrc", "bilinear"):
        default = (dkrc_config if kind == "dkrc" else bilinear_config)(variant, profile)
        defaults = {"lift_dim": default.lift_dim, "transitions": default.n_transitions}
    else:
        defaults = {"steps": (ddpg_config if variant == "paper" else sb3_config)(profile).total_steps}
    return {k: v for k, v in (settings or {}).items() if k in defaults and v != defaults[k]}


def _load_or_train(stem: Path, load: Callable, train: Callable):
    """``load(stem)`` if the artifact exists, else ``train()`` saved to ``stem``.

    A corrupt or mismatched artifact is refused, with the hint to delete it to retrain.
    """
    files = (stem.with_suffix(".json"), stem.with_suffix(".safetensors"))
    if files[0].exists():
        try:
            model = load(stem)
        except artifacts.ArtifactError as err:
            raise artifacts.ArtifactError(f"{err}\n(delete {stem}.* to retrain it)") from None
    else:
        model = train()
        model.save(stem)
    record_read(*files)  # a chapter that uses this model depends on these files
    return model


def _lifted_config(cls, variants: dict, what: str, variant: str, profile: str | Profile, lift_dim: int | None,
                   transitions: int | None, **scale_fields):
    """A lifted model's configuration ``cls(...)`` for a variant at a profile's scale, with the
    ``lift_dim`` and ``transitions`` settings; transitions must fill whole episodes."""
    scale = get_profile(profile)
    extra = dict(variants[check_choice(f"{what} variant", variant, variants)])
    if lift_dim is not None:
        extra["lift_dim"] = check_int("lift_dim", lift_dim)
    n = scale.dkrc_transitions if transitions is None else check_int("transitions", transitions)
    cfg = cls(n_transitions=n, **scale_fields, **extra)
    if cfg.n_transitions % cfg.episode_steps:
        raise ValueError(f"transitions must be a multiple of the {cfg.episode_steps}-step episodes, "
                         f"got {cfg.n_transitions}")
    return cfg


def dkrc_config(variant: str, profile: str | Profile, lift_dim: int | None = None, transitions: int | None = None):
    """The DKRC configuration of a model variant at a profile's scale (``lift_dim``, ``transitions``: settings)."""
    from .learn.dkrc import DKRCConfig

    return _lifted_config(DKRCConfig, DKRC_VARIANTS, "DKRC", variant, profile, lift_dim, transitions,
                          epochs=get_profile(profile).dkrc_epochs)


def load_dkrc_model(variant: str, profile: str | Profile = "paper", seed: int = 0, progress: bool = False,
                    settings: dict | None = None):
    """The trained DKRC model of a variant (trained and saved first if there is none).

    Raises
    ------
    ArtifactError
        If an artifact exists but is corrupt or was trained with another configuration.
    """
    from .learn.dkrc import DKRCModel, train_dkrc

    trained = _trained_settings("dkrc", variant, profile, settings)
    cfg = dkrc_config(variant, profile, **trained)
    stem = artifact_stem("dkrc", variant, profile, seed, trained)
    return _load_or_train(stem, lambda st: DKRCModel.load(st, cfg=cfg, seed=seed),
                          lambda: train_dkrc(cfg, seed=seed, progress=progress))


def bilinear_config(variant: str, profile: str | Profile, lift_dim: int | None = None,
                    transitions: int | None = None):
    """The configuration of dkrc-mpc's bilinear lifted model (or its linear ablation) at a profile's scale."""
    from .learn.bilinear import BilinearConfig

    return _lifted_config(BilinearConfig, BILINEAR_VARIANTS, "bilinear", variant, profile, lift_dim, transitions,
                          steps=get_profile(profile).bilinear_steps)


def load_bilinear_model(variant: str = "bilinear", profile: str | Profile = "paper", seed: int = 0,
                        progress: bool = False, settings: dict | None = None):
    """The trained bilinear lifted model of dkrc-mpc (trained and saved first if there is none)."""
    from .learn.bilinear import BilinearModel, train_bilinear

    trained = _trained_settings("bilinear", variant, profile, settings)
    cfg = bilinear_config(variant, profile, **trained)
    stem = artifact_stem("bilinear", variant, profile, seed, trained)
    return _load_or_train(stem, lambda st: BilinearModel.load(st, cfg=cfg, seed=seed),
                          lambda: train_bilinear(cfg, seed=seed, progress=progress))


def ddpg_config(profile: str | Profile, steps: int | None = None):
    """The paper's DDPG settings at a profile's scale (``learning_starts`` at most half the steps)."""
    from .learn.ddpg import DDPGConfig

    steps = get_profile(profile).ddpg_steps if steps is None else check_int("steps", steps)
    return DDPGConfig(total_steps=steps, learning_starts=min(1_000, steps // 2), eval_every=max(steps // 10, 1))


def sb3_config(profile: str | Profile, steps: int | None = None):
    """rl-zoo's SB3 DDPG settings at a profile's scale (``learning_starts`` at most half the steps)."""
    from .learn.sb3 import SB3Config

    steps = get_profile(profile).sb3_steps if steps is None else check_int("steps", steps)
    return SB3Config(total_steps=steps, learning_starts=min(10_000, max(steps // 2, 1)),
                     eval_every=max(steps // 10, 1))


def load_ddpg(variant: str, profile: str | Profile = "paper", seed: int = 0, progress: bool = False,
              settings: dict | None = None):
    """A trained DDPG policy, ``"paper"`` or ``"sb3"`` (trained and saved first if there is none)."""
    from .learn.ddpg import DDPGPolicy, train_ddpg
    from .learn.sb3 import train_sb3_ddpg

    check_choice("DDPG variant", variant, DDPG_VARIANTS)
    trained = _trained_settings("ddpg", variant, profile, settings)
    cfg = (ddpg_config if variant == "paper" else sb3_config)(profile, **trained)
    stem = artifact_stem("ddpg", variant, profile, seed, trained)
    trainer = train_ddpg if variant == "paper" else train_sb3_ddpg
    return _load_or_train(stem, lambda st: DDPGPolicy.load(st, cfg=cfg, seed=seed),
                          lambda: trainer(cfg, seed=seed, progress=progress))


# -- the Lunar Lander ---------------------------------------------------------------------------
_LANDER_DATA: dict = {}


def lander_data(kind: str, profile: str | Profile, seed: int) -> Transitions:
    """The transitions a lander DKRC model of this profile and seed learns from (collected once per
    process): ``"lander-dkrc"`` the faithful model's (raw observations and actions, few games),
    ``"lander-bilinear"`` lander-dkrc-mpc's (flight coordinates and engine powers)."""
    check_choice("lander model kind", kind, ("lander-dkrc", "lander-bilinear"))
    scale = get_profile(profile)
    games = scale.lander_faithful_games if kind == "lander-dkrc" else scale.lander_games
    key = (kind, games, check_seed(seed))
    if key not in _LANDER_DATA:
        _LANDER_DATA[key] = collect_lander_transitions(games, seed, coding="raw" if kind == "lander-dkrc" else "flight")
    return _LANDER_DATA[key]


def lander_dkrc_config(profile: str | Profile, seed: int = 0):
    """The faithful lander DKRC's configuration (the pendulum's defaults, the profile's epochs; K is
    the number of transitions its exploratory games give)."""
    from .learn.dkrc import DKRCConfig

    return DKRCConfig(n_transitions=lander_data("lander-dkrc", profile, seed).n,
                      epochs=get_profile(profile).lander_dkrc_epochs)


def lander_bilinear_config(variant: str, profile: str | Profile, seed: int = 0):
    """lander-dkrc-mpc's bilinear lifted model (or its linear ablation) at a profile's scale."""
    from .learn.bilinear import BilinearConfig

    extra = dict(BILINEAR_VARIANTS[check_choice("bilinear variant", variant, BILINEAR_VARIANTS)])
    return BilinearConfig(n_transitions=lander_data("lander-bilinear", profile, seed).n,
                          steps=get_profile(profile).lander_bilinear_steps, **LANDER_BILINEAR, **extra)


def load_lander_model(kind: str, variant: str, profile: str | Profile = "paper", seed: int = 0,
                      progress: bool = False):
    """A trained lander DKRC model: ``("lander-dkrc", "faithful")`` (:class:`~dkrc_lib.learn.dkrc.DKRCModel`
    on the 8 observations) or ``("lander-bilinear", "bilinear" | "linear")`` (a
    :class:`~dkrc_lib.learn.bilinear.BilinearModel` of the flight), trained and saved first if there is none."""
    import numpy as np

    from .envs import FLIGHT_GOAL, LANDER_GOAL
    from .learn.bilinear import BilinearModel, train_bilinear
    from .learn.dkrc import DKRCModel, train_dkrc

    stem = artifact_stem(kind, variant, profile, seed)
    data = lander_data(kind, profile, seed)
    if kind == "lander-dkrc":
        cfg = lander_dkrc_config(profile, seed)
        return _load_or_train(stem, lambda st: DKRCModel.load(st, cfg=cfg, seed=seed),
                              lambda: train_dkrc(cfg, seed, data, goal=LANDER_GOAL, scale=np.ones(8),
                                                 progress=progress))
    cfg = lander_bilinear_config(variant, profile, seed)
    return _load_or_train(stem, lambda st: BilinearModel.load(st, cfg=cfg, seed=seed),
                          lambda: train_bilinear(cfg, seed, data, goal=FLIGHT_GOAL, scale=np.ones(7),
                                                 progress=progress))


def lander_rl_config(kind: str, profile: str | Profile):
    """lander-ddpg's configuration (the paper's table) or lander-sb3's (rl-zoo's PPO) at a profile's scale."""
    from .learn.ddpg import LanderDDPGConfig
    from .learn.sb3 import SB3LanderConfig

    scale = get_profile(profile)
    if check_choice("lander RL kind", kind, ("lander-ddpg", "lander-sb3")) == "lander-ddpg":
        steps = scale.lander_ddpg_steps
        return LanderDDPGConfig(total_steps=steps, learning_starts=min(1_000, steps // 2),
                                eval_every=max(steps // 10, 1))
    return SB3LanderConfig(total_steps=scale.lander_sb3_steps, eval_every=min(65_536, scale.lander_sb3_steps))


def load_lander_rl(kind: str, variant: str | None = None, profile: str | Profile = "paper", seed: int = 0,
                   progress: bool = False):
    """A trained lander policy of ``"lander-ddpg"`` or ``"lander-sb3"`` (trained and saved first if there is none)."""
    from .learn.ddpg import DDPGPolicy, train_ddpg
    from .learn.sb3 import train_sb3_lander

    cfg = lander_rl_config(kind, profile)
    variant = _VARIANTS[kind][0] if variant is None else variant
    stem = artifact_stem(kind, variant, profile, seed)
    trainer = train_ddpg if kind == "lander-ddpg" else train_sb3_lander
    return _load_or_train(stem, lambda st: DDPGPolicy.load(st, cfg=cfg, seed=seed),
                          lambda: trainer(cfg, seed=seed, progress=progress))


def _train_one(args):
    kind, variant, profile, seed = args
    if kind in ("lander-dkrc", "lander-bilinear"):
        load_lander_model(kind, variant, profile, seed)
    elif kind in ("lander-ddpg", "lander-sb3"):
        load_lander_rl(kind, variant, profile, seed)
    else:
        {"dkrc": load_dkrc_model, "bilinear": load_bilinear_model, "ddpg": load_ddpg}[kind](variant, profile, seed)
    return seed


def train_missing(kind: str, variant: str, profile: str | Profile, seeds, workers: int = 2) -> None:
    """Train (in ``workers`` processes) the artifacts of these seeds that do not exist yet.

    Each seed's training is independent and deterministic, so running them side by
    side gives the same artifacts as running them one after the other.
    """
    train_jobs([(kind, variant, s) for s in seeds], profile, workers)


def train_jobs(jobs, profile: str | Profile, workers: int = 2) -> None:
    """Train the missing artifacts of ``(kind, variant, seed)`` jobs in ``workers`` processes,
    in the order given (put the longest first: the workers then finish together)."""
    import concurrent.futures as cf
    import multiprocessing as mp

    name = get_profile(profile).name
    workers = check_int("workers", workers)
    jobs = [(kind, variant, check_seed(s)) for kind, variant, s in jobs]
    todo = [(k, v, name, s) for k, v, s in jobs if not artifact_stem(k, v, name, s).with_suffix(".json").exists()]
    if workers <= 1 or len(todo) <= 1:
        for job in todo:
            _train_one(job)
        return
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("fork")) as pool:
        list(pool.map(_train_one, todo))


def local_dkrc_data(profile: str | Profile, seed: int, transitions: int | None = None) -> Transitions:
    """The transitions of the DKRC models of this profile and seed (all of them, K = n_transitions)."""
    cfg = dkrc_config("state-kept", profile, transitions=transitions)
    return collect_transitions(cfg.n_transitions, cfg.episode_steps, seed, cfg.starts)


def dkrc_local_mpc(data: Transitions, horizon: int | None = None, **local_options) -> LocalMPC:
    """DKRC-local on these transitions: local models (:class:`LocalModel`) refitted along the plan,
    the environment's angle cost. ``local_options`` go to :class:`LocalModel` (``k`` is capped
    at the number of transitions)."""
    start = time.perf_counter()
    local_options.setdefault("k", min(128, data.n))
    local = LocalModel(data, **local_options)
    kwargs = {} if horizon is None else {"horizon": horizon}
    return LocalMPC(local, cost="angle", train_samples=data.n, train_seconds=time.perf_counter() - start, **kwargs)


def _build_dkrc_local(scale: Profile, seed: int, settings: dict) -> LocalMPC:
    start = time.perf_counter()
    data = local_dkrc_data(scale, seed, settings.get("transitions"))
    controller = dkrc_local_mpc(data, settings.get("horizon"))
    controller.train_seconds = time.perf_counter() - start  # collecting the data included
    return controller


def _build_el_lqr(scale: Profile, seed: int, settings: dict) -> AngleLQR:
    K, _, _ = dlqr(*theta_zoh(), STATE_Q, TORQUE_R)
    return AngleLQR(K)


def _horizon(settings: dict) -> dict:
    return {"horizon": settings["horizon"]} if "horizon" in settings else {}


@lru_cache(maxsize=4)
def _value_grid(profile: str, shape: tuple[int, int], n_actions: int, steps: int):
    """The optimum's value functions: solved once per library version and kept in
    ``data/results/<profile>/optimal/`` (a minute at the paper's grid, which every chapter that
    plays the optimum would otherwise spend again)."""
    stem = results_dir(profile) / "optimal" / f"value-grid-{shape[0]}x{shape[1]}-a{n_actions}-s{steps}"
    key = {"code": library_hash()}
    try:
        return ValueGrid.load(stem, expect=key)
    except artifacts.ArtifactError:  # none yet, of other code, or corrupt: solve it again
        grid = solve_dp(*shape, n_actions=n_actions, steps=steps)
        grid.save(stem, key)
        return grid


def _build_optimal(scale: Profile, seed: int, settings: dict) -> DPController:
    grid = _value_grid(scale.name, tuple(scale.dp_grid), scale.dp_actions, scale.episode_steps)
    return DPController(grid, n_actions=scale.dp_policy_actions)


@dataclass(frozen=True)
class Spec:
    """How to make one named controller, and which artifacts it is loaded from."""

    description: str
    build: Callable[[Profile, int, dict], object]
    learned: bool
    artifact: tuple[str, str] | None = None
    """``(kind, variant)`` of the artifact it is loaded from (None: it has none)."""
    settings: tuple[str, ...] = ()
    """The :data:`SETTINGS` it can be made with."""
    env: str = "pendulum"
    """What it controls: ``"pendulum"`` or ``"lander"``."""


_DKRC_LIFTED = ("lift_dim", "transitions")
CONTROLLERS: dict[str, Spec] = {
    "dkrc-faithful-mpc": Spec("DKRC as the paper states it, MPC on the lifted model",
                              lambda P, s, o: LiftedMPC(load_dkrc_model("faithful", P, s, settings=o), **_horizon(o)),
                              True, ("dkrc", "faithful"), (*_DKRC_LIFTED, "horizon")),
    "dkrc-faithful-lqr": Spec("DKRC as the paper states it, LQR on the lifted model",
                              lambda P, s, o: LiftedLQR(load_dkrc_model("faithful", P, s, settings=o)),
                              True, ("dkrc", "faithful"), _DKRC_LIFTED),
    "dkrc-state-kept-mpc": Spec("DKRC, state kept in the lift, 10-step loss; MPC on that lifted model",
                                lambda P, s, o: LiftedMPC(load_dkrc_model("state-kept", P, s, settings=o),
                                                          **_horizon(o)),
                                True, ("dkrc", "state-kept"), (*_DKRC_LIFTED, "horizon")),
    "dkrc-state-kept-lqr": Spec("DKRC, state kept in the lift, 10-step loss; LQR on that lifted model",
                                lambda P, s, o: LiftedLQR(load_dkrc_model("state-kept", P, s, settings=o)),
                                True, ("dkrc", "state-kept"), _DKRC_LIFTED),
    "dkrc-mpc": Spec("DKRC with one global bilinear lifted model: LTV MPC along the previous plan, angle cost",
                     lambda P, s, o: BilinearMPC(load_bilinear_model("bilinear", P, s, settings=o), **_horizon(o)),
                     True, ("bilinear", "bilinear"), (*_DKRC_LIFTED, "horizon")),
    "dkrc-linear-mpc": Spec("dkrc-mpc's lift and training with a linear lifted model (its ablation)",
                            lambda P, s, o: BilinearMPC(load_bilinear_model("linear", P, s, settings=o), **_horizon(o)),
                            True, ("bilinear", "linear"), (*_DKRC_LIFTED, "horizon")),
    "dkrc-local-mpc": Spec("DKRC-local: local least-squares models refitted along the plan, angle cost (best variant)",
                     _build_dkrc_local, True, None, ("transitions", "horizon")),
    "el-mpc": Spec("MPC on the Euler-Lagrange ZOH model as the paper prints it (eq. zoh_mat)",
                   lambda P, s, o: StateMPC(paper.matrix("A_d"), paper.matrix("B_d"), **_horizon(o)), False,
                   None, ("horizon",)),
    "el-lqr": Spec("LQR on the ZOH of the Euler-Lagrange linearisation in (th, thdot)", _build_el_lqr, False),
    "optimal": Spec("true-model optimum: dynamic programming on a (th, thdot) grid", _build_optimal, False),
    "ddpg": Spec("DDPG with the paper's hyperparameters (table my-label)",
                 lambda P, s, o: load_ddpg("paper", P, s, settings=o), True, ("ddpg", "paper"), ("steps",)),
    "sb3-ddpg": Spec("stable-baselines3 DDPG with the rl-zoo hyperparameters",
                     lambda P, s, o: load_ddpg("sb3", P, s, settings=o), True, ("ddpg", "sb3"), ("steps",)),
    "lander-dkrc-faithful-mpc": Spec(
        "Lunar Lander: the paper's DKRC (raw observations and actions), MPC on its lifted linear model",
        lambda P, s, o: LanderLiftedMPC(load_lander_model("lander-dkrc", "faithful", P, s)), True,
        ("lander-dkrc", "faithful"), env="lander"),
    "lander-dkrc-mpc": Spec(
        "Lunar Lander: bilinear lifted model of the flight, LTV MPC in engine powers, engines off on touchdown",
        lambda P, s, o: LanderBilinearMPC(load_lander_model("lander-bilinear", "bilinear", P, s)), True,
        ("lander-bilinear", "bilinear"), env="lander"),
    "lander-dkrc-linear-mpc": Spec(
        "Lunar Lander: lander-dkrc-mpc with a linear lifted model (its ablation)",
        lambda P, s, o: LanderBilinearMPC(load_lander_model("lander-bilinear", "linear", P, s)), True,
        ("lander-bilinear", "linear"), env="lander"),
    "lander-heuristic": Spec("Lunar Lander: Gymnasium's own heuristic (no learning)",
                             lambda P, s, o: HeuristicLander(), False, env="lander"),
    "lander-ddpg": Spec("Lunar Lander: DDPG with the paper's hyperparameters (table my-label)",
                        lambda P, s, o: load_lander_rl("lander-ddpg", "paper", P, s), True,
                        ("lander-ddpg", "paper"), env="lander"),
    "lander-sb3": Spec("Lunar Lander: stable-baselines3 PPO with rl-zoo's LunarLanderContinuous hyperparameters",
                       lambda P, s, o: load_lander_rl("lander-sb3", "ppo", P, s), True,
                       ("lander-sb3", "ppo"), env="lander"),
}


def names() -> list[str]:
    """The controllers' names."""
    return list(CONTROLLERS)


def _spec(name: str) -> Spec:
    return CONTROLLERS[check_choice("controller", name, CONTROLLERS)]


def check_settings(name: str, settings: dict | None, profile: str | Profile = "paper") -> dict:
    """``settings`` checked for controller ``name`` before any work.

    Raises
    ------
    ValueError
        For an unknown controller, a setting the controller does not take (naming
        those it takes), or a bad value (e.g. transitions that are no multiple of 20).
    """
    spec = _spec(name)
    settings = dict(settings or {})
    for key, value in settings.items():
        if key not in SETTINGS:
            raise ValueError(f"unknown setting {key!r}; the settings are {', '.join(SETTINGS)}")
        if key not in spec.settings:
            takes = ", ".join(spec.settings) or "none"
            raise ValueError(f"controller {name} takes no setting {key!r}; it takes: {takes}")
        settings[key] = check_int(key, value)
    if (spec.artifact is not None and spec.artifact[0] in ("dkrc", "bilinear")) or name == "dkrc-local-mpc":
        dkrc_config("faithful", profile, settings.get("lift_dim"), settings.get("transitions"))
    if "steps" in settings:
        (ddpg_config if name == "ddpg" else sb3_config)(profile, settings["steps"])
    return settings


def controller_artifacts(name: str, profile: str | Profile, seed: int, settings: dict | None = None) -> list[Path]:
    """The files a controller is loaded from (empty for one without artifacts)."""
    spec = _spec(name)
    if spec.artifact is None:
        return []
    kind, variant = spec.artifact
    trained = _trained_settings(kind, variant, profile, check_settings(name, settings, profile))
    stem = artifact_stem(kind, variant, profile, seed, trained)
    return [stem.with_suffix(".json"), stem.with_suffix(".safetensors")]


def load(name: str, profile: str | Profile = "paper", seed: int = 0, settings: dict | None = None):
    """The controller called ``name``, for a profile, a training seed and optional :data:`SETTINGS`.

    Raises
    ------
    ValueError
        For an unknown name, profile, setting or a bad seed (before any training).
    ArtifactError
        For a corrupt or mismatched artifact.
    """
    from .learn.nets import use_fast_cpu

    spec = _spec(name)
    scale = get_profile(profile)
    seed = check_seed(seed)
    settings = check_settings(name, settings, scale)
    use_fast_cpu()
    controller = spec.build(scale, seed, settings)
    controller.name = name
    return controller


def available(candidates: list[str], profile: str | Profile, seed: int = 0) -> tuple[list[str], dict[str, str]]:
    """The controllers of ``candidates`` that can be built (``load`` succeeds), and why the others cannot.

    A learned model may have no controller of some kind (e.g. no stabilising LQR for
    its lifted model); such a controller is left out with the reason.
    """
    usable, reasons = [], {}
    for name in candidates:
        try:
            load(name, profile, seed)
            usable.append(name)
        except ValueError as err:
            reasons[name] = str(err)
    return usable, reasons
