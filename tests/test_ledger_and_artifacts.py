import json

import numpy as np
import pytest
import torch

from dkrc_lib import artifacts, ledger, paper, pipeline


def test_paper_values_parse_with_their_precision():
    assert paper.matrix("A_d").shape == (3, 3)
    assert paper.matrix("A_DKRC").shape == (8, 8)
    assert paper.value("r_Ad_ADKRC") == 0.8926
    tol = paper.printed_tolerance("A_d")
    assert tol[0, 0] == pytest.approx(5e-5) and tol[0, 1] == pytest.approx(5e-6) and tol[0, 2] == 0.5
    assert paper.printed_tolerance("A_DKRC")[6, 1] == pytest.approx(5e-4)  # the lone "0.014"
    with pytest.raises(KeyError, match="no paper value"):
        paper.value("nope")


def test_claims_registry_is_well_formed():
    claims = paper.claims()
    assert len({c["id"] for c in claims}) == len(claims)
    for c in claims:
        assert set(c) >= {"id", "section", "chapter", "claim", "paper_value"}


def test_ledger_refuses_unknown_claims_and_verdicts(data_dir):
    led = ledger.Ledger("01_euler_lagrange", "quick")
    with pytest.raises(KeyError, match="no claim"):
        led.record("not-a-claim", "x", "reproduced")
    with pytest.raises(ValueError, match="verdict"):
        led.record("el-eom", "x", "sort of")
    led.record("el-eom", "x", "reproduced")
    with pytest.raises(ValueError, match="already"):
        led.record("el-eom", "y", "partly")
    with pytest.raises(ValueError, match="unknown profile"):
        ledger.Ledger("01_euler_lagrange", "fast")


def test_ledger_round_trip_and_report(data_dir):
    led = ledger.Ledger("01_euler_lagrange", "quick")
    led.record("el-eom", "derived = paper", "reproduced")
    led.record("pcc-printed", "r = 0.8916", "partly", note="rounding")
    path = led.save()
    assert path == data_dir / "results" / "quick" / "ledger" / "01_euler_lagrange.json"
    frame = ledger.report_frame("quick")
    assert set(frame["id"]) == {c["id"] for c in paper.claims()}
    by_id = frame.set_index("id")
    assert by_id.loc["el-eom", "verdict"] == "reproduced"
    assert by_id.loc["pcc-printed", "note"] == "rounding"
    assert by_id.loc["robust-noise", "verdict"] == "not yet tested"
    html = ledger.render_html(frame)
    assert '<a href="01_euler_lagrange.html">' in html
    # another profile's build sees none of it
    assert set(ledger.report_frame("paper")["verdict"]) == {"not yet tested"}


def test_atomic_json_and_corrupt_json(tmp_path):
    path = artifacts.write_json(tmp_path / "a.json", {"x": np.float64(1.5), "m": np.eye(2)})
    assert json.loads(path.read_text()) == {"x": 1.5, "m": [[1.0, 0.0], [0.0, 1.0]]}
    assert not list(tmp_path.glob(".*tmp"))
    path.write_text("{not json")
    with pytest.raises(artifacts.ArtifactError, match="corrupt"):
        artifacts.read_json(path)
    with pytest.raises(ValueError):
        artifacts.write_json(tmp_path / "b.json", {"x": float("nan")})


def test_tensor_artifacts_round_trip_and_refusals(tmp_path):
    stem = tmp_path / "model"
    tensors = {"w": torch.arange(6.0).reshape(2, 3)}
    artifacts.save_tensors(stem, tensors, {"kind": "toy", "config": {"n": 3}})
    loaded, meta = artifacts.load_tensors(stem, "toy", expect={"config": {"n": 3}})
    assert torch.equal(loaded["w"], tensors["w"]) and meta["config"] == {"n": 3}
    with pytest.raises(artifacts.ArtifactError, match="kind"):
        artifacts.load_tensors(stem, "dkrc")
    with pytest.raises(artifacts.ArtifactError, match="config"):
        artifacts.load_tensors(stem, "toy", expect={"config": {"n": 4}})
    stem.with_suffix(".safetensors").write_bytes(b"garbage")
    with pytest.raises(artifacts.ArtifactError, match="corrupt"):
        artifacts.load_tensors(stem, "toy")
    with pytest.raises(artifacts.ArtifactError, match="missing"):
        artifacts.load_tensors(tmp_path / "nothing", "toy")


def test_toc_lists_exactly_the_chapters():
    import yaml

    toc = yaml.safe_load((pipeline.BOOK_DIR / "_toc.yml").read_text())
    files = [c["file"] for c in toc["chapters"]]
    assert files == [f"chapters/{c}" for c in pipeline.chapters()]
