"""One writer of a data folder at a time (dkrc_lib.datalock): a second command is refused with a
line naming the running one, and a killed holder leaves no stuck lock."""

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from dkrc_lib import datalock

ROOT = Path(__file__).resolve().parents[1]
HOLD = ("import sys, time\nfrom dkrc_lib.datalock import hold\n"
        "with hold(sys.argv[1], 'python -m dkrc_lib run --profile quick (the first)'):\n"
        "    print('held', flush=True)\n    time.sleep(300)\n")


def _cli(data: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "dkrc_lib", *args], capture_output=True, text=True, cwd=ROOT,
                          env={**os.environ, "DKRC_DATA_DIR": str(data)}, timeout=600)


@pytest.fixture
def holder(tmp_path):
    """A real process holding the lock of a data folder (killed at the end if still alive)."""
    data = tmp_path / "data"
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(data)], stdout=subprocess.PIPE, text=True, cwd=ROOT)
    assert proc.stdout.readline().strip() == "held"
    yield data, proc
    proc.kill()
    proc.wait()


def test_a_second_command_on_the_same_data_folder_is_refused_naming_the_first(holder, tmp_path):
    data, proc = holder
    for args in (["evaluate", "el-lqr", "--profile", "quick", "--episodes", "1"],
                 ["run", "01_euler_lagrange", "--profile", "quick", "--book-dir", str(tmp_path / "book")]):
        res = _cli(data, *args)
        assert res.returncode == 2, res.stderr
        assert f"another command writes into {data}: process {proc.pid} " \
               "(python -m dkrc_lib run --profile quick (the first))" in res.stderr
        assert "Traceback" not in res.stderr
    assert not (data / "artifacts").exists() and not (tmp_path / "book").exists()  # no work was done


def test_a_killed_holder_leaves_no_stuck_lock(holder):
    data, proc = holder
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    res = _cli(data, "evaluate", "el-lqr", "--profile", "quick", "--episodes", "1", "--json")
    assert res.returncode == 0, res.stderr
    assert datalock.holder(data)["command"].startswith("python -m dkrc_lib evaluate el-lqr")


def test_a_lock_is_exclusive_between_two_holds_and_free_after(tmp_path):
    with datalock.hold(tmp_path):
        with pytest.raises(datalock.Busy, match=f"process {os.getpid()} "):
            with datalock.hold(tmp_path):
                pass
    with datalock.hold(tmp_path):  # released
        pass
