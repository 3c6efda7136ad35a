"""Every learned model by name: how it is configured and trained, where its artifact lives, and
``load_model(name, profile, seed)``, which loads it or trains and saves it first.

A model's artifact is ``data/artifacts/<profile>/<name>-seed<seed>-<key>.{json,safetensors}``.
The key hashes what decides the trained weights (:func:`model_key`): the configuration, the seed,
the trainer's arguments, the code the trainer can run (its module and the library modules it
imports, as syntax trees without docstrings: :mod:`dkrc_lib.codekeys`) and the versions of the
packages that train it. The controllers' run-time code, the registry's table and this module
are not part of it: editing the MPC or a description retrains nothing, editing the bilinear
trainer retrains only the models it trains. Artifacts of older keys are not deleted.

=========================  ==========================================================================
model                      what it is
=========================  ==========================================================================
``dkrc-faithful``          the paper's DKRC: learned lift, lifted linear model by least squares
``dkrc-state-kept``        DKRC with the state kept in the lift and a 10-step prediction loss
``dkrc-no-l2``             the paper's DKRC trained without its second loss L2 (chapter 2's check of it)
``bilinear``               dkrc-mpc's global lifted model, bilinear in the torque
``linear``                 the same lift and training with a linear model (its ablation)
``ddpg``                   the paper's DDPG (its table's hyperparameters)
``sb3-ddpg``               stable-baselines3 DDPG with rl-zoo's hyperparameters
``sb3-ddpg-paper``         stable-baselines3 DDPG with the paper's DDPG table (the check of ``ddpg``)
``lander-dkrc-faithful``   the paper's DKRC on the lander (raw observations and actions)
``lander-bilinear``        lander-dkrc-mpc's bilinear lifted model of the flight
``lander-linear``          its linear ablation
``lander-ddpg``            the paper's DDPG table on the lander
``lander-ppo``             stable-baselines3 PPO with rl-zoo's LunarLanderContinuous hyperparameters
=========================  ==========================================================================
"""

from __future__ import annotations

import hashlib
import importlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from . import artifacts, recipes
from .workers import run as run_in_workers
from .codekeys import library, versions
from .config import check_choice, check_int, check_seed
from .paths import artifacts_dir
from .profiles import Profile, get_profile
from .reads import record_read

__all__ = ["MODEL_SETTINGS", "SETTING_MINIMUM", "ModelSpec", "MODELS", "resolve", "model_config", "model_key", "model_stem",
           "model_files", "load_model", "train_models"]

MODEL_SETTINGS = ("lift_dim", "transitions", "steps", "candidate")
"""The settings that change a trained model (see :data:`dkrc_lib.registry.SETTINGS`)."""
SETTING_MINIMUM = {"candidate": 0}
"""The smallest value of an integer setting where it is not 1 (candidates count from 0)."""


def resolve(path: str) -> Callable:
    """The object a ``"module:name"`` path names (imported on first use)."""
    module, _, name = path.partition(":")
    return getattr(importlib.import_module(module), name)


@dataclass(frozen=True)
class ModelSpec:
    """How one learned model is made."""

    description: str
    system: str
    """What it models: ``"pendulum"`` or ``"lander"``."""
    config: Callable[[Profile, int, dict], object]
    """``config(profile, seed, settings)``: its configuration (:mod:`dkrc_lib.recipes`)."""
    model_class: str
    """``"module:Class"`` of the trained model, whose ``load(stem, cfg=, seed=)`` reads its artifact."""
    trainer: str
    """``"module:function"`` that trains it: ``trainer(cfg, seed=, progress=, **trainer_args)``."""
    settings: tuple[str, ...] = ()
    """The :data:`MODEL_SETTINGS` it can be made with."""
    trainer_args: Callable[[Profile], dict] | None = None
    """Further (JSON) arguments of the trainer at a profile's scale; part of the key."""

    def __post_init__(self):
        unknown = set(self.settings) - set(MODEL_SETTINGS)
        if unknown:
            raise ValueError(f"unknown model settings {sorted(unknown)}; the settings are {', '.join(MODEL_SETTINGS)}")

    def module_names(self) -> list[str]:
        """The modules of its trainer and of its model class."""
        return sorted({self.trainer.partition(":")[0], self.model_class.partition(":")[0]})


def _lifted(fn, variant: str):
    return lambda P, s, o: fn(variant, P, o.get("lift_dim"), o.get("transitions"))


def _bilinear(variant: str):
    return lambda P, s, o: recipes.bilinear_config(variant, P, o.get("lift_dim"), o.get("transitions"),
                                                   o.get("candidate", 0))


