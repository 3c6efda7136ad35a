"""A chapter on a Ray cluster (dkrc_lib.workers' "ray" engine): it trains and plays there, and its
models, choices, ledger and key equal those of a serial run (the pool's equal the serial run's:
``tests/test_workers.py``).

Chapter 8 in the quick profile trains every kind of model the book has (bilinear and linear lifts,
the paper's DDPG, SB3's PPO), chooses among candidates and plays games, all through
:func:`dkrc_lib.workers.run`. It runs serially from an empty data folder, and on the real local head
of ``conftest.ray_head`` by ``--address``, whose tasks share no folder with the driver (each works in
one of its own and sends its files back): first interrupted by Ctrl-C while its tasks run, then
again into the same data folder, to the end, one of its tasks' workers killed on the way.
"""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from conftest import head_nodes, own_processes, start_ray_head
from runs import untimed

CHAPTER = "08_lunar_lander"


def _running_tasks(marker: str) -> list[int]:
    """The Ray workers of the head of ``marker`` (its token's path) that run one of the engine's tasks."""
    running = []
    for pid in own_processes(marker):
        try:
            title = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")[0]
        except OSError:
            continue
        if title.startswith(b"ray::_ray_task"):
            running.append(pid)
    return running


def _kill_one_task(marker: str, stop: threading.Event, killed: list) -> None:
    """SIGKILL the first Ray worker of the head of ``marker`` that has run one of the engine's tasks
    for a second, once: Ray must run that task again."""
    seen: dict[int, float] = {}
    while not stop.is_set() and not killed:
        for pid in _running_tasks(marker):
            first = seen.setdefault(pid, time.monotonic())
            if time.monotonic() - first > 1.0:
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
                return
        time.sleep(0.1)


def _args(tmp_path: Path, engine: str, address: str | None) -> list:
    return [sys.executable, "-m", "dkrc_lib", "run", CHAPTER, "--profile", "quick", "--book-dir",
            str(tmp_path / engine / "book"), "--engine", engine] + (["--address", address] if address else [])


def _env(tmp_path: Path, engine: str, env: dict, log: str = "tasks") -> dict:
    return {**env, "DKRC_DATA_DIR": str(tmp_path / engine / "data"), "DKRC_TASK_LOG": str(tmp_path / engine / log)}


def _run(tmp_path: Path, engine: str, env: dict, address: str | None = None) -> Path:
    res = subprocess.run(_args(tmp_path, engine, address), capture_output=True, text=True, timeout=900,
                         env=_env(tmp_path, engine, env))
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-4000:]
    return tmp_path / engine


def _interrupt_while_tasks_run(tmp_path: Path, env: dict, address: str) -> None:
    """Ctrl-C (SIGINT to the command's process group) once one of the chapter's tasks has run on the
    head for a second: the driver cancels its tasks, their workers end, and it says what it kept."""
    marker = env["RAY_AUTH_TOKEN_PATH"]
    run = subprocess.Popen(_args(tmp_path, "ray", address), env=_env(tmp_path, "ray", env, "tasks-interrupted"),
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    first, deadline = None, time.monotonic() + 600
    while first is None or time.monotonic() - first < 1.0:
        assert run.poll() is None and time.monotonic() < deadline, "the run ended before a task ran a second"
        first = first or (time.monotonic() if _running_tasks(marker) else None)
        time.sleep(0.1)
    os.killpg(run.pid, signal.SIGINT)
    err = run.communicate(timeout=120)[1]
    assert run.returncode == 130 and "interrupted: the workers were stopped;" in err, err[-3000:]
    deadline = time.monotonic() + 30
    while _running_tasks(marker) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _running_tasks(marker) == [], "the head still runs the interrupted command's tasks"


def test_a_chapter_on_a_ray_cluster_trains_and_plays_there_as_a_serial_run_does(ray_head, tmp_path):
    """... also when one of its tasks' workers is killed while it runs (Ray runs the task again), and
    after an earlier run into the same data folder was interrupted by Ctrl-C while its tasks ran."""
    address, env = ray_head
    (node,) = head_nodes(address, env)
    serial = _run(tmp_path, "serial", env)
    _interrupt_while_tasks_run(tmp_path, env, address)  # the run below goes on from what it kept
    stop, killed = threading.Event(), []
    killer = threading.Thread(target=_kill_one_task, args=(env["RAY_AUTH_TOKEN_PATH"], stop, killed))
    killer.start()
    try:
        ray = _run(tmp_path, "ray", env, address)
    finally:
        stop.set()
        killer.join()
    assert killed, "no task's worker was killed: the run's tasks were all shorter than a second"

    # the Ray run's tasks ran on the head's node, the serial run's in its own process
    tasks = {run: [json.loads(line) for line in (run / "tasks").read_text().splitlines()] for run in (serial, ray)}
    assert len(tasks[ray]) == len(tasks[serial]) >= 10
    assert {t["node"] for t in tasks[ray]} == {node} and {t["node"] for t in tasks[serial]} == {"local"}
    assert any(t["fn"].endswith("evaluate_task") for t in tasks[ray])  # the chapter's trainings and games

    # the driver holds the models the tasks trained, the same bytes as the serial run's
    art = {run: run / "data" / "artifacts" / "quick" for run in (serial, ray)}
    models = sorted(p.name for p in art[serial].glob("*.safetensors"))
    assert len(models) >= 5 and sorted(p.name for p in art[ray].glob("*.safetensors")) == models
    for name in models:
        assert (art[ray] / name).read_bytes() == (art[serial] / name).read_bytes(), name
    records = sorted(p.name for p in art[serial].glob("*.json"))  # model records and choices
    assert sorted(p.name for p in art[ray].glob("*.json")) == records
    for name in records:
        assert untimed(json.loads((art[ray] / name).read_text())) == \
            untimed(json.loads((art[serial] / name).read_text())), name

    # the same verdicts on the same intervals
    def ledger(run):
        rows = json.loads((run / "data" / "results" / "quick" / "ledger" / f"{CHAPTER}.json").read_text())["rows"]
        return [(r["claim_id"], r["method"], r["verdict"], r["parts"], r["intervals"]) for r in rows]

    assert ledger(ray) == ledger(serial) and ledger(serial)

    # the chapter's key: the files it read (the driver notes the tasks' reads), the models' bytes among them
    def reads(run):
        stamp = json.loads((run / "book" / "_stamps" / f"{CHAPTER}.json").read_text())["inputs"]
        files = {str(Path(p).relative_to((run / "data").resolve())): h for p, h in stamp.pop("reads").items()}
        return stamp, sorted(files), {p: h for p, h in files.items() if p.endswith(".safetensors")}

    assert reads(ray) == reads(serial) and len(reads(serial)[2]) >= 5


def test_stopping_a_head_ends_its_own_processes_and_leaves_another_ray_running(ray_head):
    address, env = ray_head
    with start_ray_head() as (other, other_env, token):
        assert head_nodes(other, other_env) and own_processes(token)
    assert own_processes(token) == []  # the second head's processes are gone
    assert head_nodes(address, env)  # the session's head, a stand-in for a user's cluster, still answers
