"""Comparing controllers: every controller on the same games, summarised in one table."""

from __future__ import annotations

import numpy as np
import pandas as pd

from . import controllers
from .metrics import mean_ci
from .profiles import get_profile
from .rollouts import EVAL_SEED, evaluate

__all__ = ["evaluate_controllers", "summarise"]


def evaluate_controllers(names, profile, seeds=None, episodes=None, eval_seed: int = EVAL_SEED,
                         echo=None) -> tuple[pd.DataFrame, dict]:
    """Evaluate controllers on the same ``episodes`` random starts (of ``eval_seed``).

    Learned controllers are evaluated once per training seed (default: the
    profile's ``n_train_seeds``), the others once. Returns a table with one row per
    (controller, training seed) and the raw results keyed the same way.
    """
    P = get_profile(profile)
    seeds = list(range(P.n_train_seeds)) if seeds is None else list(seeds)
    episodes = P.n_eval_episodes if episodes is None else episodes
    unknown = [n for n in names if n not in controllers.CONTROLLERS]
    if unknown:
        raise ValueError(f"unknown controllers: {unknown}")
    rows, raw = [], {}
    for name in names:
        for s in (seeds if controllers.CONTROLLERS[name].learned else [0]):
            if echo:
                echo(f"evaluating {name} (training seed {s}) on {episodes} games")
            c = controllers.load(name, P.name, s)
            res = evaluate(c, episodes, eval_seed)
            raw[(name, s)] = res
            rows.append({
                "controller": name, "train seed": s, "mean return": res["mean"], "ci95": res["ci95"],
                "success rate": res["success_rate"], "median ms/step": res["median_ms"],
                "p95 ms/step": res["p95_ms"], "train samples": getattr(c, "train_samples", 0),
                "train seconds": getattr(c, "train_seconds", 0.0),
            })
    return pd.DataFrame(rows), raw


def summarise(frame: pd.DataFrame, raw: dict, optimum: float | None = None) -> pd.DataFrame:
    """One row per controller: return (mean and 95% CI over all games of all seeds), the spread
    of the per-seed means, success rate, return relative to the optimum, samples, time, ms/step."""
    out = []
    for name, group in frame.groupby("controller", sort=False):
        returns = np.concatenate([raw[(name, s)]["returns"] for s in group["train seed"]])
        succ = np.concatenate([raw[(name, s)]["successes"] for s in group["train seed"]])
        mean, half = mean_ci(returns)
        seed_means = group["mean return"].to_numpy()
        out.append({
            "controller": name,
            "seeds": len(group),
            "mean return": mean,
            "95% CI": half,
            "seed means (min to max)": f"{seed_means.min():.0f} to {seed_means.max():.0f}" if len(group) > 1 else "",
            "success rate": succ.mean(),
            "vs optimum": (mean / optimum) if optimum else np.nan,
            "train samples": int(group["train samples"].iloc[0]),
            "train seconds": float(group["train seconds"].mean()),
            "median ms/step": float(group["median ms/step"].median()),
        })
    return pd.DataFrame(out).set_index("controller")
