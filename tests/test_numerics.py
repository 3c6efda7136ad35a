"""The pinned numeric paths (:mod:`dkrc_lib.numerics`): the same bytes as the committed hashes,
whatever numeric hints the environment carries; the pins set before the libraries load."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import golden_bytes
from dkrc_lib import numerics

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = json.loads(golden_bytes.GOLDEN.read_text())


def _env(extra: dict | None = None) -> dict:
    """This environment without any numeric variable (as a user's shell would be), plus ``extra``."""
    clean = {k: v for k, v in os.environ.items() if k not in numerics.PINS and k != numerics.MODE_ENV}
    return {**clean, **(extra or {})}


def _python(code: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, env=_env(env),
                          timeout=600)


def _golden(env: dict, names=()) -> subprocess.Popen:
    args = [sys.executable, str(Path(golden_bytes.__file__))] + (["--only", *names] if names else [])
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT, env=_env(env))


def _hashes(proc: subprocess.Popen) -> dict:
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err[-3000:]
    return json.loads(out)


pytestmark = pytest.mark.skipif(not numerics.host_has_avx2(), reason="the pins need an x86-64 processor with AVX2")


def test_trainings_and_a_game_give_the_committed_bytes_and_hints_change_nothing():
    # no hint; MKL's and torch's AVX2 hints; their compatible hints: the pins override them all
    hinted = {"avx2 hints": {"MKL_CBWR": "AVX2", "ATEN_CPU_CAPABILITY": "avx2", "MKL_ENABLE_INSTRUCTIONS": "AVX2",
                             "OPENBLAS_NUM_THREADS": "2"},
              "compatible hints": {"MKL_CBWR": "COMPATIBLE", "ATEN_CPU_CAPABILITY": "default",
                                   "NUMBA_CPU_NAME": "generic"}}
    models = [n for n in golden_bytes.ENTRIES if "game" not in n][1:]  # the bilinear model and DDPG
    plain = _golden({})
    procs = {label: _golden(env, models) for label, env in hinted.items()}
    runs = {"no hint": _hashes(plain), **{label: _hashes(p) for label, p in procs.items()}}
    expected = GOLDEN["hashes"]
    wrong = [f"{label}: {name} gave {got} (committed: {expected[name]})"
             for label, run in runs.items() for name, got in run["hashes"].items() if got != expected[name]]
    assert runs["no hint"]["numerics"]["state"] == GOLDEN["numerics"], runs["no hint"]["numerics"]
    assert sorted(runs["no hint"]["hashes"]) == sorted(expected)
    assert not wrong, ("this machine computes other bytes than the committed ones on the pinned paths "
                       f"({runs['no hint']['numerics']}):\n" + "\n".join(wrong))


def test_pin_overrides_a_users_hints_and_the_opt_out_leaves_them():
    code = "import dkrc_lib, os; print(os.environ['MKL_CBWR'], os.environ.get('ATEN_CPU_CAPABILITY'))"
    pinned = _python(code, {"MKL_CBWR": "AVX512", "ATEN_CPU_CAPABILITY": "avx512"})
    native = _python(code, {"MKL_CBWR": "AVX512", "ATEN_CPU_CAPABILITY": "avx512", numerics.MODE_ENV: "native"})
    compatible = _python(code, {"MKL_CBWR": "AVX512", numerics.MODE_ENV: "compatible"})
    unknown = _python(code, {"MKL_CBWR": "AVX512", numerics.MODE_ENV: "fast"})
    assert pinned.stdout.split() == ["AVX2", "avx2"], pinned.stderr
    assert native.stdout.split() == ["AVX512", "avx512"], native.stderr
    assert compatible.stdout.split() == ["COMPATIBLE", "avx2"], compatible.stderr
    assert unknown.stdout.split() == ["AVX2", "avx2"] and "unknown $DKRC_NUMERICS='fast'" in unknown.stderr


def test_the_libraries_run_on_the_pinned_paths():
    out = _python("import dkrc_lib, torch, numpy, numba, json; from dkrc_lib import numerics; "
                  "import dkrc_lib.control.ilqr; print(json.dumps(numerics.report()))")
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["torch"].startswith("AVX2 kernels, 1 thread")
    assert report["numpy"] == "dispatch up to X86_V3"
    assert report["numba"] == "target haswell"


def test_a_machines_openblas_core_type_is_kept_and_named():
    out = _python("import dkrc_lib, os; from dkrc_lib import numerics; "
                  "print(os.environ['OPENBLAS_CORETYPE']); print(numerics.state())", {"OPENBLAS_CORETYPE": "Zen"})
    first, state = out.stdout.splitlines()
    assert first == "Zen"
    assert "OPENBLAS_CORETYPE=Zen (the machine's)" in state


def test_a_library_loaded_before_dkrc_lib_is_named_in_a_warning():
    out = _python("import numpy, dkrc_lib")
    assert "NumericsWarning" in out.stderr and "numpy was loaded before dkrc_lib" in out.stderr
    assert "torch" not in out.stderr.split("NumericsWarning", 1)[1].split("\n", 1)[0]
    clean = _python("import dkrc_lib, numpy")
    assert "NumericsWarning" not in clean.stderr


def test_the_numeric_paths_are_part_of_every_cache_key():
    code = "from dkrc_lib import codekeys; print(codekeys.library().key(['dkrc_lib.learn.ddpg']))"
    pinned, native = _python(code), _python(code, {numerics.MODE_ENV: "native"})
    compatible = _python(code, {numerics.MODE_ENV: "compatible"})
    assert pinned.returncode == native.returncode == compatible.returncode == 0, pinned.stderr + native.stderr
    assert len({pinned.stdout, native.stdout, compatible.stdout}) == 3
    assert _python(code).stdout == pinned.stdout