_LIFTED = ("lift_dim", "transitions")
_DKRC, _BILINEAR, _ACTOR = "dkrc_lib.learn.dkrc", "dkrc_lib.learn.bilinear", "dkrc_lib.learn.actor:ActorPolicy"

MODELS: dict[str, ModelSpec] = {
    "dkrc-faithful": ModelSpec("the paper's DKRC: learned lift, lifted linear model", "pendulum",
                               _lifted(recipes.dkrc_config, "faithful"), f"{_DKRC}:DKRCModel", f"{_DKRC}:train_dkrc",
                               _LIFTED),
    "dkrc-state-kept": ModelSpec("DKRC, state kept in the lift, 10-step loss", "pendulum",
                                 _lifted(recipes.dkrc_config, "state-kept"), f"{_DKRC}:DKRCModel",
                                 f"{_DKRC}:train_dkrc", _LIFTED),
    "dkrc-no-l2": ModelSpec("the paper's DKRC trained without its second loss L2 (rank and norms)", "pendulum",
                            _lifted(recipes.dkrc_config, "no-l2"), f"{_DKRC}:DKRCModel",
                            f"{_DKRC}:train_dkrc", _LIFTED),
    "bilinear": ModelSpec("dkrc-mpc's global lifted model, bilinear in the torque", "pendulum",
                          _bilinear("bilinear"), f"{_BILINEAR}:BilinearModel",
                          f"{_BILINEAR}:train_bilinear", (*_LIFTED, "candidate")),
    "linear": ModelSpec("dkrc-mpc's lift and training with a linear lifted model", "pendulum",
                        _bilinear("linear"), f"{_BILINEAR}:BilinearModel",
                        f"{_BILINEAR}:train_bilinear", (*_LIFTED, "candidate")),
    "ddpg": ModelSpec("DDPG with the paper's hyperparameters", "pendulum",
                      lambda P, s, o: recipes.ddpg_config(P, o.get("steps")), _ACTOR,
                      "dkrc_lib.learn.ddpg:train_ddpg", ("steps",)),
    "sb3-ddpg": ModelSpec("stable-baselines3 DDPG with rl-zoo's hyperparameters", "pendulum",
                          lambda P, s, o: recipes.sb3_config(P, o.get("steps")), _ACTOR,
                          "dkrc_lib.learn.sb3:train_sb3_ddpg", ("steps",)),
    "sb3-ddpg-paper": ModelSpec("stable-baselines3 DDPG with the paper's DDPG table", "pendulum",
                                lambda P, s, o: recipes.sb3_paper_config(P, o.get("steps")), _ACTOR,
                                "dkrc_lib.learn.sb3:train_sb3_ddpg", ("steps",)),
    "lander-dkrc-faithful": ModelSpec("the paper's DKRC on the lander (raw observations and actions)", "lander",
                                      lambda P, s, o: recipes.lander_dkrc_config(P, s), f"{_DKRC}:DKRCModel",
                                      f"{_DKRC}:train_lander_dkrc",
                                      trainer_args=lambda P: {"games": P.lander_faithful_games}),
    "lander-bilinear": ModelSpec("lander-dkrc-mpc's bilinear lifted model of the flight", "lander",
                                 lambda P, s, o: recipes.lander_bilinear_config("bilinear", P, s,
                                                                                o.get("candidate", 0)),
                                 f"{_BILINEAR}:BilinearModel", f"{_BILINEAR}:train_lander_bilinear", ("candidate",),
                                 trainer_args=lambda P: {"games": P.lander_games}),
    "lander-linear": ModelSpec("lander-dkrc-mpc's lift and training with a linear lifted model", "lander",
                               lambda P, s, o: recipes.lander_bilinear_config("linear", P, s),
                               f"{_BILINEAR}:BilinearModel", f"{_BILINEAR}:train_lander_bilinear",
                               trainer_args=lambda P: {"games": P.lander_games}),
    "lander-ddpg": ModelSpec("the paper's DDPG table on the lander", "lander",
                             lambda P, s, o: recipes.lander_ddpg_config(P), _ACTOR, "dkrc_lib.learn.ddpg:train_ddpg"),
    "lander-ppo": ModelSpec("stable-baselines3 PPO with rl-zoo's LunarLanderContinuous hyperparameters", "lander",
                            lambda P, s, o: recipes.lander_ppo_config(P), _ACTOR,
                            "dkrc_lib.learn.sb3:train_sb3_lander"),
}


def _spec(name: str) -> ModelSpec:
    return MODELS[check_choice("model", name, MODELS)]


