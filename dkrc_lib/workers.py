"""One executor for the library's side-by-side work: trainings, evaluations, a chapter's games.

:func:`run` computes ``[fn(item) for item in items]`` on one of three engines (:data:`ENGINES`),
chosen by ``$DKRC_ENGINE`` (``python -m dkrc_lib run --engine``, ``make book ENGINE=...``):

* ``"pool"`` (the default): ``workers`` processes on this machine, each with one torch thread (two
  workers with two threads each would oversubscribe two cores). The items are handed to each worker
  once, when it starts: under ``"fork"`` (the default) a worker inherits them without a copy, so
  loaded controllers (their solvers' warm starts included) reach it exactly as they are in the
  caller; under ``"spawn"`` they are pickled. Each task then names an item by its index.
* ``"serial"``: in this process, one item after the other.
* ``"ray"``: one Ray task of one CPU per item, on a local Ray instance or on the cluster at
  ``$DKRC_RAY_ADDRESS`` (``--address``; else ``$RAY_ADDRESS``). The nodes share no filesystem
  with the driver: the driver's generated data (``artifacts/`` and ``results/``) travel once per
  call as one object (:func:`snapshot`), each node unpacks it once (into its temporary folder,
  keeping the copies used in the last ten minutes), and each task works in a data folder of its
  own (:func:`~dkrc_lib.paths.data_root`) linked to that copy. A task returns its
  result, the files it wrote (the driver writes them, atomically, where a serial run would have)
  and the files it read (the driver notes them in the chapter's read log, so that the chapter's
  key is a serial run's, :mod:`dkrc_lib.reads`). The items and ``fn`` are pickled (cloudpickle):
  an MPC travels without its OSQP solver and sets up a new one, as it does at the start of every
  game (:meth:`dkrc_lib.control.mpc.MPC.__getstate__`), so a copy plays its games as it would.

Results come back in the order of ``items`` on every engine, and each item's work is
deterministic, so the three give the same numbers. Inside a task (of the pool or of Ray), or a
driver that another module connected to Ray (a :mod:`dkrc_lib.sweep`), the work runs serially in
that process. Where each of the driver's tasks ran is appended to ``$DKRC_TASK_LOG`` when it is
set (one JSON line per task).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import shutil
import signal
import sys
import tarfile
import tempfile
import time
from pathlib import Path
from typing import Callable, Sequence

from .config import RunError, check_choice, check_count, machine_memory

__all__ = ["ENGINES", "ENGINE_ENV", "ADDRESS_ENV", "TASK_LOG_ENV", "START_METHODS", "RAY_RETRIES", "EngineError",
           "engine", "max_workers", "run", "init_ray", "check_reachable", "snapshot"]

ENGINES = ("pool", "serial", "ray")
ENGINE_ENV = "DKRC_ENGINE"
"""Environment variable naming the engine of :func:`run` (default ``"pool"``)."""
ADDRESS_ENV = "DKRC_RAY_ADDRESS"
"""Environment variable with the address ``HOST:PORT`` of the Ray cluster of the ``"ray"`` engine."""
TASK_LOG_ENV = "DKRC_TASK_LOG"
"""Environment variable naming a file to which :func:`run` appends where each task ran."""
START_METHODS = ("fork", "spawn")
WORKER_BYTES = 2**30
"""About what one worker process of the pool holds (torch, a controller, its games): the pool takes
at most as many workers as the machine has GiB of memory."""
RAY_RETRIES = 3
"""How many times the "ray" engine runs a task again whose worker died (a killed process, a lost
node): each item's work is deterministic, so a task run again returns what it would have."""
_GENERATED = ("artifacts", "results")
"""The generated folders of the data folder that the ``"ray"`` engine sends to its tasks."""

