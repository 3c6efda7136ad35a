"""Atomic writes and safe loads (dkrc_lib.artifacts)."""

import json

import numpy as np
import pytest
import torch

from dkrc_lib import artifacts


def test_atomic_json_and_corrupt_json(tmp_path):
    path = artifacts.write_json(tmp_path / "a.json", {"x": np.float64(1.5), "m": np.eye(2), "t": (1, 2)})
    assert json.loads(path.read_text()) == {"x": 1.5, "m": [[1.0, 0.0], [0.0, 1.0]], "t": [1, 2]}
    assert not list(tmp_path.glob(".*tmp"))  # no temporary file left behind
    assert path.stat().st_mode & 0o777 == 0o644
    path.write_text("{not json")
    with pytest.raises(artifacts.ArtifactError, match="corrupt JSON in"):
        artifacts.read_json(path)
    with pytest.raises(artifacts.ArtifactError, match="missing file"):
        artifacts.read_json(tmp_path / "none.json")
    with pytest.raises(ValueError, match="Out of range float values are not JSON compliant"):
        artifacts.write_json(tmp_path / "b.json", {"x": float("nan")})
    with pytest.raises(TypeError, match="cannot write object to JSON"):
        artifacts.write_json(tmp_path / "c.json", {"x": object()})
    assert not (tmp_path / "b.json").exists()


def test_a_failed_write_leaves_the_old_file(tmp_path, monkeypatch):
    path = artifacts.write_json(tmp_path / "a.json", {"v": 1})
    monkeypatch.setattr(artifacts.os, "replace", lambda *a: (_ for _ in ()).throw(OSError("disk full")))
    with pytest.raises(OSError, match="disk full"):
        artifacts.write_json(path, {"v": 2})
    assert json.loads(path.read_text()) == {"v": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]


def test_a_killed_writers_old_temporary_files_are_removed_and_a_writing_ones_are_not(tmp_path):
    """What SIGKILL leaves between mkstemp and the rename: removed once older than STALE_SECONDS."""
    import os

    kept = artifacts.write_json(tmp_path / "results" / "a.json", {"v": 1})
    old = tmp_path / "artifacts" / "quick" / ".m.safetensors.x1y2.tmp"
    new = tmp_path / "results" / ".b.json.z3w4.tmp"  # a write under way
    for tmp in (old, new):
        tmp.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_bytes(b"half")
    ago = os.stat(new).st_mtime - artifacts.STALE_SECONDS - 1
    os.utime(old, (ago, ago))
    assert artifacts.remove_stale_temporaries(tmp_path) == 1
    assert not old.exists() and new.exists() and kept.exists()
    assert artifacts.remove_stale_temporaries(tmp_path / "none") == 0


def test_every_writing_command_removes_stale_temporary_files_under_its_lock(monkeypatch, tmp_path):
    from dkrc_lib import cli
    from dkrc_lib.book import execute

    monkeypatch.setenv("DKRC_DATA_DIR", str(tmp_path))
    seen = []
    monkeypatch.setattr(artifacts, "remove_stale_temporaries", lambda folder: seen.append(folder))
    monkeypatch.setattr(execute, "run_chapters", lambda *a, **k: {})
    assert cli.main(["run", "report", "--profile", "quick", "--book-dir", str(tmp_path / "book")]) == 0
    assert seen == [tmp_path]
    assert cli.main(["chapters"]) == 0 and seen == [tmp_path]  # a command that writes nothing


def test_tensor_artifacts_round_trip_and_refusals(tmp_path):
    stem = tmp_path / "model"
    tensors = {"w": torch.arange(6.0).reshape(2, 3)}
    artifacts.save_tensors(stem, tensors, {"kind": "toy", "config": {"n": 3, "t": (1, 2)}})
    loaded, meta = artifacts.load_tensors(stem, "toy", expect={"config": {"n": 3, "t": (1, 2)}})
    assert torch.equal(loaded["w"], tensors["w"]) and meta["config"] == {"n": 3, "t": [1, 2]}
    assert meta["format_version"] == artifacts.FORMAT_VERSION and meta["tensors"] == ["w"]
    with pytest.raises(artifacts.ArtifactError, match="expected an artifact of kind 'dkrc', found 'toy'"):
        artifacts.load_tensors(stem, "dkrc")
    with pytest.raises(artifacts.ArtifactError, match=r"config is \{'n': 3, 't': \[1, 2\]\}, expected \{'n': 4"):
        artifacts.load_tensors(stem, "toy", expect={"config": {"n": 4, "t": (1, 2)}})
    stem.with_suffix(".safetensors").write_bytes(b"garbage")
    with pytest.raises(artifacts.ArtifactError, match="corrupt tensors in"):
        artifacts.load_tensors(stem, "toy")
    stem.with_suffix(".safetensors").unlink()
    with pytest.raises(artifacts.ArtifactError, match="missing file: .*model.safetensors"):
        artifacts.load_tensors(stem, "toy")
    with pytest.raises(artifacts.ArtifactError, match="missing file: .*nothing.json"):
        artifacts.load_tensors(tmp_path / "nothing", "toy")


def test_metadata_must_match_the_tensors_and_the_format(tmp_path):
    stem = artifacts.save_tensors(tmp_path / "m", {"w": torch.zeros(2)}, {"kind": "toy"})
    meta = json.loads(stem.with_suffix(".json").read_text())
    artifacts.write_json(stem.with_suffix(".json"), {**meta, "tensors": ["w", "b"]})
    with pytest.raises(artifacts.ArtifactError, match=r"tensors \['w'\] do not match the metadata \['w', 'b'\]"):
        artifacts.load_tensors(stem, "toy")
    artifacts.write_json(stem.with_suffix(".json"), {**meta, "format_version": 0})
    with pytest.raises(artifacts.ArtifactError, match="format version 0, expected 1"):
        artifacts.load_tensors(stem, "toy")
