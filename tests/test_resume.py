"""A run interrupted by Ctrl-C while it trains, killed while it trains, killed while it plays, then
run to its end: the workers stop, nothing half-written is loaded, and the end equals an
uninterrupted run's."""

import json
import signal
from pathlib import Path

import pytest

from runs import files, kill_when, none_left, start, stderr, untimed, without_progress

pytestmark = pytest.mark.notebooks

KILLED = "05_ddpg"
"""The chapter interrupted, killed and run again: it trains models side by side (the paper's DDPG
on two training seeds, then SB3's DDPG) and plays evaluation games (kept in the evaluation cache).
It is the cheapest chapter that does both; choices among candidates, written the same atomic way,
are interrupted on a Ray cluster (``tests/test_engine_ray.py``)."""


def _outcome(data: Path) -> dict:
    """The models (bytes), evaluations and ledger rows (without times) of the killed chapter's data."""
    quick = data / "results" / "quick"
    rows = json.loads((quick / "ledger" / f"{KILLED}.json").read_text())["rows"]
    return {
        "models": {p.name: p.read_bytes() for p in files(data / "artifacts", "*.safetensors")},
        "evaluations": {p.name: untimed(json.loads(p.read_text())["result"])  # its key hashes model records,
                        for p in files(quick / "evaluations", "*.json")},  # whose training times differ
        "ledger": [(r["claim_id"], r["method"], r["verdict"], r["parts"], r["intervals"]) for r in rows],
    }


def test_a_run_interrupted_and_killed_in_its_trainings_and_killed_in_its_games_runs_again_to_the_same_results(
        tmp_path):
    """Ctrl-C while models train stops the run's workers and says what it kept; SIGKILL while models
    train and while games are played leaves no file a later run loads as valid; the next run
    finishes with the models, evaluations and ledger of an uninterrupted run of the chapter from an
    empty data folder (played beside the interrupted ones)."""
    uninterrupted = start(["run", KILLED, "--profile", "quick", "--book-dir", str(tmp_path / "book0")],
                          tmp_path / "data0")
    data, again = tmp_path / "data", tmp_path / "book"
    run = ["run", KILLED, "--profile", "quick", "--book-dir", str(again)]

    def models():
        return files(data / "artifacts", "*.safetensors")

    evaluations = data / "results" / "quick" / "evaluations"
    # 1. Ctrl-C once a first model is written: the others are training
    first = start(run, data)
    err = kill_when(first, models, signal.SIGINT)
    assert "interrupted: the workers were stopped;" in err and f"are kept in {data}" in err, \
        (first.returncode, without_progress(err)[-3000:])
    assert none_left(data), "processes of the interrupted run are still running"
    assert not (again / "chapters" / f"{KILLED}.ipynb").exists()  # a stopped chapter publishes no page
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
    assert uninterrupted.wait(timeout=600) == 0, without_progress(stderr(uninterrupted))[-3000:]
    baseline, resumed = _outcome(tmp_path / "data0"), _outcome(data)
    assert resumed["ledger"] == baseline["ledger"] and resumed["ledger"]
    assert resumed["evaluations"] == baseline["evaluations"] and resumed["evaluations"]
    assert resumed["models"] == baseline["models"] and resumed["models"]
