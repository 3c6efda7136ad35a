"""Shared fixtures: fixed seeds for every test, a private data folder, a tiny run profile, a Ray head."""

import dkrc_lib  # noqa: F401  (first: it pins the numeric libraries' paths before they load)
from dkrc_lib import numerics
from dkrc_lib.book import kernel

kernel.skip_unused_imports()  # the tests' processes run chapters and builds, as the command line does

import contextlib
import os
import random
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    # started in the background of a non-interactive shell (``make test &`` in a script): the fault
    # tests' Ctrl-C would reach commands that inherit SIGINT ignored; a handler here is the default
    # in every program this process starts
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture(scope="session", autouse=True)
def _own_data_folder(tmp_path_factory):
    """Every test of a process runs, unless it names its own, in this process's data folder: never in
    the repository's ``data/`` (whose lock a running build holds, and which the tests of another
    process would share) nor in a folder, an engine or a cluster the user's environment names."""
    mp = pytest.MonkeyPatch()
    for name in [n for n in os.environ if n.startswith("DKRC_") and n != numerics.MODE_ENV]:  # read at import
        mp.delenv(name)
    mp.setenv("DKRC_DATA_DIR", str(tmp_path_factory.mktemp("data")))
    yield
    mp.undo()


@pytest.fixture(autouse=True)
def _fixed_seeds():
    random.seed(0)
    np.random.seed(0)
    try:
        import torch
    except ImportError:  # pragma: no cover
        pass
    else:
        torch.manual_seed(0)
    yield


@pytest.fixture
def data_dir(tmp_path, monkeypatch):
    """Send generated artifacts and results to a fresh temporary folder."""
    monkeypatch.setenv("DKRC_DATA_DIR", str(tmp_path / "data"))
    return tmp_path / "data"


@pytest.fixture
def tiny_profile(monkeypatch, data_dir):
    """A profile smaller than "quick", registered as "tiny" for this test only (CleanRL-sized budgets).

    Artifacts go to the test's private data folder.
    """
    from dkrc_lib import profiles

    tiny = profiles.get_profile("quick").replace(
        name="tiny", description="unit tests", dkrc_transitions=200, dkrc_epochs=1,
        ddpg_steps=100, sb3_steps=64, n_eval_episodes=1, dp_grid=(21, 11), dp_actions=5,
        dp_policy_actions=9, episode_steps=20,
    )
    monkeypatch.setitem(profiles.PROFILES, "tiny", tiny)
    return tiny


