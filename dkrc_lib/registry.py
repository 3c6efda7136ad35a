"""Every controller of the companion, by name: ``load(name, profile, seed)``.

A controller is a policy (:class:`dkrc_lib.control.policy.Policy`): ``reset()`` at a game's start,
``act(obs) -> np.ndarray``, and the attributes ``name``, ``train_samples`` and ``train_seconds``.
Each row of :data:`CONTROLLERS` says what makes it: the system it controls, the learned model it
plans or acts with (:data:`dkrc_lib.trained.MODELS`, loaded or trained on first use), the
function that makes it, the settings it takes and its group of training seeds. The names and what
each one is are listed in the README ("Controllers and evaluation") and in ``describe()``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from .config import COUNT_LIMIT, check_choice, check_count, check_seed
from .control.policy import READINGS
from .profiles import SEED_GROUPS, Profile, get_profile
from .recipes import dkrc_config
from .choice import Choice, check_candidate, choice_path, choose
from .choice import prepare as prepare_choices
from .trained import MODELS, load_model, model_config, model_files, resolve, train_models

__all__ = ["SETTINGS", "CHOICES", "SYSTEMS", "Spec", "CONTROLLERS", "names", "describe", "seeds_for", "check_settings",
           "prepare", "load", "controller_artifacts", "code_modules", "available"]

SETTINGS = {
    "lift_dim": "DKRC lift dimension N (the paper: 8)",
    "transitions": "DKRC training transitions K, a multiple of the 20-step episodes (the paper: 2000)",
    "horizon": "MPC planning horizon in steps (the book: 30)",
    "steps": "DDPG environment steps (the paper: 5e4)",
    "reading": "how a pendulum controller reads (cos, sin): 'projected' on the unit circle (the default) or "
               "'raw' (the paper's)",
    "candidate": "which of a training seed's candidate models a controller that chooses its model plays "
                 "(default: the one chosen on development games, dkrc_lib.choice)",
}
"""The settings a controller can be made with, instead of its profile's defaults."""
CHOICES = {"reading": READINGS}
"""The settings whose value is one of a few words (the others are integers)."""
SETTING_MAXIMUM = {"lift_dim": 1024, "transitions": COUNT_LIMIT, "horizon": 1000, "steps": COUNT_LIMIT}
"""The largest value of each integer setting: a lift of 1,024 dimensions has lifted matrices of 8 MiB
each and a condensed MPC of 1,000 steps a QP of a million entries per input; ten million transitions
or steps (:data:`~dkrc_lib.config.COUNT_LIMIT`) are days of work."""
SYSTEMS = ("pendulum", "lander")


@dataclass(frozen=True)
class Spec:
    """How to make one named controller."""

    description: str
    system: str
    """What it controls (:data:`SYSTEMS`)."""
    make: str | None
    """``"module:callable"`` that makes it: ``make(model, **settings)`` from its learned model, or
    ``make(profile, seed, **settings)`` when it has none; None: the trained model is the controller."""
    model: str | None = None
    """The learned model it is made from (:data:`dkrc_lib.trained.MODELS`), if any."""
    settings: tuple[str, ...] = ()
    """The :data:`SETTINGS` it can be made with (its model's, then its own, e.g. the horizon)."""
    seeds: str | None = None
    """Its group of training seeds (:data:`dkrc_lib.profiles.SEED_GROUPS`); None: not learned."""
    check: Callable[[Profile, dict], object] | None = None
    """Checks settings that no model of its own checks (before any work)."""
    chosen_by: str | None = None
    """``"module:callable"`` whose development games choose its model among each training seed's
    candidates (:mod:`dkrc_lib.choice`); None: it uses candidate 0."""

    @property
    def learned(self) -> bool:
        return self.seeds is not None

    def __post_init__(self):
        check_choice("system", self.system, SYSTEMS)
        if self.seeds is not None:
            check_choice("seed group", self.seeds, SEED_GROUPS)
        if self.model is not None:
            check_choice("model", self.model, MODELS)


_POL, _LANDER = "dkrc_lib.control.policies", "dkrc_lib.control.lander"
_LIFTED, _MPC = ("lift_dim", "transitions", "reading"), ("lift_dim", "transitions", "horizon", "reading")
_CHOOSING = (*_MPC, "candidate")
_ACTOR = "dkrc_lib.control.policy:ProjectedReading"


def _local_check(prof: Profile, settings: dict):
    return dkrc_config("state-kept", prof, transitions=settings.get("transitions"))


