"""Running ``python -m dkrc_lib`` as a user would and killing it at a chosen point: the helpers of the
fault tests (``tests/test_resume.py``, ``tests/test_engine_ray.py``, ``tests/test_notebooks.py``'s killed
HTML build), and what two runs of a chapter must agree on."""

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from conftest import own_processes
from dkrc_lib.paths import REPO_ROOT


FAULTED = "05_ddpg"
"""The chapter the fault tests interrupt, kill and run again, on the worker pool and on a Ray cluster:
it trains models side by side (the paper's DDPG on two training seeds, SB3's DDPG) and plays
evaluation games (kept in the evaluation cache). It is the cheapest chapter that does both."""


def start(args: list, data: Path, env: dict | None = None) -> subprocess.Popen:
    """``python -m dkrc_lib ARGS`` in a process group of its own, its stderr in a file (``.log``);
    ``env``: the environment (default: this process's), its data folder set to ``data``."""
    log = tempfile.TemporaryFile("w+")
    proc = subprocess.Popen([sys.executable, "-m", "dkrc_lib", *args], cwd=REPO_ROOT,
                            env={**(os.environ if env is None else env), "DKRC_DATA_DIR": str(data)},
                            start_new_session=True, stdout=subprocess.DEVNULL, stderr=log, text=True)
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


def chapters_root(tmp_path_factory) -> Path:
    """The folder (``data``, ``book``) of ``tests/test_notebooks.py``'s run of every quick chapter,
    the same for every process of this session: the fault tests' uninterrupted run of
    :data:`FAULTED` is that run's (``conftest.uninterrupted_run``). ``started`` and ``ended`` mark
    its course."""
    base = tmp_path_factory.getbasetemp()
    return (base.parent if "PYTEST_XDIST_WORKER" in os.environ else base) / "chapters-run"


def outcome(run: Path) -> dict:
    """What a run of :data:`FAULTED` into ``run/data`` and ``run/book`` must agree on with another: the
    models (bytes) and model records it read, the evaluations of the data folder and its ledger rows
    (without times), and its page's key (the files it read, relative to the data folder, the models'
    bytes among them); ``unread``: the data folder's artifacts it did not read (another chapter's)."""
    data = run / "data"
    quick = data / "results" / "quick"
    rows = json.loads((quick / "ledger" / f"{FAULTED}.json").read_text())["rows"]
    stamp = json.loads((run / "book" / "_stamps" / f"{FAULTED}.json").read_text())["inputs"]
    reads = {str(Path(p).relative_to(data.resolve())): h for p, h in stamp.pop("reads").items()}
    read = {Path(p).name for p in reads}
    artifacts = files(data / "artifacts", "*.safetensors") + files(data / "artifacts", "*.json")
    return {
        "models": {p.name: p.read_bytes() for p in artifacts if p.suffix == ".safetensors" and p.name in read},
        "records": {p.name: untimed(json.loads(p.read_text())) for p in artifacts
                    if p.suffix == ".json" and p.name in read},
        "evaluations": {p.name: untimed(json.loads(p.read_text())["result"])  # its key hashes model records,
                        for p in files(quick / "evaluations", "*.json")},  # whose training times differ
        "ledger": [(r["claim_id"], r["method"], r["verdict"], r["parts"], r["intervals"]) for r in rows],
        "key": (stamp, sorted(reads), {p: h for p, h in reads.items() if p.endswith(".safetensors")}),
        "unread": sorted(p.name for p in artifacts if p.name not in read),
    }


def differences(run: dict, uninterrupted: dict) -> list[str]:
    """The parts of ``run``'s :func:`outcome` (a run of :data:`FAULTED` alone) that differ from the
    uninterrupted run's (of every chapter: its data folder holds other chapters' files too): models,
    records and ledger equal (and none empty); every evaluation ``run`` wrote equal to the one of
    the same name there; no artifact ``run`` did not read. (Not the key: a run that found games
    played by the one before it read them, and its key names them.)"""
    differ = [part for part in ("models", "records", "ledger") if not run[part] or run[part] != uninterrupted[part]]
    played = run["evaluations"]
    if not played or {name: uninterrupted["evaluations"].get(name) for name in played} != played:
        differ.append("evaluations")
    return differ + (["unread"] if run["unread"] else [])


def run_args(book: Path, *more: str) -> list:
    return ["run", FAULTED, "--profile", "quick", "--book-dir", str(book), *more]
