"""Choosing one of a training seed's candidate models on development games.

A lifted model whose validation loss looks as good as the others' can still fail in closed loop
(chapter 4's table of every seed's candidates shows each one's validation loss beside its games). For a
controller whose registry entry says so, each training seed trains ``profile.candidates``
candidate models on the same data and validation split, each from another initialisation
(:attr:`~dkrc_lib.learn.bilinear.BilinearConfig.candidate`); the controller plays
``profile.choice_games`` development games (the starts of :data:`~dkrc_lib.profiles.DEV_SEED`,
never the evaluation games) with each candidate and keeps the one with the highest success rate,
ties broken by the higher mean return. Those games are environment transitions the controller
used: :attr:`Choice.transitions` counts them.

The choice is kept in ``data/artifacts/<profile>/choice-<model>-seed<seed>-<key>.json``; the key
hashes the candidates' artifacts' keys, the code that plays the games and the games themselves.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass

from .artifacts import ArtifactError, read_json, write_json
from .codekeys import library
from .config import check_int, check_seed
from .paths import artifacts_dir
from .profiles import DEV_SEED, Profile, get_profile
from .reads import record_read
from .trained import MODELS, load_model, model_stem, resolve, train_models
from .workers import run as run_in_workers

__all__ = ["Choice", "check_candidate", "choice_path", "prepare", "choose"]

_GAMES = "dkrc_lib.evaluate.rollouts"


@dataclass(frozen=True)
class Choice:
    """Which candidate a training seed keeps, and what each candidate did on the development games."""

    candidate: int
    """The candidate kept."""
    success_rates: tuple[float, ...]
    """Each candidate's share of the development games it won."""
    mean_returns: tuple[float, ...]
    """Each candidate's mean return on them."""
    games: int
    """Development games each candidate played."""
    transitions: int
    """Environment transitions all candidates' games took (samples the controller used)."""
    seconds: float
    """What training every candidate and playing its games took (s; measured, so it varies from
    run to run)."""


def check_candidate(profile: str | Profile, candidate) -> int:
    """``candidate`` as an index of one of the profile's candidate models (0 to ``candidates - 1``).

    Raises
    ------
    ValueError
        If it is no integer, or no candidate of the profile.
    """
    prof = get_profile(profile)
    candidate = check_int("candidate", candidate, minimum=0)
    if candidate >= prof.candidates:
        raise ValueError(f"candidate must be below the profile's {prof.candidates} candidates, got {candidate}")
    return candidate


def _settings(settings: dict | None, candidate: int) -> dict:
    return {**(settings or {}), "candidate": candidate}


def choice_path(model: str, make: str, profile: str | Profile, seed: int, settings: dict | None = None):
    """Where the choice for a model, maker, profile, seed and model settings is kept."""
    prof, seed = get_profile(profile), check_seed(seed)
    what = {
        "candidates": [model_stem(model, prof, seed, _settings(settings, c)).name for c in range(prof.candidates)],
        "make": make, "code": library().key([make.partition(":")[0], _GAMES]),
        "games": prof.choice_games, "dev_seed": DEV_SEED, "format": 2,
    }
    key = hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:12]
    return artifacts_dir(prof.name) / f"choice-{model}-seed{seed}-{key}.json"


def _play(job) -> dict:
    from .evaluate.rollouts import evaluate

    model, make, profile, seed, settings = job
    prof = get_profile(profile)
    started = time.perf_counter()
    trained_model = load_model(model, prof, seed, settings)
    res = evaluate(resolve(make)(trained_model), prof.choice_games, DEV_SEED, system=MODELS[model].system)
    return {"success_rate": res["success_rate"], "mean_return": float(res["mean"]), "steps": int(res["steps"].sum()),
            "seconds": trained_model.train_seconds + time.perf_counter() - started}


def _load(path, prof: Profile) -> Choice:
    stored = read_json(path)
    try:
        choice = Choice(int(stored["candidate"]), tuple(map(float, stored["success_rates"])),
                        tuple(map(float, stored["mean_returns"])), int(stored["games"]), int(stored["transitions"]),
                        float(stored["seconds"]))
    except (KeyError, TypeError, ValueError) as err:
        raise ArtifactError(f"corrupt choice in {path}: {err!r} (delete it to choose again)") from None
    if not 0 <= choice.candidate < prof.candidates or len(choice.success_rates) != prof.candidates:
        raise ArtifactError(f"{path} names no candidate of the profile's {prof.candidates} (delete it to choose again)")
    record_read(path)
    return choice


def _decide(played: list[dict], games: int) -> Choice:
    """The candidate with the highest success rate on the development games (ties: mean return)."""
    rates = tuple(p["success_rate"] for p in played)
    means = tuple(p["mean_return"] for p in played)
    best = max(range(len(played)), key=lambda c: (rates[c], means[c]))
    return Choice(best, rates, means, games, sum(p["steps"] for p in played), sum(p["seconds"] for p in played))


def prepare(model: str, make: str, profile: str | Profile, seeds, settings: dict | None = None,
            workers: int = 2) -> dict[int, Choice]:
    """Every training seed's choice for the models ``make`` makes from ``model``: loaded, or made
    and kept first, ``workers`` at a time (all missing candidates trained, then their development
    games played side by side). The same seeds give the same choices with any number of workers.

    Raises
    ------
    ValueError
        For an unknown model or profile, a bad seed or setting (before any work).
    ArtifactError
        If a kept choice is corrupt or names no candidate of the profile.
    """
    prof = get_profile(profile)
    seeds = [check_seed(s) for s in seeds]
    n = prof.candidates
    paths = {s: choice_path(model, make, prof, s, settings) for s in seeds}
    todo = [s for s in seeds if not paths[s].exists()]
    train_models([(model, s, _settings(settings, c)) for s in todo for c in range(n)], prof, workers)
    played = run_in_workers(_play, [(model, make, prof.name, s, _settings(settings, c))
                                    for s in todo for c in range(n)], workers)
    for i, s in enumerate(todo):
        choice = _decide(played[i * n:(i + 1) * n], prof.choice_games)
        write_json(paths[s], {"model": model, "make": make, "seed": s, **choice.__dict__})
    return {s: _load(paths[s], prof) for s in seeds}


def choose(model: str, make: str, profile: str | Profile, seed: int, settings: dict | None = None) -> Choice:
    """One training seed's choice (:func:`prepare`, in this process)."""
    return prepare(model, make, profile, [seed], settings, workers=1)[check_seed(seed)]