CONTROLLERS: dict[str, Spec] = {
    "dkrc-faithful-mpc": Spec("DKRC as the paper states it, MPC on the lifted model", "pendulum",
                              f"{_POL}:LiftedMPC", "dkrc-faithful", _MPC, "verdict"),
    "dkrc-faithful-lqr": Spec("DKRC as the paper states it, LQR on the lifted model", "pendulum",
                              f"{_POL}:LiftedLQR", "dkrc-faithful", _LIFTED, "default"),
    "dkrc-state-kept-mpc": Spec("DKRC, state kept in the lift, 10-step loss; MPC on that lifted model", "pendulum",
                                f"{_POL}:LiftedMPC", "dkrc-state-kept", _MPC, "default"),
    "dkrc-state-kept-lqr": Spec("DKRC, state kept in the lift, 10-step loss; LQR on that lifted model", "pendulum",
                                f"{_POL}:LiftedLQR", "dkrc-state-kept", _LIFTED, "default"),
    "dkrc-mpc": Spec("DKRC with one global bilinear lifted model: MPC by iterative LQR on it, from both directions "
                     "at a game's start, angle cost; its model chosen among candidates on development games",
                     "pendulum", f"{_POL}:dkrc_mpc", "bilinear", _CHOOSING, "verdict", chosen_by=f"{_POL}:dkrc_mpc"),
    "dkrc-mpc-kalman": Spec("dkrc-mpc planning from an extended Kalman filter's estimate on its learned model (for noisy "
                            "observations; the filter chosen on development games)", "pendulum",
                            f"{_POL}:dkrc_mpc_kalman", "bilinear", _CHOOSING, "default", chosen_by=f"{_POL}:dkrc_mpc"),
    "dkrc-linear-mpc": Spec("dkrc-mpc's lift and training with a linear lifted model (its ablation)", "pendulum",
                            f"{_POL}:dkrc_mpc", "linear", _MPC, "default"),
    "dkrc-local-mpc": Spec("DKRC-local: no learned lift; local least-squares models of the recorded transitions, "
                           "refitted along the plan, angle cost", "pendulum",
                           "dkrc_lib.control.local:dkrc_local_controller", None, ("transitions", "horizon"),
                           "default", _local_check),
    "el-mpc": Spec("MPC on the Euler-Lagrange ZOH model as the paper prints it (eq. zoh_mat)", "pendulum",
                   f"{_POL}:paper_el_mpc", settings=("horizon", "reading")),
    "el-lqr": Spec("LQR on the ZOH of the Euler-Lagrange linearisation in (th, thdot)", "pendulum", f"{_POL}:el_lqr"),
    "optimal": Spec("true-model optimum: dynamic programming on a (th, thdot) grid", "pendulum",
                    "dkrc_lib.control.optimal:optimal_controller"),
    "ddpg": Spec("DDPG with the paper's hyperparameters (the paper's DDPG table)", "pendulum", _ACTOR, "ddpg",
                 ("steps", "reading"), "verdict"),
    "sb3-ddpg": Spec("stable-baselines3 DDPG with the rl-zoo hyperparameters", "pendulum", _ACTOR, "sb3-ddpg",
                     ("steps", "reading"), "verdict"),
    "sb3-ddpg-paper": Spec("stable-baselines3 DDPG with the paper's hyperparameters (the paper's DDPG table): a second "
                           "implementation that checks ddpg's", "pendulum", _ACTOR, "sb3-ddpg-paper",
                           ("steps", "reading"), "default"),
    "lander-dkrc-faithful-mpc": Spec(
        "Lunar Lander: the paper's DKRC (raw observations and actions), MPC on its lifted linear model", "lander",
        f"{_LANDER}:lander_faithful_mpc", "lander-dkrc-faithful", seeds="lander"),
    "lander-dkrc-mpc": Spec(
        "Lunar Lander: bilinear lifted model of the flight, LTV MPC in engine powers, engines off on touchdown; "
        "its model chosen among candidates on development games", "lander", f"{_LANDER}:lander_dkrc_mpc",
        "lander-bilinear", ("candidate",), seeds="lander", chosen_by=f"{_LANDER}:lander_dkrc_mpc"),
    "lander-dkrc-linear-mpc": Spec("Lunar Lander: lander-dkrc-mpc with a linear lifted model (its ablation)",
                                   "lander", f"{_LANDER}:lander_dkrc_mpc", "lander-linear", seeds="lander"),
    "lander-heuristic": Spec("Lunar Lander: Gymnasium's own heuristic (no learning)", "lander",
                             f"{_LANDER}:heuristic_lander"),
    "lander-ddpg": Spec("Lunar Lander: DDPG with the paper's hyperparameters (the paper's DDPG table)", "lander",
                        None, "lander-ddpg", seeds="lander-rl"),
    "lander-sb3": Spec("Lunar Lander: stable-baselines3 PPO with rl-zoo's LunarLanderContinuous hyperparameters",
                       "lander", None, "lander-ppo", seeds="lander-rl"),
}


def names(system: str | None = None) -> list[str]:
    """The controllers' names (of one system, if given)."""
    if system is not None:
        check_choice("system", system, SYSTEMS)
    return [n for n, s in CONTROLLERS.items() if system is None or s.system == system]


def describe() -> dict[str, str]:
    """Each controller's one-line description."""
    return {n: s.description for n, s in CONTROLLERS.items()}


