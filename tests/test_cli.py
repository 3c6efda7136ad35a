"""The command line (python -m dkrc_lib): bad input refused with exit code 2 before any work.

Most tests call :func:`dkrc_lib.cli.main` in this process (argparse's refusals exit with
code 2); one runs ``python -m dkrc_lib`` for real.
"""

import json
import subprocess
import sys

import pytest

from dkrc_lib import cli
from dkrc_lib.book import build, execute, layout


def _main(capsys, *args):
    """Exit code, stdout and stderr of ``python -m dkrc_lib ARGS``, run in this process."""
    try:
        code = cli.main(list(args))
    except SystemExit as exc:  # argparse
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture
def no_kernel(monkeypatch):
    """Fail the test if a chapter would be executed."""
    monkeypatch.setattr(execute, "run_chapter", lambda *a, **k: pytest.fail("a chapter started"))


def test_python_m_dkrc_lib_refuses_an_unknown_parameter(tmp_path):
    res = subprocess.run([sys.executable, "-m", "dkrc_lib", "run", "report", "--profile", "quick", "--book-dir",
                          str(tmp_path), "-p", "bogus=1"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 2, res.stderr
    assert "error: chapter 99_report declares no parameter 'bogus'; its parameters are profile, seed" in res.stderr
    assert "Traceback" not in res.stderr and not (tmp_path / "chapters").exists()


def test_param_parser():
    assert cli._param("n_checks=100") == ("n_checks", 100)
    assert cli._param("horizons=[1, 2]") == ("horizons", [1, 2])
    assert cli._param("name=abc") == ("name", "abc")
    assert cli._param("x=") == ("x", "")
    for bad in ("not a param", "=3", "1x=3"):
        with pytest.raises(Exception, match="expected NAME=VALUE"):
            cli._param(bad)


@pytest.mark.parametrize("args, message", [
    (["--profile", "fast"], "invalid choice: 'fast'"),
    (["euler_lagrange", "nope"], "error: unknown chapter 'nope'; choose from 01_euler_lagrange"),
    (["--seed", "-3"], "expected a non-negative integer, got '-3'"),
    (["-p", "seed=3"], "error: set seed with --seed, not -p"),
    (["-p", "profile=quick"], "error: set profile with --profile, not -p"),
    (["-p", "not a param"], "expected NAME=VALUE"),
    (["euler_lagrange", "-p", "bogus=1"], "error: chapter 01_euler_lagrange declares no parameter 'bogus'; its "
                                          "parameters are profile, seed, n_checks"),
    (["euler_lagrange", "-p", "n_checks=abc"], "error: parameter n_checks must be an integer in [1, inf), got 'abc'"),
    (["euler_lagrange", "-p", "n_checks=0"], "error: parameter n_checks must be an integer in [1, inf), got 0"),
    (["-p", "horizons=[1, 0]"], "error: parameter horizons must be a list of integers in [1, inf), got [1, 0]"),
])
def test_run_refuses_bad_input_before_any_kernel_starts(capsys, tmp_path, no_kernel, args, message):
    code, _, err = _main(capsys, "run", "--book-dir", str(tmp_path), *args)
    assert code == 2 and message in err
    assert "Traceback" not in err
    assert not (tmp_path / "chapters").exists() and not (tmp_path / "_failed").exists()


def test_build_refuses_a_book_with_missing_chapters(capsys, tmp_path):
    layout.prepare_book_dir(tmp_path)
    code, _, err = _main(capsys, "build", "--book-dir", str(tmp_path))
    assert code == 2 and "error: chapters not executed yet: 01_euler_lagrange" in err


def test_a_failed_build_is_reported_with_exit_code_2(monkeypatch, capsys):
    def fail(book_dir, strict=True):
        raise build.BuildFailed("the book did not build (1 warnings or errors):\nintro.md:3: WARNING: undefined")

    monkeypatch.setattr(build, "build_book", fail)
    code, _, err = _main(capsys, "build")
    assert code == 2 and err.startswith("error: the book did not build") and "WARNING: undefined" in err


def test_a_failed_chapter_is_reported_with_exit_code_2(monkeypatch, capsys):
    def fail(*args, **kwargs):
        raise execute.ChapterFailed("chapter 01_euler_lagrange failed in cell 3")

    monkeypatch.setattr(execute, "run_chapters", fail)
    code, _, err = _main(capsys, "run", "--profile", "quick")
    assert code == 2 and "error: chapter 01_euler_lagrange failed in cell 3" in err


def test_run_passes_the_checked_options_on(monkeypatch, capsys, tmp_path):
    calls = []
    monkeypatch.setattr(execute, "run_chapters", lambda *a, **k: calls.append((a, k)) or {})
    code, _, _ = _main(capsys, "run", "euler_lagrange", "--profile", "quick", "--seed", "2", "--book-dir",
                       str(tmp_path), "-p", "n_checks=5")
    assert code == 0
    assert calls == [((["euler_lagrange"], "quick", str(tmp_path)),
                      {"seed": 2, "extra": {"n_checks": 5}, "force": False, "engine": None, "address": None})]
    calls.clear()
    assert _main(capsys, "run", "report", "--profile", "quick", "--book-dir", str(tmp_path), "--force")[0] == 0
    assert calls[0][1]["force"] is True
    calls.clear()
    assert _main(capsys, "run", "report", "--engine", "ray", "--address", "10.0.0.5:6379")[0] == 0
    assert (calls[0][1]["engine"], calls[0][1]["address"]) == ("ray", "10.0.0.5:6379")
    code, _, err = _main(capsys, "run", "report", "--engine", "cluster")
    assert code == 2 and "invalid choice: 'cluster'" in err


def test_chapters_lists_the_chapters(capsys):
    code, out, _ = _main(capsys, "chapters")
    assert code == 0 and out.split() == layout.chapters()


@pytest.mark.parametrize("args, message", [
    (["nope", "--episodes", "2"], "error: unknown controller 'nope'"),
    (["el-lqr", "--episodes", "0"], "expected a positive integer, got '0'"),
    (["el-lqr", "--episodes", "-3"], "expected a positive integer, got '-3'"),
    (["el-lqr", "--episodes", "two"], "expected a positive integer, got 'two'"),
    (["el-lqr", "--train-seed", "-1"], "expected a non-negative integer, got '-1'"),
    (["el-lqr", "--profile", "huge"], "invalid choice: 'huge'"),
])
def test_evaluate_refuses_bad_input(capsys, args, message):
    code, _, err = _main(capsys, "evaluate", *args)
    assert code == 2 and message in err
    assert "Traceback" not in err


@pytest.mark.parametrize("args, message", [
    (["evaluate", "dkrc-mpc", "--episodes", "99999999999"], "must be at most 10,000,000, got 99,999,999,999"),
    (["evaluate", "lander-dkrc-mpc", "--episodes", "9000000"], "--episodes = 9,000,000 needs about"),
    (["evaluate", "dkrc-mpc", "--train-seed", str(2**40)], "must be at most 2^32 - 1"),
    (["evaluate", "dkrc-mpc", "--eval-seed", str(2**33)], "must be at most 2^32 - 1"),
    (["sweep", "ddpg", "--seeds", "0", "--set", "steps=1000000000"], "steps must be at most 10,000,000"),
    (["sweep", "dkrc-faithful-mpc", "--seeds", "0", "--set", "lift_dim=100000"], "lift_dim must be at most 1,024"),
    (["sweep", "ddpg", "--seeds", *map(str, range(10_001))], "--seeds (their number) must be at most 10,000"),
    (["run", "01_euler_lagrange", "-p", "n_checks=10**9"], "must be an integer in [1, inf), got '10**9'"),
    (["run", "01_euler_lagrange", "-p", "n_checks=1000000000"], "n_checks must be at most 10,000,000"),
    (["run", "01_euler_lagrange", "--seed", str(2**32)], "must be at most 2^32 - 1"),
    (["run", "05_ddpg", "-p", "workers=100000"], "parameter workers must be at most"),
])
def test_counts_and_seeds_beyond_what_the_machine_holds_are_refused_before_any_work(capsys, data_dir, no_kernel,
                                                                                   args, message):
    code, _, err = _main(capsys, *args, "--profile", "quick")
    assert code == 2 and message in err, err
    assert "Traceback" not in err
    assert not (data_dir / "artifacts").exists()  # nothing was trained


def test_help_explains_every_option_and_lists_the_controllers_by_system(capsys):
    from dkrc_lib import registry

    parser = cli.build_parser()
    for sub in parser._subparsers._group_actions[0].choices.values():
        for action in sub._actions:
            assert action.help, f"{sub.prog}: {action.option_strings or action.dest} has no help text"
    code, out, _ = _main(capsys, "evaluate", "--help")
    assert code == 0
    pendulum, lander = out.split("controllers (dkrc_lib.registry):", 1)[1].split("\n  lander:", 1)
    for block, system in ((pendulum, "pendulum"), (lander, "lander")):
        listed = [line.split()[0] for line in block.splitlines() if line.startswith("    ")]
        assert listed == registry.names(system)


def test_evaluate_plays_lander_controllers_on_the_lander(capsys):
    code, out, err = _main(capsys, "evaluate", "lander-heuristic", "--episodes", "2", "--profile", "quick",
                           "--json")
    assert code == 0, err
    out = json.loads(out)
    assert out["controller"] == "lander-heuristic" and 0 <= out["success_rate"] <= 1
    assert out["mean_return"] > 100  # Gymnasium's heuristic lands: a pendulum game could not score this


def test_evaluate_prints_json(capsys):
    code, out, err = _main(capsys, "evaluate", "el-lqr", "--episodes", "2", "--profile", "quick", "--json")
    assert code == 0, err
    out = json.loads(out)
    assert out["controller"] == "el-lqr" and out["episodes"] == 2 and 0 <= out["success_rate"] <= 1
    from dkrc_lib import registry
    from dkrc_lib.evaluate import rollouts

    res = rollouts.evaluate(registry.load("el-lqr", "quick"), 2)  # the same games as the CLI's
    assert out["mean_return"] == pytest.approx(res["mean"]) and out["eval_seed"] == rollouts.EVAL_SEED
