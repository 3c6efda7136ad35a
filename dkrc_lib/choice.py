"""Choosing one of a training seed's candidate models on development games.

A lifted model whose validation loss looks as good as the others' can still fail in closed loop
(chapter 4's table of every seed's candidates shows each one's validation loss beside its games). For a
controller whose registry entry says so, each training seed trains candidate models on the same
data and validation split, each from another initialisation
(:attr:`~dkrc_lib.learn.bilinear.BilinearConfig.candidate`); the controller plays a few
development games (the starts of :data:`~dkrc_lib.profiles.DEV_SEED`, never the evaluation
games) with each candidate and keeps the one with the highest success rate, ties broken by the
higher mean return. Those games are environment transitions the controller used:
:attr:`Choice.transitions` counts them.

How many candidates and games, and when to stop, is the model's system's :class:`Rule`
(:func:`rule`): the pendulum's ``dkrc-mpc`` plays every candidate; the lander's ``lander-dkrc-mpc``
plays its candidates in turn, keeps the first that lands every choice game, and plays a further one
only while its games, at their longest, fit in the seed's budget of transitions
(``profile.lander_budget``, its exploratory data included), so that what it used is bounded before
it is spent.

The choice is kept in ``data/artifacts/<profile>/choice-<model>-seed<seed>-<key>.json``; the key
hashes the candidates' artifacts' keys, the code that plays the games, the rule and the games.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass

import numpy as np

from .artifacts import ArtifactError, read_json, write_json
from .codekeys import library
from .config import check_int, check_seed
from .paths import artifacts_dir
from .profiles import DEV_SEED, Profile, get_profile
from .reads import record_read
from .trained import MODELS, load_model, model_stem, resolve, train_models
from .workers import run as run_in_workers

__all__ = ["Choice", "Rule", "rule", "check_candidate", "choice_path", "prepare", "choose"]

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


@dataclass(frozen=True)
class Rule:
    """How a model's candidates are chosen among (:func:`rule`)."""

    candidates: int
    """At most this many candidates per training seed."""
    games: int
    """Development games each candidate plays."""
    steps: int | None = None
    """Steps a game may last (None: the environment's limit); a game cut there is lost."""
    budget: int | None = None
    """Transitions a seed may use, its training data and every choice game (None: no bound)."""
    first_winner: bool = False
    """Stop at the first candidate that wins every game (else every candidate plays)."""

    def __post_init__(self):
        if self.budget is not None and self.steps is None:
            raise ValueError("a budget of transitions needs games of bounded steps")


def rule(profile: str | Profile, model: str) -> Rule:
    """The choice's rule for a model (:data:`~dkrc_lib.trained.MODELS`) at a profile's scale."""
    prof = get_profile(profile)
    if model not in MODELS:
        raise ValueError(f"unknown model {model!r}; choose from {', '.join(MODELS)}")
    if MODELS[model].system == "lander":
        return Rule(prof.lander_candidates, prof.lander_choice_games, prof.lander_choice_steps, prof.lander_budget,
                    first_winner=True)
    return Rule(prof.candidates, prof.choice_games)


def check_candidate(profile: str | Profile, candidate, model: str) -> int:
    """``candidate`` as an index of one of a model's candidates at the profile's scale (0 to
    ``rule(profile, model).candidates - 1``).

    Raises
    ------
    ValueError
        If it is no integer, or no candidate of the profile.
    """
    n = rule(profile, model).candidates
    candidate = check_int("candidate", candidate, minimum=0)
    if candidate >= n:
        raise ValueError(f"candidate must be below the profile's {n} candidates, got {candidate}")
    return candidate


def _settings(settings: dict | None, candidate: int) -> dict:
    return {**(settings or {}), "candidate": candidate}