def _spec(name: str) -> Spec:
    return CONTROLLERS[check_choice("controller", name, CONTROLLERS)]


def seeds_for(name: str, profile: str | Profile) -> list[int]:
    """The training seeds of controller ``name`` in a profile's build (``[0]`` for one not learned)."""
    spec = _spec(name)
    return get_profile(profile).seeds(spec.seeds) if spec.learned else [0]


def _split(spec: Spec, settings: dict) -> tuple[dict, dict]:
    model_settings = MODELS[spec.model].settings if spec.model else ()
    return ({k: v for k, v in settings.items() if k in model_settings},
            {k: v for k, v in settings.items() if k not in model_settings})


def check_settings(name: str, settings: dict | None, profile: str | Profile = "paper") -> dict:
    """``settings`` checked for controller ``name`` before any work.

    Raises
    ------
    ValueError
        For an unknown controller, a setting the controller does not take (naming
        those it takes), or a bad value (e.g. transitions that are no multiple of 20).
    """
    spec, prof = _spec(name), get_profile(profile)
    settings = dict(settings or {})
    for key, value in settings.items():
        if key not in SETTINGS:
            raise ValueError(f"unknown setting {key!r}; the settings are {', '.join(SETTINGS)}")
        if key not in spec.settings:
            takes = ", ".join(spec.settings) or "none"
            raise ValueError(f"controller {name} takes no setting {key!r}; it takes: {takes}")
        if key in CHOICES:
            settings[key] = check_choice(key, value, CHOICES[key])
        elif key == "candidate":
            settings[key] = check_candidate(prof, value, spec.model)
        else:
            settings[key] = check_count(key, value, maximum=SETTING_MAXIMUM[key])
    model_settings, _ = _split(spec, settings)
    if model_settings:
        model_config(spec.model, prof, 0, model_settings)
    if spec.check is not None:
        spec.check(prof, settings)
    return settings


def _choice(spec: Spec, prof: Profile, seed: int, model_settings: dict) -> Choice | None:
    """The choice of a choosing controller's model (None: the controller does not choose, or a
    candidate was asked for)."""
    if spec.chosen_by is None or "candidate" in model_settings:
        return None
    return choose(spec.model, spec.chosen_by, prof, seed, model_settings)


def prepare(name: str, profile: str | Profile, seeds=None, workers: int = 2) -> None:
    """Train the learned models of controller ``name`` for its training seeds (default: all of the
    profile's), and make the choices of a choosing one, ``workers`` at a time."""
    spec, prof = _spec(name), get_profile(profile)
    seeds = seeds_for(name, prof) if seeds is None else [check_seed(s) for s in seeds]
    if spec.model is None or not spec.learned:
        return
    if spec.chosen_by is not None:
        prepare_choices(spec.model, spec.chosen_by, prof, seeds, workers=workers)
    else:
        train_models([(spec.model, s) for s in seeds], prof, workers)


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

    spec, prof, seed = _spec(name), get_profile(profile), check_seed(seed)
    settings = check_settings(name, settings, prof)
    use_fast_cpu()
    reading = settings.pop("reading", None)
    if spec.model is not None:
        model_settings, own = _split(spec, settings)
        choice = _choice(spec, prof, seed, model_settings)
        if choice is not None:
            model_settings = {**model_settings, "candidate": choice.candidate}
        model = load_model(spec.model, prof, seed, model_settings)
        controller = model if spec.make is None else resolve(spec.make)(model, **own)
        if choice is not None:  # the games that chose the model are samples it used; every
            controller.train_samples += choice.transitions  # candidate's training is its cost
            controller.train_seconds = choice.seconds
            controller.choice = choice
    else:
        controller = resolve(spec.make)(prof, seed, **settings)
    if reading is not None:
        controller.reading = reading
    controller.name = name
    return controller


def controller_artifacts(name: str, profile: str | Profile, seed: int, settings: dict | None = None) -> list[Path]:
    """The files a controller is loaded from (empty for one without a learned model)."""
    spec = _spec(name)
    if spec.model is None:
        return []
    model_settings, _ = _split(spec, check_settings(name, settings, profile))
    prof, seed = get_profile(profile), check_seed(seed)
    choice = _choice(spec, prof, seed, model_settings)
    if choice is None:
        return model_files(spec.model, prof, seed, model_settings)
    return [*model_files(spec.model, prof, seed, {**model_settings, "candidate": choice.candidate}),
            choice_path(spec.model, spec.chosen_by, prof, seed, model_settings)]


def code_modules(name: str) -> list[str]:
    """The library modules that hold a controller's run-time code: its maker's and its model's
    (what an evaluation of it depends on, with their imports: :mod:`dkrc_lib.codekeys`)."""
    spec = _spec(name)
    out = set(MODELS[spec.model].module_names()) if spec.model else set()
    if spec.make is not None:
        out.add(spec.make.partition(":")[0])
    return sorted(out)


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
