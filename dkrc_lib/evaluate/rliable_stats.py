"""The RL field's statistics over training seeds, computed by rliable (Agarwal et al., 2021).

Since "Deep Reinforcement Learning at the Edge of the Statistical Precipice", methods trained on a
few seeds are compared by

* the **interquartile mean** (IQM) of the runs' scores: their mean once a quarter of the runs,
  rounded down, is set aside at each end (scipy's ``trim_mean``; of 10 runs the middle 6, of 3
  runs all), with a **stratified bootstrap** interval (the runs resampled within each task);
* a **performance profile**: the share of runs whose score exceeds each threshold tau;
* the **probability of improvement** P(X > Y): the chance that a run of X scores above a run of Y
  (the Mann-Whitney U statistic divided by the number of pairs), with its bootstrap interval.

Here a *run* is one training seed of a learned controller and its *score* that seed's mean over
the evaluation games (its return, or the share of games it succeeds in), on one task (the system
from random starts). rliable's bootstrap resamples the seeds only, as each seed's score is already
its mean over its games; the book's own intervals (:mod:`~dkrc_lib.evaluate.uncertainty`)
resample the seeds and then the games of each, and estimate the mean over all games. The IQM sets
the best and the worst quarter of the seeds aside, so one weak seed moves the mean and the book's
interval, not the IQM.

rliable draws its resamples from NumPy's global generator (whatever ``random_state`` it is given),
so every function here seeds it (:data:`BOOT_SEED`) for each controller's (or pair's) call and
restores it afterwards: a controller's scores give the same interval whichever other controllers
share its table.
"""

from __future__ import annotations

import contextlib
from typing import Mapping, NamedTuple, Sequence

import numpy as np
import pandas as pd

from ..config import check_int

__all__ = ["versions", "with_runs", "trimmed_per_side", "REPS", "BOOT_SEED", "LEVEL", "SCORES", "run_scores", "iqm_table", "performance_profiles",
           "improvement_table",
           "field_statistics", "FieldStatistics"]

REPS = 2_000
"""Bootstrap resamples of every interval: rliable's default for a performance profile (for an IQM its
default is 50,000; each resample is a call of Python code, and 2,000 keep a chapter's statistics
to seconds)."""
BOOT_SEED = 0
"""The seed of NumPy's global generator during each bootstrap."""
LEVEL = 0.95
"""Confidence level of every interval."""
SCORES = {"returns": "mean return", "successes": "success rate"}
"""The per-game results a run's score is the mean of, and the score's name."""


@contextlib.contextmanager
def _seeded_global_rng(seed: int = BOOT_SEED):
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def versions() -> str:
    """The versions of rliable and of the bootstrap library under it, as installed (the lock's)."""
    from importlib.metadata import version

    return f"rliable {version('rliable')}, arch {version('arch')}"


def with_runs(raw: Mapping, names: Sequence[str]) -> tuple[list[str], dict[str, str]]:
    """The controllers of ``names`` that have two or more training seeds in ``raw`` (the runs
    rliable's statistics are over), and for the others why they are left out."""
    kept, left_out = [], {}
    for name in names:
        n = sum(1 for (m, _) in raw if m == name)
        if n >= 2:
            kept.append(name)
        else:
            left_out[name] = f"{n} training seed{'s' if n != 1 else ''} in this profile"
    return kept, left_out


def trimmed_per_side(runs: int) -> int:
    """Runs the IQM of ``runs`` runs sets aside at each end (scipy's ``trim_mean`` at a quarter):
    none below four runs, where the IQM is the mean."""
    return int(0.25 * check_int("runs", runs))


def run_scores(raw: Mapping, names: Sequence[str], key: str = "returns") -> dict[str, np.ndarray]:
    """Each controller's runs as rliable takes them: a (training seeds x 1) matrix whose entries
    are the seeds' means of the per-game ``key`` (``"returns"`` or ``"successes"``), from results
    keyed ``(controller, training seed)`` (as :func:`dkrc_lib.comparison.evaluate_controllers`
    returns them). A controller must have at least two training seeds."""
    if key not in SCORES:
        raise ValueError(f"unknown score {key!r}; choose from {', '.join(SCORES)}")
    out = {}
    for name in names:
        seeds = sorted(s for (n, s) in raw if n == name)
        if len(seeds) < 2:
            raise ValueError(f"{name!r} has {len(seeds)} training seed(s) in these results; "
                             "rliable's statistics are over two or more")
        out[name] = np.array([[float(np.mean(raw[(name, s)][key]))] for s in seeds])
    return out


def _iqm(scores: np.ndarray) -> np.ndarray:
    from rliable import metrics

    return np.array([metrics.aggregate_iqm(scores)])