_ITEMS: tuple = (None, ())
"""In a worker process only: the pool's function and items, set by the worker's initializer."""
_IN_TASK = False
"""Whether this process runs a task now (a worker of the pool, or a serial run's item): its own
calls of :func:`run` are serial."""
_CONNECTED = False
"""Whether this module connected this process to Ray (it is then the driver of the "ray" engine)."""
_SNAPSHOT: dict = {}
"""The driver's last :func:`snapshot` (its key and object reference)."""


class EngineError(RunError):
    """The engine is unknown, or Ray could not be reached."""


def engine() -> tuple[str, str | None]:
    """The engine named by ``$DKRC_ENGINE`` and the cluster address of ``$DKRC_RAY_ADDRESS``.

    Raises
    ------
    EngineError
        For an unknown engine, or an address without the ``"ray"`` engine.
    """
    name = os.environ.get(ENGINE_ENV) or "pool"
    if name not in ENGINES:
        raise EngineError(f"unknown engine {name!r} in ${ENGINE_ENV}: expected one of {', '.join(ENGINES)}")
    address = os.environ.get(ADDRESS_ENV) or None
    if address is not None and name != "ray":
        raise EngineError(f"${ADDRESS_ENV} needs ${ENGINE_ENV}=ray (it is {name!r})")
    return name, address


