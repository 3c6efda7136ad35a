"""Every controller on the same games, and the evaluation cache (dkrc_lib.comparison)."""

import hashlib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from dkrc_lib import comparison, registry
from dkrc_lib.evaluate import metrics, uncertainty


@pytest.fixture
def evaluations(monkeypatch, data_dir):
    """Count the evaluations actually played (the rest come from the cache)."""
    played = []
    real = comparison.evaluate

    def counting(controller, episodes, seed, *args, **kwargs):
        played.append((controller.name, episodes, seed))
        return real(controller, episodes, seed, *args, **kwargs)

    monkeypatch.setattr(comparison, "evaluate", counting)
    return played


def _cache_file(data_dir, name="el-lqr", episodes=2, starts=comparison.EVAL_SEED):
    return data_dir / "results" / "quick" / "evaluations" / f"{name}-seed0-{episodes}games-starts{starts}.json"


def test_a_second_evaluation_reuses_the_stored_result(evaluations, data_dir):
    frame, raw = comparison.evaluate_controllers(["el-lqr"], "quick", episodes=2)
    assert evaluations == [("el-lqr", 2, comparison.EVAL_SEED)]
    assert _cache_file(data_dir).exists()
    frame2, raw2 = comparison.evaluate_controllers(["el-lqr"], "quick", episodes=2)
    assert len(evaluations) == 1  # nothing played again
    np.testing.assert_array_equal(raw2[("el-lqr", 0)]["returns"], raw[("el-lqr", 0)]["returns"])
    pd.testing.assert_frame_equal(frame2, frame)
    # a chapter that reuses a stored result notes it among what it read (its build log counts it)
    from dkrc_lib import reads

    with reads.collect_reads(data_dir) as found:
        comparison.evaluate_controllers(["el-lqr"], "quick", episodes=2)
    assert found == [str(_cache_file(data_dir).relative_to(data_dir))]
    # other games are another evaluation
    comparison.evaluate_controllers(["el-lqr"], "quick", episodes=1)
    comparison.evaluate_controllers(["el-lqr"], "quick", episodes=1, eval_seed=7)
    assert [e[1:] for e in evaluations[1:]] == [(1, comparison.EVAL_SEED), (1, 7)]


def test_changed_artifacts_force_a_new_evaluation(evaluations, data_dir, tmp_path, monkeypatch):
    artifact = tmp_path / "model.safetensors"
    artifact.write_bytes(b"weights v1")
    monkeypatch.setattr(registry, "controller_artifacts", lambda name, profile, seed: [artifact])
    comparison.evaluate_controllers(["el-lqr"], "quick", episodes=2)
    comparison.evaluate_controllers(["el-lqr"], "quick", episodes=2)
    assert len(evaluations) == 1
    artifact.write_bytes(b"weights v2")
    comparison.evaluate_controllers(["el-lqr"], "quick", episodes=2)
    assert len(evaluations) == 2
    comparison.evaluate_controllers(["el-lqr"], "quick", episodes=2)
    assert len(evaluations) == 2  # and the new result is stored in turn


def test_changed_code_forces_a_new_evaluation(evaluations, data_dir, monkeypatch):
    comparison.evaluate_controllers(["el-lqr"], "quick", episodes=2)
    monkeypatch.setattr(comparison, "code_key", lambda name: "0123456789abcdef")
    comparison.evaluate_controllers(["el-lqr"], "quick", episodes=2)
    assert len(evaluations) == 2


def test_a_corrupt_cache_file_is_evaluated_again(evaluations, data_dir):
    comparison.evaluate_controllers(["el-lqr"], "quick", episodes=2)
    _cache_file(data_dir).write_text("{not json")
    frame, _ = comparison.evaluate_controllers(["el-lqr"], "quick", episodes=2)
    assert len(evaluations) == 2 and np.isfinite(frame["mean return"].iloc[0])


def test_without_the_cache_nothing_is_stored_or_reused(evaluations, data_dir):
    comparison.evaluate_controllers(["el-lqr"], "quick", episodes=2, cache=False)
    comparison.evaluate_controllers(["el-lqr"], "quick", episodes=2, cache=False)
    assert len(evaluations) == 2 and not _cache_file(data_dir).exists()


def test_learned_controllers_are_evaluated_per_training_seed(evaluations, tiny_profile):
    frame, raw = comparison.evaluate_controllers(["el-lqr", "dkrc-local-mpc"], "tiny", seeds=[0, 1], episodes=1)
    assert list(zip(frame["controller"], frame["train seed"])) == [("el-lqr", 0), ("dkrc-local-mpc", 0), ("dkrc-local-mpc", 1)]
    assert set(raw) == {("el-lqr", 0), ("dkrc-local-mpc", 0), ("dkrc-local-mpc", 1)}
    assert frame.set_index("controller").loc["el-lqr", "train samples"] == 0
    with pytest.raises(ValueError, match=r"unknown controllers: \['nope'\]"):
        comparison.evaluate_controllers(["el-lqr", "nope"], "tiny", episodes=1)


