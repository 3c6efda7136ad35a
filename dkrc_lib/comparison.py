"""Comparing controllers: every controller on the same games, summarised in one table."""

from __future__ import annotations

import hashlib

import numpy as np
import pandas as pd

from . import registry
from .artifacts import ArtifactError, read_json, write_json
from .codekeys import library
from .config import check_int
from .evaluate import uncertainty
from .evaluate.rollouts import EVAL_SEED, evaluate
from .paths import results_dir
from .reads import record_read
from .profiles import DEV_SEED, TUNING_SEED, get_profile
from .workers import run as run_in_workers

__all__ = ["DEV_SEED", "TUNING_SEED", "code_key", "cache_key", "evaluate_all", "evaluate_controllers", "seed_games", "summarise"]

_GAMES = "dkrc_lib.evaluate.rollouts"
"""The module that plays and summarises the games of an evaluation."""


def code_key(name: str) -> str:
    """Key of the code an evaluation of controller ``name`` runs: the controller's run-time code and
    the games' (:func:`dkrc_lib.registry.code_modules`, with their imports)."""
    return library().key([*registry.code_modules(name), _GAMES])


def cache_key(name: str, profile: str, seed: int) -> dict:
    """What a cached evaluation of a controller depends on: the code it runs and its artifacts."""
    h = hashlib.sha256()
    for path in registry.controller_artifacts(name, profile, seed):
        if path.exists():
            h.update(path.read_bytes())
    return {"code": code_key(name), "artifacts": h.hexdigest()[:16]}


_SUMMARY_KEYS = ("returns", "successes", "mean", "std", "ci95", "success_rate", "median_ms", "p95_ms")


def _evaluate_job(job) -> dict:
    (c, episodes, eval_seed, *options), keep = job
    full = evaluate(c, episodes, eval_seed, **(options[0] if options else {}))
    return {k: full[k] for k in _SUMMARY_KEYS + (("games",) if keep else ())}


def evaluate_all(jobs: list, workers: int = 2, games: bool = False) -> list[dict]:
    """``evaluate`` each ``(controller, episodes, eval_seed[, options])`` job (``options``: more
    arguments of :func:`~dkrc_lib.evaluate.rollouts.evaluate`, e.g. ``{"noise": (0.6, 1.0)}``),
    ``workers`` at a time (:func:`dkrc_lib.workers.run`); returns each job's returns, successes and
    summary, and with ``games`` its games as well (:class:`~dkrc_lib.evaluate.rollouts.Game`).

    Each game is deterministic, so the results equal those of a serial run; only the
    measured ms per step can differ slightly, as two games share the machine.
    """
    return run_in_workers(_evaluate_job, [(job, bool(games)) for job in jobs], workers)


