"""The one worker pool (dkrc_lib.workers): fork or spawn, one torch thread per worker, serial results."""

import os

import pytest

from dkrc_lib import workers


def _square_with_pid(x):
    import torch

    return x * x, os.getpid(), torch.get_num_threads()


@pytest.mark.parametrize("start", workers.START_METHODS)
def test_the_pool_returns_the_serial_results_in_order_from_workers_with_one_thread(start):
    items = list(range(6))
    out = workers.run(_square_with_pid, items, workers=2, start=start)
    assert [r[0] for r in out] == [x * x for x in items]
    pids = {r[1] for r in out}
    assert os.getpid() not in pids and 1 <= len(pids) <= 2  # computed in the workers
    assert {r[2] for r in out} == {1}


def test_one_worker_or_one_item_runs_here():
    assert workers.run(_square_with_pid, [3], workers=2)[0][1] == os.getpid()
    assert {r[1] for r in workers.run(_square_with_pid, [1, 2], workers=1)} == {os.getpid()}


def test_forked_workers_inherit_the_items_as_they_are():
    class Unpicklable:
        def __init__(self):
            self.state = 41

        def __reduce__(self):
            raise TypeError("cannot be pickled")

    items = [Unpicklable(), Unpicklable()]
    items[1].state = 42
    assert workers.run(_state, items, workers=2, start="fork") == [41, 42]


def _state(obj):
    return obj.state


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        workers.run(_state, [], workers=0)
    with pytest.raises(ValueError, match="unknown start method 'thread'"):
        workers.run(_state, [], start="thread")


def test_the_engine_comes_from_the_environment_and_bad_values_are_refused(monkeypatch):
    monkeypatch.setenv(workers.ENGINE_ENV, "serial")
    assert {r[1] for r in workers.run(_square_with_pid, [1, 2, 3], workers=2)} == {os.getpid()}
    monkeypatch.setenv(workers.ENGINE_ENV, "cluster")
    with pytest.raises(workers.EngineError, match="unknown engine 'cluster'"):
        workers.run(_state, [])
    monkeypatch.setenv(workers.ENGINE_ENV, "pool")
    monkeypatch.setenv(workers.ADDRESS_ENV, "127.0.0.1:6379")
    with pytest.raises(workers.EngineError, match=r"needs \$DKRC_ENGINE=ray"):
        workers.run(_state, [])


def test_each_task_is_logged_with_where_it_ran(monkeypatch, tmp_path):
    import json

    log = tmp_path / "tasks.jsonl"
    monkeypatch.setenv(workers.TASK_LOG_ENV, str(log))
    workers.run(_square_with_pid, [1, 2, 3], workers=2)
    rows = [json.loads(line) for line in log.read_text().splitlines()]
    assert [r["item"] for r in rows] == [0, 1, 2] and {r["node"] for r in rows} == {"local"}
    assert rows[0]["fn"].endswith("_square_with_pid")


def test_the_snapshot_holds_the_generated_folders_and_its_key_follows_their_files(tmp_path):
    import io
    import tarfile

    (tmp_path / "artifacts" / "quick").mkdir(parents=True)
    (tmp_path / "results" / "quick").mkdir(parents=True)
    (tmp_path / "paper").mkdir()
    (tmp_path / "artifacts" / "quick" / "m.safetensors").write_bytes(b"weights")
    (tmp_path / "results" / "quick" / "r.json").write_text("{}")
    (tmp_path / "paper" / "values.json").write_text("{}")  # committed: not sent
    key, blob = workers.snapshot(tmp_path)
    with tarfile.open(fileobj=io.BytesIO(blob)) as tar:
        assert sorted(tar.getnames()) == ["artifacts/quick/m.safetensors", "results/quick/r.json"]
        assert tar.extractfile("artifacts/quick/m.safetensors").read() == b"weights"
    assert workers.snapshot(tmp_path)[0] == key
    (tmp_path / "results" / "quick" / "r.json").write_text('{"a": 1}')
    assert workers.snapshot(tmp_path)[0] != key


def _nested(x):
    return workers.run(_square_with_pid, [x, x + 1], workers=2)


@pytest.mark.parametrize("engine", ["serial", "pool"])
def test_a_tasks_own_calls_run_in_it_and_only_the_drivers_tasks_are_logged(monkeypatch, tmp_path, engine):
    log = tmp_path / "tasks.jsonl"
    monkeypatch.setenv(workers.TASK_LOG_ENV, str(log))
    monkeypatch.setenv(workers.ENGINE_ENV, engine)
    out = workers.run(_nested, [1, 5], workers=2)
    assert [[r[0] for r in o] for o in out] == [[1, 4], [25, 36]]
    assert all(len({r[1] for r in o}) == 1 for o in out)  # each task's inner items: in its process
    assert len(log.read_text().splitlines()) == 2
