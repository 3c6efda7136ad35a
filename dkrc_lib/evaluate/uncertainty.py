"""Uncertainty over training seeds and games, and verdicts that say "inconclusive".

A learned controller's result varies with its training seed (and, at a fixed seed, between
machines: floating-point paths differ between CPUs and training amplifies them) and with the
games it is evaluated on. A verdict that compares a learned controller with a threshold, or two
controllers with each other, therefore rests here on an interval of its statistic:

* :func:`mean_interval`: a two-stage (hierarchical) bootstrap of a mean over seeds and games --
  the training seeds are resampled with replacement, then the games of each drawn seed; the
  statistic is the mean over all drawn games. The returns or the success flags (0/1) of each
  seed's games go in.
* :func:`difference_interval`: the same for the difference of two controllers' means, each
  resampled on its own (their training seeds are independent).
* :func:`share_interval`: the Wilson score interval of a share of seeds (e.g. "seeds that solve
  all five paper starts"), which, unlike a bootstrap, is not degenerate for a handful of seeds.

:func:`compare` turns an interval and a threshold into ``"holds"``, ``"fails"`` or
``"inconclusive"`` (the interval straddles the threshold), and :func:`verdict` maps that onto
the ledger's verdicts. An inconclusive outcome keeps the interval and the threshold it straddles
(:class:`Outcome`), and :func:`seeds_to_decide` says how many training seeds the interval would
need, at the spread it measured, to lie on one side. With five seeds the bootstrap's percentile
interval is on the narrow side (it cannot see a seed worse than the five drawn), so "holds" and
"fails" are the evidence of these seeds, not a guarantee.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..config import check_int

__all__ = ["Interval", "Outcome", "mean_interval", "difference_interval", "share_interval", "compare", "verdict",
           "within", "seeds_of", "seeds_to_decide", "N_BOOT", "LEVEL"]

N_BOOT = 4000
"""Bootstrap resamples."""
LEVEL = 0.95
"""Confidence level of every interval."""
_OUTCOMES = ("holds", "fails", "inconclusive")


@dataclass(frozen=True)
class Interval:
    """A statistic, its ``level`` confidence interval [low, high], and what it was computed from."""

    estimate: float
    low: float
    high: float
    seeds: int | tuple[int, int]
    """Training seeds it was computed from (a difference: those of each side)."""
    games: int
    """Games per seed (0: not the same for every seed; 1: one value per seed, e.g. a per-seed
    ratio, and then the bootstrap is one over the seeds alone)."""
    method: str
    level: float = LEVEL

    def text(self, fmt: str = "{:.2f}") -> str:
        """``estimate [low, high]`` in ``fmt``, e.g. ``0.93 [0.80, 1.00]``."""
        return f"{fmt.format(self.estimate)} [{fmt.format(self.low)}, {fmt.format(self.high)}]"

    def describe(self, what: str, fmt: str = "{:.2f}") -> str:
        """One line for the report: what, the interval, and over what it was computed."""
        seeds = " and ".join(map(str, self.seeds)) if isinstance(self.seeds, tuple) else str(self.seeds)
        many = self.seeds != 1
        over = f"{seeds} seed{'s' * many}" + (f" x {self.games} games" if self.games > 1 else "")
        return f"{what}: {self.text(fmt)} ({self.level:.0%} {self.method}, {over})"


def _per_seed(values: Sequence, name: str) -> list[np.ndarray]:
    arrays = [np.asarray(v, dtype=float).ravel() for v in values]
    if not arrays or any(a.size == 0 for a in arrays):
        raise ValueError(f"{name} needs at least one seed with at least one game")
    if any(not np.all(np.isfinite(a)) for a in arrays):
        raise ValueError(f"{name} has a value that is not finite")
    return arrays


def _bootstrap_means(arrays: list[np.ndarray], rng: np.random.Generator, n_boot: int) -> np.ndarray:
    """``n_boot`` two-stage bootstrap means: seeds with replacement, then games within each."""
    n_seeds = len(arrays)
    sizes = np.array([a.size for a in arrays])
    picks = rng.integers(0, n_seeds, size=(n_boot, n_seeds))
    sums = np.zeros(n_boot)
    counts = sizes[picks].sum(axis=1)
    for s, a in enumerate(arrays):
        # every time seed s is drawn, its games are drawn again with replacement
        draws = (picks == s).sum(axis=1)
        total = int(draws.sum())
        if total == 0:
            continue
        games = a[rng.integers(0, a.size, size=(total, a.size))].sum(axis=1)
        owner = np.repeat(np.arange(n_boot), draws)
        np.add.at(sums, owner, games)
    return sums / counts


def _interval(estimate: float, boots: np.ndarray, level: float, seeds, games: int, method: str) -> Interval:
    tail = (1 - level) / 2
    low, high = np.quantile(boots, [tail, 1 - tail])
    return Interval(float(estimate), float(low), float(high), seeds, games, method, level)


def mean_interval(per_seed: Sequence, n_boot: int = N_BOOT, level: float = LEVEL, rng_seed: int = 0) -> Interval:
    """The mean over all games of all seeds, with its two-stage bootstrap interval.

    ``per_seed`` holds one array per training seed (its games' returns, or 0/1 successes).
    A controller that does not learn has one "seed". Deterministic for a given ``rng_seed``.
    """
    arrays = _per_seed(per_seed, "mean_interval")
    n_boot = check_int("n_boot", n_boot)
    rng = np.random.default_rng([rng_seed, 0xB007])
    pooled = np.concatenate(arrays)
    boots = _bootstrap_means(arrays, rng, n_boot)
    games = arrays[0].size if len({a.size for a in arrays}) == 1 else 0
    return _interval(pooled.mean(), boots, level, len(arrays), games, "bootstrap")


def difference_interval(a_per_seed: Sequence, b_per_seed: Sequence, n_boot: int = N_BOOT, level: float = LEVEL,
                        rng_seed: int = 0) -> Interval:
    """mean(a) - mean(b) over seeds and games, each side resampled on its own (two-stage)."""
    a = _per_seed(a_per_seed, "difference_interval (a)")
    b = _per_seed(b_per_seed, "difference_interval (b)")
    n_boot = check_int("n_boot", n_boot)
    rng = np.random.default_rng([rng_seed, 0xD1FF])
    boots = _bootstrap_means(a, rng, n_boot) - _bootstrap_means(b, rng, n_boot)
    estimate = np.concatenate(a).mean() - np.concatenate(b).mean()
    games = a[0].size if len({x.size for x in a + b}) == 1 else 0
    return _interval(estimate, boots, level, (len(a), len(b)), games, "bootstrap of the difference")


def share_interval(flags: Sequence[bool], level: float = LEVEL) -> Interval:
    """The share of seeds for which ``flags`` is true, with its Wilson score interval."""
    from statistics import NormalDist

    flags = np.asarray(flags, dtype=bool).ravel()
    n = flags.size
    if n == 0:
        raise ValueError("share_interval needs at least one seed")
    k = int(flags.sum())
    z = NormalDist().inv_cdf(1 - (1 - level) / 2)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return Interval(p, max(0.0, centre - half), min(1.0, centre + half), n, 0, "Wilson", level)


class Outcome(str):
    """A part's outcome (``"holds"``, ``"fails"``, ``"inconclusive"``: it compares and prints as
    that string) with the ``interval`` it was decided on and, when inconclusive, the
    ``threshold`` the interval straddles."""

    interval: Interval | None
    threshold: float | None

    def __new__(cls, outcome: str, interval: Interval | None = None, threshold: float | None = None):
        if outcome not in _OUTCOMES:
            raise ValueError(f"an outcome must be one of {_OUTCOMES}, got {outcome!r}")
        self = super().__new__(cls, outcome)
        self.interval, self.threshold = interval, threshold
        return self


def compare(interval: Interval, threshold: float, higher: bool = True) -> Outcome:
    """``"holds"`` if the whole interval is on the good side of ``threshold`` (above it when
    ``higher``, else below), ``"fails"`` if it is wholly on the other side, ``"inconclusive"``
    if it straddles it (an :class:`Outcome` that keeps the interval and the threshold)."""
    low, high, t = interval.low, interval.high, threshold
    if not higher:
        low, high, t = -high, -low, -t
    if low > t:
        return Outcome("holds", interval)
    if high < t:
        return Outcome("fails", interval)
    return Outcome("inconclusive", interval, float(threshold))


def seeds_of(interval: Interval) -> int:
    """The training seeds an interval was computed from (a difference's: its larger side's)."""
    return max(interval.seeds) if isinstance(interval.seeds, tuple) else interval.seeds


def seeds_to_decide(interval: Interval, threshold: float) -> int | None:
    """How many training seeds an interval that straddles ``threshold`` would need for it to lie
    on one side, at the spread it measured: its width on the threshold's side shrinks as one over
    the square root of the seeds (the games per seed kept), so ``n * (width / gap)^2`` seeds,
    where ``gap`` is the distance of the estimate from the threshold. For a difference of two
    controllers it is the seeds of each side, both scaled alike (the larger side's count). None
    when the estimate is on the threshold: no number of seeds decides it at this estimate.

    Raises
    ------
    ValueError
        If the interval does not straddle the threshold (it is decided already).
    """
    if not interval.low <= threshold <= interval.high:
        raise ValueError(f"the interval {interval.text()} does not straddle {threshold}: it is decided")
    gap = abs(interval.estimate - threshold)
    if gap == 0:
        return None
    width = interval.estimate - interval.low if threshold < interval.estimate else interval.high - interval.estimate
    return int(np.ceil(seeds_of(interval) * (width / gap) ** 2 - 1e-9))  # a whole count is not rounded up by float error


def _checked(outcomes, allow_empty: bool = False) -> tuple[str, ...]:
    outcomes = tuple(outcomes)
    for o in outcomes:
        if o not in _OUTCOMES:
            raise ValueError(f"an outcome must be one of {_OUTCOMES}, got {o!r}")
    if not outcomes and not allow_empty:
        raise ValueError("need at least one outcome")
    return outcomes


def within(interval: Interval, low: float, high: float) -> Outcome:
    """Two-sided: ``"holds"`` if the whole interval lies in [low, high], ``"fails"`` if it lies
    wholly outside it, ``"inconclusive"`` if it straddles an end (the end nearer its estimate
    when it straddles both)."""
    if not low <= high:
        raise ValueError(f"within needs low <= high, got [{low}, {high}]")
    if low <= interval.low and interval.high <= high:
        return Outcome("holds", interval)
    if interval.high < low or interval.low > high:
        return Outcome("fails", interval)
    ends = [e for e in (low, high) if interval.low <= e <= interval.high]
    end = min(ends, key=lambda e: abs(interval.estimate - e))
    return Outcome("inconclusive", interval, float(end))


def verdict(*outcomes: str) -> str:
    """The ledger's verdict from the outcomes of the parts of one claim (:func:`compare`).

    *reproduced* if every part holds; *inconclusive* if none fails and one is inconclusive;
    *partly* if one part fails and another holds (part of the claim holds); *not reproduced* if
    every part fails; *inconclusive* if one fails, none holds and one is inconclusive (the claim
    may be partly or not at all reproduced).
    """
    outcomes = _checked(outcomes)
    if all(o == "holds" for o in outcomes):
        return "reproduced"
    if "fails" not in outcomes:
        return "inconclusive"
    if "holds" in outcomes:
        return "partly"
    return "inconclusive" if "inconclusive" in outcomes else "not reproduced"
