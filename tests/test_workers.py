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