def evaluate_controllers(names, profile, seeds=None, episodes=None, eval_seed: int = EVAL_SEED,
                         echo=None, cache: bool = True, workers: int = 2) -> tuple[pd.DataFrame, dict]:
    """Evaluate controllers on the same ``episodes`` random starts (of ``eval_seed``).

    Learned controllers are evaluated once per training seed (default: each one's seeds in the
    profile, :func:`~dkrc_lib.registry.seeds_for`), the others once. Returns a table
    with one row per (controller, training seed) and the raw results keyed the same way (their
    ``returns`` and ``successes``). With ``cache``, results are kept in
    ``data/results/<profile>/evaluations/`` and reused by a later chapter of the
    build only when the code the evaluation runs and the controller's artifacts are unchanged
    (:func:`cache_key`).
    The evaluations not cached run in ``workers`` processes side by side.
    """
    prof = get_profile(profile)
    given = None if seeds is None else list(seeds)
    episodes = prof.n_eval_episodes if episodes is None else check_int("episodes", episodes)
    workers = check_int("workers", workers)
    unknown = [n for n in names if n not in registry.CONTROLLERS]
    if unknown:
        raise ValueError(f"unknown controllers: {unknown}; choose from {', '.join(registry.names())}")
    loaded, raw, todo = {}, {}, []
    for name in names:
        learned = registry.CONTROLLERS[name].learned
        for s in ((registry.seeds_for(name, prof) if given is None else given) if learned else [0]):
            c = registry.load(name, prof.name, s)  # trains a missing artifact here, once
            key = cache_key(name, prof.name, s)
            path = results_dir(prof.name) / "evaluations" / f"{name}-seed{s}-{episodes}games-starts{eval_seed}.json"
            loaded[(name, s)] = c
            if cache and path.exists():
                try:
                    stored = read_json(path)
                    if stored.get("key") == key:
                        raw[(name, s)] = {k: np.asarray(v) if k in ("returns", "successes") else v
                                          for k, v in stored["result"].items()}
                        record_read(path)  # the chapter's games, reused: part of what it read
                        continue
                except ArtifactError:
                    pass
            todo.append(((name, s), c, key, path))
    if echo and todo:
        echo(f"evaluating {len(todo)} controller(s) x training seed(s) on {episodes} games each, "
             f"{workers} at a time: " + ", ".join(f"{n} (seed {s})" for (n, s), *_ in todo))
    results = evaluate_all([(c, episodes, eval_seed) for _, c, _, _ in todo], workers)
    for ((name, s), _, key, path), res in zip(todo, results):
        if cache:
            write_json(path, {"key": key, "result": res})
        raw[(name, s)] = res
    rows = []
    for (name, s), c in loaded.items():
        res = raw[(name, s)]
        rows.append({
            "controller": name, "train seed": s, "mean return": float(res["mean"]), "ci95": float(res["ci95"]),
            "success rate": float(res["success_rate"]), "median ms/step": float(res["median_ms"]),
            "p95 ms/step": float(res["p95_ms"]), "train samples": getattr(c, "train_samples", 0),
            "train seconds": getattr(c, "train_seconds", 0.0),
        })
    return pd.DataFrame(rows), {k: raw[k] for k in loaded}


def seed_games(raw: dict, name: str, key: str = "successes") -> list:
    """One controller's per-game ``key`` (``"successes"``, ``"returns"``, ...) for each of its training
    seeds, from results keyed ``(controller, seed)`` (as :func:`evaluate_controllers` returns them):
    what :mod:`~dkrc_lib.evaluate.uncertainty`'s intervals take."""
    out = [r[key] for (n, _), r in raw.items() if n == name]
    if not out:
        raise KeyError(f"no results of {name!r}; the results hold {sorted({n for n, _ in raw})}")
    return out


def summarise(frame: pd.DataFrame, raw: dict, optimum: float | None = None) -> pd.DataFrame:
    """One row per controller: the mean return over all games of all seeds and its 95% interval
    over training seeds and games (the two-stage bootstrap of
    :func:`~dkrc_lib.evaluate.uncertainty.mean_interval`: a rebuild that draws other training
    seeds moves the mean within it, where an interval over the pooled games alone would be too
    narrow), the spread of the per-seed means, success rate, return relative to the optimum,
    samples, time, ms/step."""
    out = []
    for name, group in frame.groupby("controller", sort=False):
        per_seed = [raw[(name, s)]["returns"] for s in group["train seed"]]
        succ = np.concatenate([raw[(name, s)]["successes"] for s in group["train seed"]])
        iv = uncertainty.mean_interval(per_seed)
        seed_means = group["mean return"].to_numpy()
        out.append({
            "controller": name,
            "seeds": len(group),
            "mean return": iv.estimate,
            "95% interval (seeds x games)": f"[{iv.low:.1f}, {iv.high:.1f}]",
            "seed means (min to max)": f"{seed_means.min():.0f} to {seed_means.max():.0f}" if len(group) > 1 else "",
            "success rate": succ.mean(),
            "vs optimum": (iv.estimate / optimum) if optimum else np.nan,
            "train samples": int(group["train samples"].iloc[0]),
            "train seconds": float(group["train seconds"].mean()),
            "median ms/step": float(group["median ms/step"].median()),
        })
    return pd.DataFrame(out).set_index("controller")
