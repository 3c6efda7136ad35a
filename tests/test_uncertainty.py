"""Intervals over training seeds and games, and verdicts that can be inconclusive."""

import numpy as np
import pytest

from dkrc_lib.evaluate import uncertainty as U


def test_the_bootstrap_mean_is_the_pooled_mean_and_its_interval_contains_it():
    rng = np.random.default_rng(0)
    per_seed = [rng.normal(m, 1.0, 100) for m in (0.0, 0.5, 1.0, 1.5, 2.0)]
    iv = U.mean_interval(per_seed)
    assert iv.estimate == pytest.approx(np.concatenate(per_seed).mean())
    assert iv.low < iv.estimate < iv.high
    assert (iv.seeds, iv.games) == (5, 100)
    assert U.mean_interval(per_seed) == iv  # deterministic


def test_seed_to_seed_spread_widens_the_interval_beyond_the_games_alone():
    rng = np.random.default_rng(1)
    same = [rng.normal(1.0, 1.0, 100) for _ in range(5)]
    spread = [rng.normal(m, 1.0, 100) for m in (-2.0, -1.0, 1.0, 3.0, 4.0)]
    width = lambda iv: iv.high - iv.low  # noqa: E731
    assert width(U.mean_interval(spread)) > 3 * width(U.mean_interval(same))


def test_a_seed_that_fails_makes_a_success_threshold_inconclusive():
    # four seeds succeed always, one in 64% of its games: the pooled rate is 93%
    flags = [np.ones(100)] * 4 + [np.r_[np.ones(64), np.zeros(36)]]
    iv = U.mean_interval(flags)
    assert iv.estimate == pytest.approx(0.928)
    assert U.compare(iv, 0.90) == "inconclusive"
    assert U.compare(U.mean_interval([np.ones(100)] * 5), 0.90) == "holds"
    assert U.compare(U.mean_interval([np.zeros(100)] * 5), 0.90) == "fails"


def test_the_difference_interval_separates_clearly_different_controllers():
    a = [np.full(50, 0.99)] * 5
    b = [np.full(50, 0.01)] * 5
    iv = U.difference_interval(a, b)
    assert iv.estimate == pytest.approx(0.98) and iv.low == pytest.approx(0.98)
    assert U.compare(iv, 0.1) == "holds" and U.compare(iv, 0.1, higher=False) == "fails"
    uneven = U.difference_interval([np.ones(50)] * 10, [np.zeros(50)] * 5)
    assert uneven.seeds == (10, 5) and "(95% bootstrap of the difference, 10 and 5 seeds x 50 games)" in \
        uneven.describe("lead")


def test_the_wilson_interval_of_a_share_of_seeds():
    iv = U.share_interval([True, True, True, True, False])
    assert iv.estimate == 0.8
    assert iv.low == pytest.approx(0.376, abs=1e-3) and iv.high == pytest.approx(0.964, abs=1e-3)
    assert U.share_interval([True] * 5).high == 1.0
    assert "(95% Wilson, 5 seeds)" in iv.describe("seeds solving all starts")


def test_verdicts_from_outcomes_of_the_parts():
    assert U.verdict("holds", "holds") == "reproduced"
    assert U.verdict("holds", "inconclusive") == "inconclusive"
    assert U.verdict("fails", "holds") == "partly"  # part of the claim holds
    assert U.verdict("fails", "inconclusive") == "inconclusive"  # partly, or not at all
    assert U.verdict("fails", "fails") == "not reproduced"
    assert U.verdict("fails", "holds", "inconclusive") == "partly"
    with pytest.raises(ValueError, match="outcome must be one of"):
        U.verdict("maybe")
    with pytest.raises(ValueError, match="at least one outcome"):
        U.verdict()


