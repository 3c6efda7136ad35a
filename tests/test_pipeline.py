import json
import subprocess
import sys

import pytest

from dkrc_lib import cli, pipeline, profiles


def test_profiles_are_defined_once_and_refuse_unknown_names():
    assert profiles.get_profile("quick").name == "quick"
    assert profiles.get_profile("paper").dkrc_epochs == 70
    with pytest.raises(ValueError, match="unknown profile 'fast'"):
        profiles.get_profile("fast")


def test_resolve_chapters_accepts_short_names_and_refuses_unknown():
    stems = pipeline.chapters()
    assert stems[0] == "01_euler_lagrange" and stems[-1] == "99_report"
    assert pipeline.resolve_chapters(["report", "euler_lagrange"]) == ["01_euler_lagrange", "99_report"]
    with pytest.raises(ValueError, match="unknown chapter 'nope'"):
        pipeline.resolve_chapters(["nope"])


@pytest.mark.parametrize("seed", [-1, 1.5, "0", True])
def test_bad_seed_is_refused(seed):
    with pytest.raises(ValueError, match="seed"):
        pipeline._check_parameters({"seed": seed})


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "dkrc_lib", *args], capture_output=True, text=True)


def test_cli_refuses_unknown_profile_before_running(tmp_path):
    res = _cli("run", "--profile", "fast", "--book-dir", str(tmp_path))
    assert res.returncode == 2 and "invalid choice: 'fast'" in res.stderr
    assert not (tmp_path / "chapters").exists()


def test_cli_refuses_unknown_chapter_before_running(tmp_path):
    res = _cli("run", "euler_lagrange", "nope", "--profile", "quick", "--book-dir", str(tmp_path))
    assert res.returncode == 2 and "unknown chapter 'nope'" in res.stderr
    assert not (tmp_path / "chapters").exists()


@pytest.mark.parametrize("args, message", [
    (["--seed", "-3"], "non-negative integer"),
    (["-p", "seed=3"], "set seed with --seed"),
    (["-p", "not a param"], "NAME=VALUE"),
])
def test_cli_refuses_bad_parameters(tmp_path, args, message):
    res = _cli("run", "--profile", "quick", "--book-dir", str(tmp_path), *args)
    assert res.returncode == 2 and message in res.stderr
    assert not (tmp_path / "chapters").exists()


def test_build_refuses_a_book_with_missing_chapters(tmp_path):
    pipeline.prepare_book_dir(tmp_path)
    res = _cli("build", "--book-dir", str(tmp_path))
    assert res.returncode == 2 and "chapters not executed yet" in res.stderr


def test_param_parser():
    assert cli._param("n_checks=100") == ("n_checks", 100)
    assert cli._param("name=abc") == ("name", "abc")


def test_cli_evaluate_refuses_bad_input():
    res = _cli("evaluate", "nope", "--episodes", "2", "--profile", "quick")
    assert res.returncode == 2 and "unknown controller 'nope'" in res.stderr
    res = _cli("evaluate", "el-lqr", "--episodes", "0", "--profile", "quick")
    assert res.returncode == 2 and "positive integer" in res.stderr


def test_cli_evaluate_prints_json():
    res = _cli("evaluate", "el-lqr", "--episodes", "2", "--profile", "quick", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["controller"] == "el-lqr" and out["episodes"] == 2 and 0 <= out["success_rate"] <= 1
