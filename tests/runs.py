"""Running ``python -m dkrc_lib`` as a user would and killing it at a chosen point: the helpers of the
fault tests (``tests/test_resume.py``, ``tests/test_notebooks.py``'s killed HTML build)."""

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from conftest import own_processes
from dkrc_lib.book import pipeline


def start(args: list, data: Path) -> subprocess.Popen:
    """``python -m dkrc_lib ARGS`` in a process group of its own, its stderr in a file (``.log``)."""
    log = tempfile.TemporaryFile("w+")
    proc = subprocess.Popen([sys.executable, "-m", "dkrc_lib", *args], cwd=pipeline.REPO_ROOT,
                            env={**os.environ, "DKRC_DATA_DIR": str(data)}, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=log, text=True)
    proc.log = log
    return proc


def stderr(proc: subprocess.Popen) -> str:
    proc.log.seek(0)
    return proc.log.read()


def kill_when(proc: subprocess.Popen, ready, sig=signal.SIGKILL, timeout: float = 600) -> str:
    """Send ``sig`` to ``proc``'s process group once ``ready()`` holds (SIGKILL: the command dies at
    once; its kernel and the kernel's workers follow it); returns what it printed on stderr."""
    deadline = time.monotonic() + timeout
    while not ready():
        assert proc.poll() is None, f"the run ended before the kill point: {stderr(proc)[-2000:]}"
        assert time.monotonic() < deadline, "the kill point was never reached"
        time.sleep(0.05)
    os.killpg(proc.pid, sig)
    proc.wait(timeout=120)
    return stderr(proc)


def none_left(data: Path, within: float = 10.0) -> bool:
    """Whether, within ``within`` seconds, no process works on the data folder ``data`` any more
    (a command, its kernel, its workers: their environment names the folder)."""
    marker = f"DKRC_DATA_DIR={data}\0"
    deadline = time.monotonic() + within
    while own_processes(marker) and time.monotonic() < deadline:
        time.sleep(0.2)
    return not own_processes(marker)


def files(root: Path, pattern: str) -> list[Path]:
    return sorted(root.rglob(pattern)) if root.exists() else []


def without_progress(text: str) -> str:
    """A run's stderr without its progress lines (what it said besides)."""
    return "\n".join(line for line in text.splitlines() if " cells done, " not in line)


def untimed(obj):
    """A JSON record without its measured times (``*seconds*``, ``*_ms*``, ``written``): what two runs
    of the same work must agree on."""
    if isinstance(obj, dict):
        return {k: untimed(v) for k, v in obj.items() if "seconds" not in k and "_ms" not in k and k != "written"}
    if isinstance(obj, list):
        return [untimed(v) for v in obj]
    return obj
