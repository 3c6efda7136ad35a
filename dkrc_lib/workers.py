"""One worker pool for the library's side-by-side work: trainings, evaluations, a chapter's games.

:func:`run` computes ``[fn(item) for item in items]`` in ``workers`` processes, each with one torch
thread (two workers with two threads each would oversubscribe two cores). The items are handed to
each worker once, when it starts: under ``"fork"`` (the default) a worker inherits them without a
copy, so loaded controllers (their solvers' warm starts included) reach it exactly as they are in
the caller; under ``"spawn"`` they are pickled. Each task then names an item by its index. Results
come back in the order of ``items``; with one worker, one item, or inside a Ray driver (whose
connections do not survive a fork) the work runs serially in this process.
"""

from __future__ import annotations

import sys
from typing import Callable, Sequence

from .config import check_choice, check_int
from .learn.nets import one_torch_thread

__all__ = ["START_METHODS", "run"]

START_METHODS = ("fork", "spawn")

_ITEMS: tuple = (None, ())
"""In a worker process only: the pool's function and items, set by the worker's initializer."""


def _start_worker(fn: Callable, items: Sequence) -> None:
    global _ITEMS
    one_torch_thread()
    _ITEMS = (fn, items)


def _task(i: int):
    fn, items = _ITEMS
    return fn(items[i])


def _in_ray_driver() -> bool:
    ray = sys.modules.get("ray")
    return ray is not None and ray.is_initialized()


def run(fn: Callable, items: Sequence, workers: int = 2, start: str = "fork") -> list:
    """``[fn(item) for item in items]``, computed in ``workers`` processes side by side.

    ``fn`` must be a module-level function under ``"spawn"`` (it is pickled, with the items).
    Each item's work must be deterministic and independent of the others' for the results to
    equal a serial run's.

    Raises
    ------
    ValueError
        For a bad ``workers`` or an unknown start method.
    """
    import concurrent.futures as cf
    import multiprocessing as mp

    workers = check_int("workers", workers)
    check_choice("start method", start, START_METHODS)
    items = list(items)
    if workers <= 1 or len(items) <= 1 or _in_ray_driver():
        return [fn(item) for item in items]
    with cf.ProcessPoolExecutor(max_workers=min(workers, len(items)), mp_context=mp.get_context(start),
                                initializer=_start_worker, initargs=(fn, items)) as pool:
        return list(pool.map(_task, range(len(items))))