RAY = Path(sys.executable).with_name("ray")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def own_processes(marker: str) -> list[int]:
    """The processes whose environment holds ``marker`` (this session's token path): the head's
    processes and its workers, and no other Ray on the machine."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and int(entry.name) != os.getpid():
            try:
                if marker.encode() in (entry / "environ").read_bytes():
                    found.append(int(entry.name))
            except OSError:  # gone, or not ours to read
                pass
    return found


def _stop(pids: list[int], sig: int) -> None:
    for pid in pids:
        try:
            os.kill(pid, sig)
        except ProcessLookupError:
            pass


@contextlib.contextmanager
def start_ray_head():
    """A local Ray head (``ray start --head --block``) on a free port, with an authentication token
    and a temporary folder of its own. On leaving the block, the processes it started, and only
    those (found by the token's path in their environment), are stopped: another Ray on the machine,
    a user's own cluster included, keeps running. Yields its address, the environment that reaches
    it and the token's path."""
    root = Path(tempfile.mkdtemp(prefix="dkrc-ray-", dir="/tmp"))  # short: Ray's socket paths
    token = root / "ray_token"
    token.write_text(secrets.token_hex(32))
    # the head and its workers get no test's data folder (DKRC_*): they are found by the token alone
    env = {**{k: v for k, v in os.environ.items() if not k.startswith("DKRC_")}, "RAY_AUTH_TOKEN_PATH": str(token)}
    port = free_port()
    log = open(root / "head.log", "w")
    head = subprocess.Popen([str(RAY), "start", "--head", "--block", f"--port={port}", "--num-cpus=2",
                             "--include-dashboard=false", "--disable-usage-stats", f"--temp-dir={root / 'ray'}"],
                            env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while True:
            assert head.poll() is None, (root / "head.log").read_text()[-3000:]
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                assert time.monotonic() < deadline, "the Ray head did not start in 300 s"
                time.sleep(0.5)
        yield f"127.0.0.1:{port}", env, str(token)
    finally:
        _stop(own_processes(str(token)), signal.SIGTERM)
        deadline = time.monotonic() + 5
        while own_processes(str(token)) and time.monotonic() < deadline:
            time.sleep(0.5)
        _stop(own_processes(str(token)), signal.SIGKILL)
        head.wait(timeout=60)
        log.close()
        shutil.rmtree(root, ignore_errors=True)


@pytest.fixture(scope="session")
def ray_head():
    """One Ray head (:func:`start_ray_head`) for the whole session (its start costs seconds), stopped
    afterwards, also when a test fails. Yields its address and the environment that reaches it."""
    with start_ray_head() as (address, env, _):
        yield address, env


def head_nodes(address: str, env: dict) -> list[str]:
    """The ids of the live nodes of the Ray cluster at ``address``."""
    nodes = subprocess.run(
        [sys.executable, "-c", f"import ray; ray.init(address={address!r}, log_to_driver=False); "
                               "print(' '.join(n['NodeID'] for n in ray.nodes() if n['Alive']))"],
        capture_output=True, text=True, env=env, timeout=300)
    assert nodes.returncode == 0, nodes.stderr
    return nodes.stdout.split()


@pytest.fixture(scope="session")
def uninterrupted_run(request, tmp_path_factory):
    """An uninterrupted quick run of the fault tests' chapter (``runs.FAULTED``) from an empty data
    folder: what the interrupted, killed and resumed runs of ``tests/test_resume.py`` and
    ``tests/test_engine_ray.py`` must end with (both run in its process: their ``xdist_group``). Call
    the fixture's value for its folder (``data`` and ``book``), which waits for its end.

    It is the run of every chapter that ``tests/test_notebooks.py`` makes in another process of the
    session (``runs.chapters_root``; the chapter builds on none), when that run has started by the
    time this fixture is set up (within 30 s, when the session has that test) and runs the chapter;
    otherwise, a ``python -m
    dkrc_lib run`` of the chapter alone on the worker pool, started then (or when that run ends
    without it) and running beside the tests."""
    import runs

    chapters = runs.chapters_root(tmp_path_factory)
    own = {}

    def start_own() -> None:
        root = tmp_path_factory.mktemp("uninterrupted")
        own["root"], own["proc"] = root, runs.start(runs.run_args(root / "book"), root / "data")

    chapters_selected = any(item.nodeid.startswith("tests/test_notebooks.py::test_chapter_executes[")
                            for item in request.session.items)
    deadline = time.monotonic() + (30 if chapters_selected else 0)  # no wait for a run never started
    while not (chapters / "started").exists() and time.monotonic() < deadline:
        time.sleep(0.5)
    if not (chapters / "started").exists():
        start_own()

    def finished() -> Path:
        if not own:
            stamp, deadline = chapters / "book" / "_stamps" / f"{runs.FAULTED}.json", time.monotonic() + 900
            while not stamp.exists() and not (chapters / "ended").exists():
                assert time.monotonic() < deadline, f"the chapters' run did not run {runs.FAULTED} in 900 s"
                time.sleep(0.5)
            if stamp.exists():
                return chapters
            start_own()  # the chapters' run stopped before it
        assert own["proc"].wait(timeout=900) == 0, runs.without_progress(runs.stderr(own["proc"]))[-3000:]
        return own["root"]

    yield finished
    if own and own["proc"].poll() is None:  # a test failed before it waited
        os.killpg(own["proc"].pid, signal.SIGKILL)
        own["proc"].wait()