def test_cache_key_is_the_code_and_the_artifacts_bytes(data_dir):
    assert comparison.cache_key("el-lqr", "quick", 0) == {"code": comparison.code_key("el-lqr"),
                                                         "artifacts": hashlib.sha256(b"").hexdigest()[:16]}
    # the code key covers the controller's run-time code and the games', with what they import
    from dkrc_lib import codekeys

    modules = codekeys.library().closure(["dkrc_lib.control.policies", "dkrc_lib.evaluate.rollouts"])
    assert comparison.code_key("el-lqr") == codekeys.library().key(modules)
    assert "dkrc_lib.control.mpc" in modules and "dkrc_lib.learn.ddpg" not in modules
    assert "dkrc_lib.control.mpc" not in codekeys.library().closure(
        [*registry.code_modules("ddpg"), "dkrc_lib.evaluate.rollouts"])


def test_summarise_pools_the_games_of_every_seed():
    frame = pd.DataFrame({"controller": ["a", "a", "b"], "train seed": [0, 1, 0], "mean return": [-10.0, -20.0, -5.0],
                          "train samples": [100, 100, 0], "train seconds": [1.0, 3.0, 0.0],
                          "median ms/step": [1.0, 2.0, 0.5]})
    raw = {("a", 0): {"returns": np.array([-9.0, -11.0]), "successes": np.array([True, False])},
           ("a", 1): {"returns": np.array([-20.0, -20.0]), "successes": np.array([False, False])},
           ("b", 0): {"returns": np.array([-5.0, -5.0]), "successes": np.array([True, True])}}
    out = comparison.summarise(frame, raw, optimum=-5.0)
    iv = uncertainty.mean_interval([[-9.0, -11.0], [-20.0, -20.0]])  # over seeds, then games
    assert out.loc["a", "mean return"] == iv.estimate == -15.0
    assert out.loc["a", "95% interval (seeds x games)"] == f"[{iv.low:.1f}, {iv.high:.1f}]"
    # it resamples the training seeds: an all-seed-1 draw is a mean of -20, an all-seed-0 one -10
    assert iv.low == pytest.approx(-20.0) and -11.0 <= iv.high <= -9.0
    assert out.loc["a", "success rate"] == 0.25 and out.loc["a", "seeds"] == 2
    assert out.loc["a", "seed means (min to max)"] == "-20 to -10" and out.loc["b", "seed means (min to max)"] == ""
    assert out.loc["a", "vs optimum"] == 3.0 and out.loc["b", "vs optimum"] == 1.0
    assert out.loc["a", "train seconds"] == 2.0


def test_evaluations_side_by_side_equal_the_serial_ones(tiny_profile):
    names = ["el-lqr", "dkrc-local-mpc"]
    serial, raw1 = comparison.evaluate_controllers(names, "tiny", seeds=[0, 1], episodes=2, cache=False, workers=1)
    forked, raw2 = comparison.evaluate_controllers(names, "tiny", seeds=[0, 1], episodes=2, cache=False, workers=2)
    assert list(raw1) == list(raw2)
    for k in raw1:
        np.testing.assert_array_equal(raw1[k]["returns"], raw2[k]["returns"])
        np.testing.assert_array_equal(raw1[k]["successes"], raw2[k]["successes"])
    pd.testing.assert_series_equal(serial["mean return"], forked["mean return"])
    with pytest.raises(ValueError, match="workers"):
        comparison.evaluate_controllers(names, "tiny", episodes=1, workers=0)


def test_evaluate_all_passes_options_and_matches_the_serial_games(tiny_profile):
    from dkrc_lib.evaluate import rollouts

    c = registry.load("el-lqr", "tiny", 0)
    jobs = [(c, 2, comparison.EVAL_SEED, {"noise": (0.6, 1.0)}), (c, 2, comparison.EVAL_SEED)]
    noisy, clean = comparison.evaluate_all(jobs, workers=2)
    np.testing.assert_array_equal(noisy["returns"], rollouts.evaluate(c, 2, noise=(0.6, 1.0))["returns"])
    np.testing.assert_array_equal(clean["returns"], rollouts.evaluate(c, 2)["returns"])
    assert not np.array_equal(noisy["returns"], clean["returns"])
    assert "games" not in clean


def test_evaluate_all_returns_the_games_when_asked(tiny_profile):
    c = registry.load("el-lqr", "tiny", 0)
    first, second = comparison.evaluate_all([(c, 2, comparison.EVAL_SEED)] * 2, workers=2, games=True)
    assert len(first["games"]) == 2
    np.testing.assert_array_equal(first["games"][1].theta, second["games"][1].theta)
    assert [t.ret for t in first["games"]] == list(first["returns"])


def test_seed_games_are_one_controllers_games_per_seed():
    raw = {("a", 0): {"successes": [1, 0]}, ("b", 0): {"successes": [0]}, ("a", 1): {"successes": [1, 1]}}
    assert comparison.seed_games(raw, "a") == [[1, 0], [1, 1]]
    with pytest.raises(KeyError, match="no results of 'c'"):
        comparison.seed_games(raw, "c")
