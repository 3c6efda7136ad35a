"""The field's statistics (rliable) over training seeds: what each one computes, on scores whose
answer is known, and that the same scores give the same intervals."""

import numpy as np
import pytest

from dkrc_lib.evaluate import rliable_stats


def _raw(per_seed: dict) -> dict:
    """Results keyed (controller, seed) whose returns have the given per-seed means."""
    return {(name, s): {"returns": np.full(4, m), "successes": np.array([m > 0] * 4)}
            for name, means in per_seed.items() for s, m in enumerate(means)}


def test_a_run_is_a_training_seed_scored_by_its_mean_over_games():
    raw = {("a", 0): {"returns": np.array([-1.0, -3.0]), "successes": np.array([True, False])},
           ("a", 1): {"returns": np.array([-5.0, -5.0]), "successes": np.array([True, True])}}
    np.testing.assert_array_equal(rliable_stats.run_scores(raw, ["a"])["a"], [[-2.0], [-5.0]])
    np.testing.assert_array_equal(rliable_stats.run_scores(raw, ["a"], "successes")["a"], [[0.5], [1.0]])
    with pytest.raises(ValueError, match="unknown score 'cost'"):
        rliable_stats.run_scores(raw, ["a"], "cost")
    with pytest.raises(ValueError, match="'b' has 0 training seed"):
        rliable_stats.run_scores(raw, ["a", "b"])


def test_the_iqm_sets_the_outer_quarters_of_the_seeds_aside_and_one_weak_seed_moves_the_mean_only():
    scores = rliable_stats.run_scores(_raw({"steady": [1, 2, 3, 4, 5, 6, 7, 8],
                                            "one weak seed": [0.9] * 7 + [-10.0]}), ["steady", "one weak seed"])
    table = rliable_stats.iqm_table(scores, reps=500)
    assert table.loc["steady", "IQM"] == pytest.approx(4.5)  # the mean of 3, 4, 5, 6
    assert table.loc["one weak seed", "IQM"] == pytest.approx(0.9)
    assert table.loc["one weak seed", "mean"] == pytest.approx((0.9 * 7 - 10) / 8)
    assert table.loc["steady", "runs (training seeds)"] == 8
    for name, row in table.iterrows():
        assert row["IQM low"] <= row["IQM"] <= row["IQM high"], name
    assert table.loc["steady", "IQM low"] < 4.5 < table.loc["steady", "IQM high"]  # the seeds spread


def test_the_same_scores_give_the_same_intervals_and_numpys_generator_is_left_as_it_was():
    scores = rliable_stats.run_scores(_raw({"a": [3, 1, 4, 1, 5, 9], "b": [2, 7, 1, 8]}), ["a", "b"])
    np.random.seed(123)
    expected_next = np.random.random()
    np.random.seed(123)
    first = rliable_stats.iqm_table(scores, reps=300)
    assert np.random.random() == expected_next
    assert first.equals(rliable_stats.iqm_table(scores, reps=300))
    pi = rliable_stats.improvement_table(scores, [("a", "b")], reps=300)
    assert pi.equals(rliable_stats.improvement_table(scores, [("a", "b")], reps=300))
    # a controller's interval and profile band are its own, whichever controllers share the table
    alone = rliable_stats.iqm_table({"b": scores["b"]}, reps=300)
    assert alone.loc["b"].equals(first.loc["b"])
    taus = [0.0, 2.0, 5.0]
    both = rliable_stats.performance_profiles(scores, taus, reps=200)
    assert both["b"].equals(rliable_stats.performance_profiles({"b": scores["b"]}, taus, reps=200)["b"])
    with pytest.raises(ValueError, match="no controller to summarise"):
        rliable_stats.field_statistics({}, [])


def test_a_performance_profile_is_the_share_of_runs_above_each_threshold():
    scores = rliable_stats.run_scores(_raw({"a": [0.1, 0.5, 0.5, 0.9]}), ["a"])
    profile = rliable_stats.performance_profiles(scores, [0.0, 0.3, 0.7, 1.0], reps=200)["a"]
    np.testing.assert_allclose(profile["share"], [1.0, 0.75, 0.25, 0.0])
    assert (profile["low"] <= profile["share"]).all() and (profile["share"] <= profile["high"]).all()
    with pytest.raises(ValueError, match="increasing"):
        rliable_stats.performance_profiles(scores, [0.5, 0.1])


def test_the_probability_of_improvement_is_one_when_every_run_is_better_and_a_half_for_equals():
    scores = rliable_stats.run_scores(_raw({"good": [5, 6, 7], "bad": [1, 2, 3], "twin": [1, 2, 3],
                                            "mixed": [0, 2.5, 10]}), ["good", "bad", "twin", "mixed"])
    pi = rliable_stats.improvement_table(scores, [("good", "bad"), ("bad", "good"), ("bad", "twin"),
                                                  ("mixed", "bad"), ("bad", "mixed")], reps=200)
    assert pi.loc[("good", "bad"), "P(x > y)"] == 1.0 and pi.loc[("bad", "good"), "P(x > y)"] == 0.0
    assert pi.loc[("bad", "twin"), "P(x > y)"] == 0.5
    assert pi.loc[("mixed", "bad"), "P(x > y)"] == pytest.approx(5 / 9)  # 0 beats none, 2.5 two, 10 three
    assert pi.loc[("mixed", "bad"), "P(x > y)"] + pi.loc[("bad", "mixed"), "P(x > y)"] == pytest.approx(1)
    with pytest.raises(ValueError, match="no scores of \\['nope'\\]"):
        rliable_stats.improvement_table(scores, [("good", "nope")])


def test_controllers_with_one_seed_are_left_out_with_the_reason_and_few_seeds_trim_none():
    raw = _raw({"a": [1, 2], "b": [3]})
    assert rliable_stats.with_runs(raw, ["a", "b", "c"]) == (
        ["a"], {"b": "1 training seed in this profile", "c": "0 training seeds in this profile"})
    assert [rliable_stats.trimmed_per_side(n) for n in (2, 3, 4, 10)] == [0, 0, 1, 2]
    _, _, table, improvement = rliable_stats.field_statistics(_raw({"a": [1, 2, 4], "b": [0, 1], "c": [5]}),
                                                              ["a", "b", "c"], [("a", "b"), ("a", "c")], reps=200)
    assert table.loc["a", "IQM (mean return)"] == pytest.approx(7 / 3)  # three runs: the IQM is the mean
    assert table.loc["a", "training seeds"] == 3 and list(improvement.index) == [("a", "b")]