def _settings(name: str, settings: dict | None) -> dict:
    spec = _spec(name)
    out = {}
    for key, value in (settings or {}).items():
        if key not in spec.settings:
            takes = ", ".join(spec.settings) or "none"
            raise ValueError(f"model {name} takes no setting {key!r}; it takes: {takes}")
        out[key] = check_int(key, value, SETTING_MINIMUM.get(key, 1))
    return out


def model_config(name: str, profile: str | Profile, seed: int = 0, settings: dict | None = None):
    """The configuration model ``name`` is trained with at a profile's scale, with ``settings``.

    Raises
    ------
    ValueError
        For an unknown model or profile, a setting it does not take, or a bad value.
    """
    return _spec(name).config(get_profile(profile), check_seed(seed), _settings(name, settings))


def model_key(name: str, cfg, seed: int, profile: str | Profile) -> str:
    """The key of a trained model: a hash of its configuration, seed, trainer arguments, the code
    its trainer and model class can run, and the training packages' versions."""
    spec = _spec(name)
    args = spec.trainer_args(get_profile(profile)) if spec.trainer_args else {}
    what = {"config_class": type(cfg).__name__, "config": cfg.to_dict(), "seed": seed, "trainer": spec.trainer,
            "trainer_args": args, "code": library().key(spec.module_names()), "versions": versions()}
    return hashlib.sha256(json.dumps(what, sort_keys=True, default=str).encode()).hexdigest()[:12]


def model_stem(name: str, profile: str | Profile, seed: int = 0, settings: dict | None = None) -> Path:
    """Where the artifact of model ``name`` lives: ``data/artifacts/<profile>/<name>-seed<seed>-<key>``."""
    prof, seed = get_profile(profile), check_seed(seed)
    return _stem(name, prof, seed, model_config(name, prof, seed, settings))


def _stem(name: str, prof: Profile, seed: int, cfg) -> Path:
    return artifacts_dir(prof.name) / f"{name}-seed{seed}-{model_key(name, cfg, seed, prof)}"


def model_files(name: str, profile: str | Profile, seed: int = 0, settings: dict | None = None) -> list[Path]:
    """The two files of model ``name``'s artifact (which need not exist yet)."""
    stem = model_stem(name, profile, seed, settings)
    return [stem.with_suffix(".json"), stem.with_suffix(".safetensors")]


def load_model(name: str, profile: str | Profile = "paper", seed: int = 0, settings: dict | None = None,
               progress: bool = False):
    """The trained model ``name`` of a profile and seed, trained and saved first if there is none.

    Raises
    ------
    ValueError
        For an unknown model or profile, a bad seed or setting (before any training).
    ArtifactError
        If its artifact exists but is corrupt or does not match its configuration (with the
        hint to delete it to retrain).
    """
    from .learn.nets import use_fast_cpu

    spec, prof, seed = _spec(name), get_profile(profile), check_seed(seed)
    cfg = model_config(name, prof, seed, settings)
    stem = _stem(name, prof, seed, cfg)
    files = (stem.with_suffix(".json"), stem.with_suffix(".safetensors"))
    use_fast_cpu()
    if files[0].exists():
        try:
            model = resolve(spec.model_class).load(stem, cfg=cfg, seed=seed)
        except artifacts.ArtifactError as err:
            raise artifacts.ArtifactError(f"{err}\n(delete {stem}.* to retrain it)") from None
    else:
        args = spec.trainer_args(prof) if spec.trainer_args else {}
        model = resolve(spec.trainer)(cfg, seed=seed, progress=progress, **args)
        model.save(stem)
    record_read(*files)  # a chapter that uses this model depends on these files
    return model


def _train_one(job: tuple[str, str, int, dict]) -> int:
    name, profile, seed, settings = job
    load_model(name, profile, seed, settings)
    return seed


def train_models(jobs, profile: str | Profile, workers: int = 2) -> None:
    """Train the missing artifacts of ``(model, seed)`` or ``(model, seed, settings)`` jobs,
    ``workers`` at a time (:func:`dkrc_lib.workers.run`), in the order given (put the longest
    first: the workers then finish together). Each training is independent and deterministic, so
    running them side by side gives the same artifacts as running them one after the other."""
    prof = get_profile(profile)
    check_int("workers", workers)
    todo = []
    for name, seed, *more in jobs:
        settings = _settings(name, more[0] if more else None)  # refused before any training
        if not model_files(name, prof, check_seed(seed), settings)[0].exists():
            todo.append((name, prof.name, seed, settings))
    run_in_workers(_train_one, todo, workers)
