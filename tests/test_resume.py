"""A run killed during a training, then interrupted by Ctrl-C during its games, then run to its end:
nothing half-written is loaded, the workers stop, and the end equals an uninterrupted run's."""

import json
import signal
from pathlib import Path

import pytest

from runs import files, kill_when, none_left, start, stderr

pytestmark = pytest.mark.notebooks

KILLED = "03_dkrc_control"
"""The chapter interrupted, killed and run again: it trains models (dkrc-mpc's candidates, the
paper's DKRC), chooses among candidates and plays evaluation games (kept in the evaluation cache)."""


def _untimed(obj):
    """A JSON record without its measured times (``*seconds*``, ``*_ms*``, ``written``)."""
    if isinstance(obj, dict):
        return {k: _untimed(v) for k, v in obj.items() if "seconds" not in k and "_ms" not in k and k != "written"}
    if isinstance(obj, list):
        return [_untimed(v) for v in obj]
    return obj


def _outcome(data: Path) -> dict:
    """The models (bytes), evaluations and ledger rows (without times) of the killed chapter's data."""
    quick = data / "results" / "quick"
    rows = json.loads((quick / "ledger" / f"{KILLED}.json").read_text())["rows"]
    return {
        "models": {p.name: p.read_bytes() for p in files(data / "artifacts", "*.safetensors")},
        "evaluations": {p.name: _untimed(json.loads(p.read_text())["result"])  # its key hashes model records,
                        for p in files(quick / "evaluations", "*.json")},  # whose training times differ
        "ledger": [(r["claim_id"], r["method"], r["verdict"], r["parts"], r["intervals"]) for r in rows],
    }


def test_a_run_killed_in_a_training_and_interrupted_in_its_games_runs_again_to_the_same_results(tmp_path):
    """SIGKILL during a training leaves no file a later run loads as valid; Ctrl-C during the games
    stops the run's workers and says what it kept; the next run finishes with the models,
    evaluations and ledger of an uninterrupted run of the chapter from an empty data folder."""
    uninterrupted = start(["run", KILLED, "--profile", "quick", "--book-dir", str(tmp_path / "book0")],
                          tmp_path / "data0")
    assert uninterrupted.wait(timeout=600) == 0, stderr(uninterrupted)[-3000:]
    data, again = tmp_path / "data", tmp_path / "book"
    run = ["run", KILLED, "--profile", "quick", "--book-dir", str(again)]

    def models():
        return files(data / "artifacts", "*.safetensors")

    evaluations = data / "results" / "quick" / "evaluations"
    kill_when(start(run, data), models)  # SIGKILL once a first model is written: the others train
    assert none_left(data), "processes of the killed run are still running"
    kept = len(models())
    # Ctrl-C once the first evaluation is written: the other games are being played
    err = kill_when(start(run, data), lambda: files(evaluations, "*.json"), signal.SIGINT)
    assert "interrupted: the workers were stopped;" in err and f"are kept in {data}" in err, err[-2000:]
    assert none_left(data), "processes of the interrupted run are still running"
    assert len(models()) > kept  # the second run trained on from what the first had kept
    assert not (again / "chapters" / f"{KILLED}.ipynb").exists()  # a stopped chapter publishes no page
    third = start(run, data)
    assert third.wait(timeout=600) == 0, stderr(third)[-3000:]
    baseline, resumed = _outcome(tmp_path / "data0"), _outcome(data)
    assert resumed["ledger"] == baseline["ledger"] and resumed["ledger"]
    assert resumed["evaluations"] == baseline["evaluations"] and resumed["evaluations"]
    assert resumed["models"] == baseline["models"] and resumed["models"]