def choice_path(model: str, make: str, profile: str | Profile, seed: int, settings: dict | None = None):
    """Where the choice for a model, maker, profile, seed and model settings is kept."""
    prof, seed = get_profile(profile), check_seed(seed)
    r = rule(prof, model)
    what = {
        "candidates": [model_stem(model, prof, seed, _settings(settings, c)).name for c in range(r.candidates)],
        "make": make, "code": library().key([make.partition(":")[0], _GAMES]),
        "games": r.games, "dev_seed": DEV_SEED, "format": 2,
    }
    if r != Rule(r.candidates, r.games):  # a rule of more than counts (the pendulum's keys stay)
        what.update(steps=r.steps, budget=r.budget, first_winner=r.first_winner)
    key = hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:12]
    return artifacts_dir(prof.name) / f"choice-{model}-seed{seed}-{key}.json"


def _play(job) -> dict:
    """One candidate's development games (each at most the rule's steps)."""
    from .envs import make_lander, make_pendulum
    from .evaluate.rollouts import random_starts, rollout

    model, make, profile, seed, settings = job
    prof, system = get_profile(profile), MODELS[model].system
    r = rule(prof, model)
    started = time.perf_counter()
    trained_model = load_model(model, prof, seed, settings)
    controller = resolve(make)(trained_model)
    env = (make_lander if system == "lander" else make_pendulum)()
    games = [rollout(controller, seed=s, env=env, steps=r.steps, system=system) for s in random_starts(r.games, DEV_SEED)]
    env.close()
    returns = np.array([g.ret for g in games])
    return {"success_rate": float(np.mean([g.success for g in games])), "mean_return": float(returns.mean()),
            "steps": int(sum(g.steps for g in games)), "data": int(trained_model.n_samples),
            "seconds": trained_model.train_seconds + time.perf_counter() - started}


def _load(path, n: int) -> Choice:
    stored = read_json(path)
    try:
        choice = Choice(int(stored["candidate"]), tuple(map(float, stored["success_rates"])),
                        tuple(map(float, stored["mean_returns"])), int(stored["games"]), int(stored["transitions"]),
                        float(stored["seconds"]))
    except (KeyError, TypeError, ValueError) as err:
        raise ArtifactError(f"corrupt choice in {path}: {err!r} (delete it to choose again)") from None
    played = len(choice.success_rates)
    if not 0 < played <= n or len(choice.mean_returns) != played or not 0 <= choice.candidate < played:
        raise ArtifactError(f"{path} names no candidate played of the profile's {n} (delete it to choose again)")
    record_read(path)
    return choice


def _goes_on(r: Rule, played: list[dict]) -> bool:
    """Whether a seed whose candidates played ``played`` plays its next one."""
    if len(played) >= r.candidates:
        return False
    if not r.first_winner:
        return True
    if played[-1]["success_rate"] == 1.0:
        return False
    if r.budget is None:
        return True
    return played[-1]["data"] + sum(p["steps"] for p in played) + r.games * r.steps <= r.budget


def _decide(played: list[dict], games: int) -> Choice:
    """The candidate with the highest success rate on the development games (ties: mean return; the
    first of equals)."""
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
    r = rule(prof, model)
    paths = {s: choice_path(model, make, prof, s, settings) for s in seeds}
    todo = [s for s in seeds if not paths[s].exists()]
    played: dict[int, list[dict]] = {s: [] for s in todo}
    going = list(todo)
    while going:  # one candidate of every seed still choosing per round
        jobs = [(model, s, _settings(settings, len(played[s]))) for s in going]
        train_models(jobs, prof, workers)
        for (_, s, _), result in zip(jobs, run_in_workers(_play, [(model, make, prof.name, s, c)
                                                                  for _, s, c in jobs], workers)):
            played[s].append(result)
        going = [s for s in going if _goes_on(r, played[s])]
    for s in todo:
        choice = _decide(played[s], r.games)
        write_json(paths[s], {"model": model, "make": make, "seed": s, **choice.__dict__})
    return {s: _load(paths[s], r.candidates) for s in seeds}


def choose(model: str, make: str, profile: str | Profile, seed: int, settings: dict | None = None) -> Choice:
    """One training seed's choice (:func:`prepare`, in this process)."""
    return prepare(model, make, profile, [seed], settings, workers=1)[check_seed(seed)]
