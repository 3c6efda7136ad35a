"""The read log: which files and which of the library's modules a running chapter used.

A chapter's page is made again only when something it used changed (:mod:`dkrc_lib.book.inputs`).
While the pipeline runs a chapter, ``$DKRC_READS_LOG`` names a file in which the chapter's kernel
lists what it read: the registry notes the artifacts of the models it loads or trains
(:func:`record_read`), and the pipeline's last cell notes the modules the kernel imported
(:func:`record_modules`). Outside a pipeline run nothing is written. A Ray task of the chapter
(:mod:`dkrc_lib.workers`) reads in a data folder of its own: there :func:`collect_reads` gathers
what it reads, and the driver notes the same files of its own data folder.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import sys
from pathlib import Path

from .paths import in_data_root

__all__ = ["READS_ENV", "MODULE_PREFIX", "record_read", "collect_reads", "record_modules", "reads_of",
           "modules_of"]

READS_ENV = "DKRC_READS_LOG"
"""Environment variable naming the file in which a running chapter lists what it reads."""
MODULE_PREFIX = "module "
"""A log line that names a module of the library, not a file."""


_SINK: contextvars.ContextVar[tuple[Path, list] | None] = contextvars.ContextVar("dkrc_reads", default=None)


@contextlib.contextmanager
def collect_reads(root: str | os.PathLike):
    """Within the block, :func:`record_read` lists the files in the list it yields instead of the
    log: relative to ``root`` where they lie in it, else absolute."""
    sink = (Path(root).resolve(), [])
    token = _SINK.set(sink)
    try:
        yield sink[1]
    finally:
        _SINK.reset(token)


def _log() -> str | None:
    log = os.environ.get(READS_ENV)
    return None if not log or in_data_root() else log


def record_read(*paths: str | os.PathLike) -> None:
    """Note that the running chapter read these files (nothing happens outside a pipeline run).

    Files read inside :func:`~dkrc_lib.paths.data_root` (a sweep's task, in a temporary
    folder of its own) are not the chapter's inputs and are not noted, unless
    :func:`collect_reads` gathers them (a chapter's Ray task).
    """
    sink = _SINK.get()
    if sink is not None:
        root, found = sink
        for path in (Path(p).resolve() for p in paths):
            found.append(str(path.relative_to(root)) if path.is_relative_to(root) else str(path))
        return
    log = _log()
    if log is None:
        return
    with open(log, "a", encoding="utf-8") as fh:
        for path in paths:
            fh.write(f"{Path(path).resolve()}\n")


def record_modules() -> None:
    """Note every module of the library that this process has imported: the code the chapter ran."""
    log = _log()
    if log is None:
        return
    package = __name__.split(".")[0]
    names = sorted(m for m in sys.modules if m == package or m.startswith(package + "."))
    with open(log, "a", encoding="utf-8") as fh:
        for name in names:
            fh.write(f"{MODULE_PREFIX}{name}\n")


def _lines(log: str | os.PathLike) -> list[str]:
    try:
        return [line for line in Path(log).read_text(encoding="utf-8").splitlines() if line]
    except FileNotFoundError:
        return []


def reads_of(log: str | os.PathLike) -> list[str]:
    """The distinct files listed in a reads log, in the order first read."""
    return list(dict.fromkeys(line for line in _lines(log) if not line.startswith(MODULE_PREFIX)))


def modules_of(log: str | os.PathLike) -> list[str]:
    """The distinct library modules listed in a reads log, sorted."""
    return sorted({line[len(MODULE_PREFIX):] for line in _lines(log) if line.startswith(MODULE_PREFIX)})
