"""One writer of a data folder at a time: the lock that a build, run, evaluation or sweep holds.

:func:`hold` takes an exclusive ``flock`` on the folder's lock file for a block and writes there
who holds it (process id, command, start time). The lock file lies in the system's temporary
folder (:func:`lock_path`, named by a hash of the data folder's path), so a refused command leaves
the data folder as it was. A second command on the same folder is refused at
once with :class:`Busy`, whose message names the running one. The operating system releases the
lock when its process ends, however it ends (a SIGKILL included), so a killed run never leaves it
stuck; the file stays, with the last holder's lines, and means nothing by itself.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import fcntl
import hashlib
import json
import os
import sys
import tempfile
from pathlib import Path

from .config import RunError

__all__ = ["Busy", "lock_path", "hold", "holder"]


class Busy(RunError):
    """Another process writes into the data folder."""


def lock_path(folder: str | os.PathLike) -> Path:
    """The lock file of the data folder ``folder``."""
    name = hashlib.sha256(str(Path(folder).resolve()).encode()).hexdigest()[:16]
    return Path(tempfile.gettempdir()) / "dkrc-locks" / f"{name}.lock"


def holder(folder: str | os.PathLike) -> dict | None:
    """Who holds (or last held) the lock of ``folder``: its record, or None."""
    try:
        return json.loads(lock_path(folder).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


@contextlib.contextmanager
def hold(folder: str | os.PathLike, command: str | None = None):
    """Hold the lock of the data folder ``folder`` for the block.

    Raises
    ------
    Busy
        If another process holds it, naming that process and its command.
    """
    folder = Path(folder)
    path = lock_path(folder)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            other = holder(folder) or {}
            since = other.get("since", "?").replace("T", " ").replace("+00:00", " UTC")
            raise Busy(f"another command writes into {folder}: process {other.get('pid', '?')} "
                       f"({other.get('command', '?')}), running since {since}; wait for it to end, or stop it "
                       f"(a stopped run keeps every file it finished)") from None
        record = {"pid": os.getpid(), "command": command or " ".join(["python", *sys.argv]),
                  "since": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(record) + "\n").encode(), 0)
        try:
            yield path
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)

