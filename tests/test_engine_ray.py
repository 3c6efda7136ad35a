"""A chapter on a Ray cluster (dkrc_lib.workers' "ray" engine): it trains and plays there, and its
models, evaluations, ledger and key equal those of a run on the worker pool (the pool's equal the
serial run's: ``tests/test_workers.py``).

The fault tests' chapter (``runs.FAULTED``, chapter 5 in the quick profile) trains the paper's DDPG
and SB3's DDPG side by side and plays its evaluation games, all through
:func:`dkrc_lib.workers.run`. It runs on the real local head of ``conftest.ray_head`` by
``--address``, whose tasks share no folder with the driver (each works in one of its own and sends
its files back): first interrupted by Ctrl-C while its tasks train, then again into the same data
folder, to the end, the worker of one of its games killed on the way. The run it must equal is
``conftest.uninterrupted_run`` (the resume test's too: the pool's run of every quick chapter).
"""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from conftest import head_nodes, own_processes, start_ray_head
from dkrc_lib import comparison, trained
from runs import differences, files, outcome, run_args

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


def _kill_a_game(marker: str, ready, stop: threading.Event, killed: list) -> None:
    """Once ``ready()`` holds (every model trained: what the tasks do now is play), SIGKILL the first
    Ray worker of the head of ``marker`` seen running one of the engine's tasks, once: Ray must run
    that task again."""
    while not stop.is_set() and not ready():
        time.sleep(0.05)
    while not stop.is_set() and not killed:
        for pid in _running_tasks(marker):
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)
            return
        time.sleep(0.02)


def _ray_run(run: Path, env: dict, address: str, log: str) -> list:
    return [sys.executable, "-m", "dkrc_lib", *run_args(run / "book", "--engine", "ray", "--address", address)], \
        {**env, "DKRC_DATA_DIR": str(run / "data"), "DKRC_TASK_LOG": str(run / log)}


def _interrupt_while_tasks_run(run: Path, env: dict, address: str) -> None:
    """Ctrl-C (SIGINT to the command's process group) once one of the chapter's tasks has run on the
    head for a second: the driver cancels its tasks, their workers end, and it says what it kept."""
    marker = env["RAY_AUTH_TOKEN_PATH"]
    args, run_env = _ray_run(run, env, address, "tasks-interrupted")
    proc = subprocess.Popen(args, env=run_env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    first, deadline = None, time.monotonic() + 600
    while first is None or time.monotonic() - first < 1.0:
        assert proc.poll() is None and time.monotonic() < deadline, "the run ended before a task ran a second"
        first = first or (time.monotonic() if _running_tasks(marker) else None)
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGINT)
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 130 and "interrupted: the workers were stopped;" in err, err[-3000:]
    deadline = time.monotonic() + 30
    while _running_tasks(marker) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _running_tasks(marker) == [], "the head still runs the interrupted command's tasks"


@pytest.mark.xdist_group("faulted-chapter")
def test_a_chapter_on_a_ray_cluster_trains_and_plays_there_as_a_pool_run_does(ray_head, uninterrupted_run,
                                                                              tmp_path):
    """... also when the worker of one of its games is killed while it plays (Ray runs the task
    again), and after an earlier run into the same data folder was interrupted by Ctrl-C while its
    tasks trained."""
    address, env = ray_head
    (node,) = head_nodes(address, env)
    _interrupt_while_tasks_run(tmp_path, env, address)  # the run below goes on from what it kept
    pool = outcome(uninterrupted_run())
    stop, killed = threading.Event(), []
    killer = threading.Thread(target=_kill_a_game, args=(
        env["RAY_AUTH_TOKEN_PATH"],
        lambda: len(files(tmp_path / "data" / "artifacts", "*.safetensors")) >= len(pool["models"]), stop, killed))
    killer.start()
    try:
        args, run_env = _ray_run(tmp_path, env, address, "tasks")
        res = subprocess.run(args, capture_output=True, text=True, timeout=900, env=run_env)
        assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-4000:]
    finally:
        stop.set()
        killer.join()
    assert killed, "no game's worker was killed: the run's games ended before one was seen"

    # the Ray run's tasks, its trainings and its games, ran on the head's node (a pool's run in its
    # own processes: tests/test_workers.py)
    tasks = [json.loads(line) for line in (tmp_path / "tasks").read_text().splitlines()]
    assert {t["node"] for t in tasks} == {node}
    assert {t["fn"] for t in tasks} == {f"{fn.__module__}.{fn.__qualname__}"
                                        for fn in (trained._train_one, comparison._evaluate_job)}

    # the driver holds the models the tasks trained (the same bytes as the pool run's), their
    # records, the games they played; the same verdicts on the same intervals; the same key
    assert len(pool["models"]) >= 3 and len(pool["evaluations"]) >= 2
    on_ray = outcome(tmp_path)
    assert differences(on_ray, pool) == [] and on_ray["key"] == pool["key"]


def test_stopping_a_head_ends_its_own_processes_and_leaves_another_ray_running(ray_head):
    address, env = ray_head
    with start_ray_head() as (other, other_env, token):
        assert head_nodes(other, other_env) and own_processes(token)
    assert own_processes(token) == []  # the second head's processes are gone
    assert head_nodes(address, env)  # the session's head, a stand-in for a user's cluster, still answers