def test_a_two_sided_comparison():
    iv = U.Interval(0.2, 0.15, 0.25, 10, 1, "bootstrap")
    assert U.within(iv, 0.1, 0.3) == "holds"
    assert U.within(iv, 0.3, 0.5) == "fails" and U.within(iv, 0.0, 0.1) == "fails"
    assert U.within(iv, 0.2, 0.5) == "inconclusive"
    with pytest.raises(ValueError, match="low <= high"):
        U.within(iv, 0.5, 0.1)


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="at least one seed"):
        U.mean_interval([])
    with pytest.raises(ValueError, match="at least one game"):
        U.mean_interval([np.ones(3), []])
    with pytest.raises(ValueError, match="not finite"):
        U.mean_interval([np.array([1.0, np.nan])])
    with pytest.raises(ValueError, match="n_boot"):
        U.mean_interval([np.ones(3)], n_boot=0)
    with pytest.raises(ValueError, match="at least one seed"):
        U.share_interval([])


def test_the_description_names_the_method_and_the_counts():
    iv = U.mean_interval([np.ones(4)])
    assert iv.describe("rate", "{:.0%}") == "rate: 100% [100%, 100%] (95% bootstrap, 1 seed x 4 games)"
    per_seed_scalar = U.mean_interval([[0.5], [0.7], [0.6]])  # one value per seed: no "x 1 game"
    assert per_seed_scalar.describe("ratio").endswith("(95% bootstrap, 3 seeds)")
    uneven = U.mean_interval([np.ones(2), np.zeros(3)])
    assert uneven.games == 0 and uneven.describe("r").endswith("(95% bootstrap, 2 seeds)")


def test_verdict_refuses_an_unknown_or_no_outcome():
    with pytest.raises(ValueError, match="an outcome must be one of"):
        U.verdict("holds", "maybe")
    with pytest.raises(ValueError, match="at least one outcome"):
        U.verdict()


def test_an_inconclusive_outcome_keeps_its_interval_and_the_threshold_it_straddles():
    iv = U.Interval(0.85, 0.70, 0.95, 10, 50, "bootstrap")
    out = U.compare(iv, 0.8)
    assert out == "inconclusive" and isinstance(out, str)
    assert (out.interval, out.threshold) == (iv, 0.8)
    assert U.compare(iv, 0.5).threshold is None  # decided: nothing straddled
    # two-sided: the end nearer the estimate
    assert U.within(U.Interval(1.0, 0.5, 2.5, 5, 1, "bootstrap"), 0.8, 2.0).threshold == 0.8
    with pytest.raises(ValueError, match="outcome"):
        U.Outcome("maybe")


def test_the_seeds_to_decide_scale_the_width_on_the_thresholds_side():
    iv = U.Interval(0.85, 0.70, 0.95, 10, 50, "bootstrap")
    assert U.seeds_to_decide(iv, 0.8) == 90  # 10 * (0.15 / 0.05)^2
    assert U.seeds_to_decide(iv, 0.9) == 40  # 10 * (0.10 / 0.05)^2, the upper side
    assert U.seeds_to_decide(U.Interval(0.8, 0.7, 0.9, (5, 10), 50, "bootstrap of the difference"), 0.75) == 40
    assert U.seeds_to_decide(iv, 0.85) is None  # the estimate on the threshold: no number
    with pytest.raises(ValueError, match="decided"):
        U.seeds_to_decide(iv, 0.5)


def test_the_seeds_to_decide_do_decide_at_the_same_spread():
    # ten seeds with a spread of success rates; the same seeds repeated keep the spread
    rng = np.random.default_rng(3)
    rates = [0.6, 0.75, 0.8, 0.85, 0.9, 0.9, 0.95, 0.95, 1.0, 1.0]
    flags = [(rng.random(50) < r).astype(float) for r in rates]
    iv = U.mean_interval(flags)
    threshold = iv.estimate - 0.6 * (iv.estimate - iv.low)
    needed = U.seeds_to_decide(iv, threshold)
    assert 10 < needed < 100
    more = U.mean_interval(flags * int(np.ceil(2 * needed / 10)))
    fewer = U.mean_interval(flags * max(1, int(needed / 10 / 3)))
    assert U.compare(more, threshold) == "holds"
    assert U.compare(fewer, threshold) == "inconclusive"