def max_workers() -> int:
    """The most workers the pool takes on this machine (a GiB of memory each, at least 2)."""
    return max(2, machine_memory() // WORKER_BYTES)


def _start_worker(fn: Callable, items: Sequence) -> None:
    global _ITEMS, _IN_TASK
    from .learn.nets import one_torch_thread

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the caller's to handle: it stops the pool
    _die_with_parent()
    one_torch_thread()
    _ITEMS, _IN_TASK = (fn, items), True


def _die_with_parent() -> None:
    """On Linux, have this worker killed when the process that started it dies (a killed build
    leaves no worker training on)."""
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass


def _task(i: int):
    fn, items = _ITEMS
    return fn(items[i])


def _inside_a_task() -> bool:
    """This process is a worker of the pool, a Ray task, or a driver that another module connected
    to Ray (a sweep)."""
    ray = sys.modules.get("ray")
    return _IN_TASK or (ray is not None and ray.is_initialized() and not _CONNECTED)


def _serially(fn: Callable, items: list) -> list:
    """The items' work in this process, each as a task (its own calls of :func:`run` run in it)."""
    global _IN_TASK
    _IN_TASK = True
    try:
        return [fn(item) for item in items]
    finally:
        _IN_TASK = False


def _log_tasks(fn: Callable, nodes: list[str]) -> None:
    log = os.environ.get(TASK_LOG_ENV)
    if not log:
        return
    name = f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', repr(fn))}"
    with open(log, "a", encoding="utf-8") as fh:
        for i, node in enumerate(nodes):
            fh.write(json.dumps({"fn": name, "item": i, "node": node}) + "\n")


def run(fn: Callable, items: Sequence, workers: int = 2, start: str = "fork") -> list:
    """``[fn(item) for item in items]``, computed by the engine of :func:`engine`.

    ``workers`` and ``start`` are the pool's (the Ray engine runs as many tasks at once as the
    cluster has CPUs). ``fn`` must be a module-level function under ``"spawn"`` (it is pickled,
    with the items). Each item's work must be deterministic and independent of the others' for
    the results to equal a serial run's.

    Raises
    ------
    ValueError
        For a bad ``workers`` or an unknown start method.
    EngineError
        For an unknown engine, or a Ray cluster that cannot be reached.
    """
    import concurrent.futures as cf
    import multiprocessing as mp

    workers = check_count("workers", workers, maximum=max_workers())
    check_choice("start method", start, START_METHODS)
    name, address = engine()
    items = list(items)
    if _inside_a_task() or not items:  # a task's own calls run in it, unlogged
        return [fn(item) for item in items]
    if name == "ray":
        return _run_on_ray(fn, items, address)
    if name == "serial" or workers <= 1 or len(items) <= 1:
        out = _serially(fn, items)
    else:
        pool = cf.ProcessPoolExecutor(max_workers=min(workers, len(items)), mp_context=mp.get_context(start),
                                      initializer=_start_worker, initargs=(fn, items))
        try:
            out = list(pool.map(_task, range(len(items))))
        except BaseException:  # Ctrl-C, or an item's error: the other items' work stops too
            _stop_pool(pool)
            raise
        pool.shutdown()
    _log_tasks(fn, ["local"] * len(items))
    return out


def _stop_pool(pool) -> None:
    """Stop a pool's workers now (what they finished is on disk: every write is atomic)."""
    processes = list(getattr(pool, "_processes", {}).values())  # the executor has no public kill
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.kill()
    for process in processes:
        process.join(timeout=10)


# -- the Ray engine --------------------------------------------------------------------------


def init_ray(address: str | None) -> None:
    """``ray.init`` on the cluster at ``address`` (else ``$RAY_ADDRESS`` or a local instance), its
    tasks on one OpenMP thread and on the driver's numeric paths (:func:`dkrc_lib.numerics.environment`);
    an address where nothing listens is refused at once.

    Raises
    ------
    EngineError
        If Ray cannot be started or reached.
    """
    import ray

    from .numerics import environment

    if address is not None:
        check_reachable(address)
    try:
        ray.init(address=address, include_dashboard=False, log_to_driver=False, configure_logging=False,
                 runtime_env={"env_vars": {"OMP_NUM_THREADS": "1", **environment()}})
    except Exception as err:  # Ray raises many kinds (connection, authentication, ...)
        where = f"the Ray cluster at {address}" if address else "Ray (RAY_ADDRESS or a local instance)"
        first = str(err).splitlines()[0] if str(err) else ""
        raise EngineError(f"could not start or reach {where}: {type(err).__name__}: {first}") from None


def _connect(address: str | None) -> None:
    """Connect this process to Ray once, as the driver of the "ray" engine."""
    global _CONNECTED
    import ray

    if not (_CONNECTED and ray.is_initialized()):
        init_ray(address)
        _CONNECTED = True


def check_reachable(address: str, timeout: float = 5.0) -> None:
    """Refuse quickly an address where nothing listens (Ray itself retries for minutes).

    Raises
    ------
    EngineError
        If ``address`` is not ``HOST:PORT`` or nothing answers there.
    """
    import socket

    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit():
        raise EngineError(f"a Ray address is HOST:PORT, got {address!r}")
    try:
        with socket.create_connection((host.strip("[]") or "127.0.0.1", int(port)), timeout=timeout):
            pass
    except OSError as err:
        raise EngineError(f"could not reach the Ray cluster at {address}: nothing answers there ({err})") from None


def _inventory(root: Path) -> tuple[list[Path], str]:
    """The generated files under ``root`` (its ``artifacts/`` and ``results/``) and their key (a
    hash of their names, sizes and modification times)."""
    files = sorted(p for sub in _GENERATED for p in (root / sub).rglob("*") if p.is_file())
    stats = [(str(p.relative_to(root)), p.stat().st_size, p.stat().st_mtime_ns) for p in files]
    return files, hashlib.sha256(json.dumps(stats).encode()).hexdigest()[:16]


def _tar(root: Path, files: list[Path]) -> bytes:
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w") as tar:
        for path in files:
            tar.add(path, arcname=str(path.relative_to(root)), recursive=False)
    return buffer.getvalue()


def snapshot(root: Path) -> tuple[str, bytes]:
    """The generated data under ``root`` as one uncompressed tar, and its key (:func:`_inventory`)."""
    files, key = _inventory(root)
    return key, _tar(root, files)


def _snapshot_ref(root: Path):
    """The driver's data as a Ray object, put again only when a file changed."""
    import ray

    files, key = _inventory(root)
    if _SNAPSHOT.get("key") != key:
        _SNAPSHOT.clear()
        _SNAPSHOT.update(key=key, ref=ray.put(_tar(root, files)))
    return _SNAPSHOT["key"], _SNAPSHOT["ref"]


def _stamp(path: Path) -> tuple[int, int, int]:
    st = path.stat()
    return st.st_ino, st.st_mtime_ns, st.st_size


def _node_copy(key: str, holder: list, keep_seconds: float = 600.0) -> Path:
    """This node's unpacked copy of the snapshot ``key`` (unpacked by the first task that needs it).

    Each task marks the copy it uses; a node keeps the copies used in the last ``keep_seconds``
    and removes the others when it unpacks a new one (a driver's next call has new data)."""
    import ray

    base = Path(tempfile.gettempdir()) / "dkrc-snapshots"
    target = base / key
    if not target.is_dir():
        base.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{key}-", dir=base))
        with tarfile.open(fileobj=io.BytesIO(ray.get(holder[0])), mode="r") as tar:
            tar.extractall(tmp, filter="data")
        try:
            os.rename(tmp, target)  # atomic: another task of this node may have unpacked it meanwhile
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)
        cutoff = time.time() - keep_seconds
        for old in base.iterdir():
            try:
                if old.name != key and not old.name.startswith(".") and old.stat().st_mtime < cutoff:
                    shutil.rmtree(old, ignore_errors=True)
            except FileNotFoundError:  # another task removed it
                pass
    os.utime(target)  # in use
    return target


