"""A run interrupted by Ctrl-C while it trains, killed while it trains, killed while it plays, then
run to its end: the workers stop, nothing half-written is loaded, and the end equals an
uninterrupted run's (``conftest.uninterrupted_run``, which the Ray engine's fault test shares)."""

import signal

import pytest

from runs import FAULTED, differences, files, kill_when, none_left, outcome, run_args, start, stderr, without_progress

pytestmark = [pytest.mark.notebooks, pytest.mark.xdist_group("faulted-chapter")]


def test_a_run_interrupted_and_killed_in_its_trainings_and_killed_in_its_games_runs_again_to_the_same_results(
        uninterrupted_run, tmp_path):
    """Ctrl-C while models train stops the run's workers and says what it kept; SIGKILL while models
    train and while games are played leaves no file a later run loads as valid; the next run
    finishes with the models, evaluations and ledger of an uninterrupted run of the chapter from an
    empty data folder."""
    data, again = tmp_path / "data", tmp_path / "book"
    run = run_args(again)

    def models():
        return files(data / "artifacts", "*.safetensors")

    evaluations = data / "results" / "quick" / "evaluations"
    # 1. Ctrl-C once a first model is written: the others are training
    first = start(run, data)
    err = kill_when(first, models, signal.SIGINT)
    assert "interrupted: the workers were stopped;" in err and f"are kept in {data}" in err, \
        (first.returncode, without_progress(err)[-3000:])
    assert none_left(data), "processes of the interrupted run are still running"
    assert not (again / "chapters" / f"{FAULTED}.ipynb").exists()  # a stopped chapter publishes no page
    kept = len(models())
    # 2. SIGKILL once a further model is written: it trained on from what the first run kept
    kill_when(start(run, data), lambda: len(models()) > kept)
    assert none_left(data), "processes of the killed run are still running"
    # 3. SIGKILL once the first evaluations are written: the chapter's next cells play their games
    kill_when(start(run, data), lambda: files(evaluations, "*.json"))
    assert none_left(data), "processes of the killed run are still running"
    # 4. to the end
    fourth = start(run, data)
    assert fourth.wait(timeout=600) == 0, without_progress(stderr(fourth))[-3000:]
    assert differences(outcome(tmp_path), outcome(uninterrupted_run())) == []