def iqm_table(scores: Mapping[str, np.ndarray], reps: int = REPS) -> pd.DataFrame:
    """One row per controller: its runs, the IQM of their scores and its stratified bootstrap
    interval (:data:`LEVEL`), and the plain mean beside it."""
    from rliable import library as rly

    reps = check_int("reps", reps, minimum=100)
    rows = []
    for name, s in scores.items():  # one seeded call each: a controller's interval is its own
        with _seeded_global_rng():
            point, interval = rly.get_interval_estimates({name: s}, _iqm, reps=reps,
                                                         confidence_interval_size=LEVEL)
        rows.append({"controller": name, "runs (training seeds)": len(s), "IQM": float(point[name][0]),
                     "IQM low": float(interval[name][0, 0]), "IQM high": float(interval[name][1, 0]),
                     "mean": float(np.mean(s))})
    columns = ["controller", "runs (training seeds)", "IQM", "IQM low", "IQM high", "mean"]
    return pd.DataFrame(rows, columns=columns).set_index("controller")


def performance_profiles(scores: Mapping[str, np.ndarray], taus: Sequence[float],
                         reps: int = REPS) -> dict[str, pd.DataFrame]:
    """Each controller's performance profile: for each threshold tau, the share of its runs whose
    score exceeds tau, with its stratified bootstrap interval (columns ``share``, ``low``,
    ``high``, indexed by tau)."""
    from rliable import library as rly

    taus = np.asarray(taus, dtype=float)
    if taus.ndim != 1 or len(taus) < 2 or not np.all(np.diff(taus) > 0):
        raise ValueError("taus must be an increasing list of two or more thresholds")
    reps = check_int("reps", reps, minimum=100)
    out = {}
    for name, s in scores.items():  # one seeded call each: a controller's band is its own
        with _seeded_global_rng():
            profiles, cis = rly.create_performance_profile({name: s}, taus, reps=reps,
                                                           confidence_interval_size=LEVEL)
        out[name] = pd.DataFrame({"share": profiles[name], "low": cis[name][0], "high": cis[name][1]},
                                 index=pd.Index(taus, name="tau"))
    return out


def improvement_table(scores: Mapping[str, np.ndarray], pairs: Sequence[tuple[str, str]],
                      reps: int = REPS) -> pd.DataFrame:
    """For each ``(x, y)`` of ``pairs``: the probability that a run of ``x`` scores above a run of
    ``y`` (ties count one half) and its bootstrap interval (each side's runs resampled on their
    own). Above 0.5: ``x`` tends to do better; an interval that holds 0.5 does not tell them apart."""
    from rliable import library as rly
    from rliable import metrics

    missing = sorted({m for pair in pairs for m in pair} - set(scores))
    if missing:
        raise ValueError(f"no scores of {missing}; the scores hold {sorted(scores)}")
    reps = check_int("reps", reps, minimum=100)
    rows = []
    for x, y in pairs:
        with _seeded_global_rng():
            point, interval = rly.get_interval_estimates({"p": (scores[x], scores[y])},
                                                         metrics.probability_of_improvement, reps=reps,
                                                         confidence_interval_size=LEVEL)
        rows.append({"x": x, "y": y, "runs of x": len(scores[x]), "runs of y": len(scores[y]),
                     "P(x > y)": float(point["p"]), "low": float(np.ravel(interval["p"])[0]),
                     "high": float(np.ravel(interval["p"])[1])})
    return pd.DataFrame(rows).set_index(["x", "y"])


class FieldStatistics(NamedTuple):
    """What a chapter shows of the field's statistics (:func:`field_statistics`)."""

    names: list[str]
    """The controllers summarised: those with two or more training seeds."""
    left_out: dict[str, str]
    """The others, and why each is left out."""
    iqm: pd.DataFrame
    improvement: pd.DataFrame


def field_statistics(raw: Mapping, names: Sequence[str], pairs: Sequence[tuple[str, str]] = (),
                     reps: int = REPS) -> FieldStatistics:
    """What a chapter shows, for both scores of :data:`SCORES` (from results keyed
    ``(controller, training seed)``), of the controllers of ``names`` that have two or more
    training seeds (:func:`with_runs`): each one's IQM with its interval, and for each ``(x, y)``
    of ``pairs`` whose two controllers both have them, the probability that ``x`` improves on
    ``y``, with its interval."""
    kept, left_out = with_runs(raw, names)
    if not kept:
        raise ValueError("no controller to summarise (each needs two or more training seeds: with_runs)")
    pairs = [p for p in pairs if set(p) <= set(kept)]
    iqm, improvement = [], []
    for key, score in SCORES.items():
        scores = run_scores(raw, kept, key)
        t = iqm_table(scores, reps)
        fmt = "{:.0%}" if key == "successes" else "{:.1f}"
        iqm.append(pd.DataFrame({f"IQM ({score})": t["IQM"],
                                 f"IQM 95% interval ({score})": [f"[{fmt.format(lo)}, {fmt.format(hi)}]"
                                                                for lo, hi in zip(t["IQM low"], t["IQM high"])],
                                 f"mean ({score})": t["mean"]}))
        if pairs:
            pi = improvement_table(scores, pairs, reps)
            improvement.append(pd.DataFrame({f"P(x > y), {score}": pi["P(x > y)"],
                                             f"95% interval ({score})": [f"[{lo:.2f}, {hi:.2f}]" for lo, hi
                                                                         in zip(pi["low"], pi["high"])]}))
    table = pd.concat(iqm, axis=1)
    table.insert(0, "training seeds", t["runs (training seeds)"])
    return FieldStatistics(kept, left_out, table, pd.concat(improvement, axis=1) if improvement else pd.DataFrame())