def _ray_task(fn: Callable, item, key: str, holder: list):
    """One item's work on a Ray node, in a data folder of its own linked to the node's copy of the
    driver's data; returns the result, the files written (relative path -> bytes), the files read
    (relative to the data folder where they lie in it) and the node."""
    import ray

    from .learn.nets import one_torch_thread
    from .paths import data_root
    from .reads import collect_reads

    one_torch_thread()
    source = _node_copy(key, holder)
    with tempfile.TemporaryDirectory(prefix="dkrc-task-") as tmp:
        root = Path(tmp) / "data"
        shutil.copytree(source, root, copy_function=os.link)  # hard links: no copy of the bytes
        before = {p: _stamp(p) for p in _inventory(root)[0]}
        with data_root(root), collect_reads(root) as reads:
            result = fn(item)
        written = {str(p.relative_to(root)): p.read_bytes() for p in _inventory(root)[0]
                   if before.get(p) != _stamp(p)}  # new, replaced (an atomic write) or changed
    return result, written, reads, ray.get_runtime_context().get_node_id()


def _run_on_ray(fn: Callable, items: list, address: str | None) -> list:
    import ray

    from .paths import data_dir

    _connect(address)
    root = data_dir()
    key, ref = _snapshot_ref(root)
    remote = ray.remote(num_cpus=1, max_retries=RAY_RETRIES)(_ray_task)
    fn_ref = ray.put(fn)
    pending = {remote.remote(fn_ref, item, key, [ref]): i for i, item in enumerate(items)}
    out: list = [None] * len(items)
    nodes: list = [None] * len(items)
    try:
        _gather(pending, out, nodes, root)
    except BaseException:  # Ctrl-C, or a task's error: the other tasks stop too
        for other in pending:
            ray.cancel(other, force=True)
        raise
    _log_tasks(fn, nodes)
    return out


def _gather(pending: dict, out: list, nodes: list, root: Path) -> None:
    """Wait for the Ray tasks ``pending`` (object reference -> item index); write the files each
    returns, note its reads, keep its result and node."""
    import ray

    from .artifacts import atomic_write_bytes
    from .reads import record_read

    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        i = pending.pop(ready[0])
        try:
            result, written, reads, node = ray.get(ready[0])
        except ray.exceptions.RayTaskError as err:
            raise err.as_instanceof_cause() from None  # the task's own error, as a serial run raises it
        for rel, blob in written.items():
            atomic_write_bytes(root / rel, blob)
        record_read(*(root / rel if not Path(rel).is_absolute() else Path(rel) for rel in reads))
        out[i], nodes[i] = result, node
