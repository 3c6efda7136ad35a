"""Building the book: a strict Jupyter Book build of the executed chapters, its status page written
first (:mod:`.status`); its warnings are reported as :class:`BuildFailed`."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

from . import layout
from .layout import BOOK_DIR
from .status import write_status_page

__all__ = ["BuildFailed", "build_book"]

class BuildFailed(RuntimeError):
    """The strict Jupyter Book build reported warnings or errors."""


_BUILDING = ".building"
"""Marker in ``<book>/_build`` while a build runs: found at the start of the next build, it means
the last one was killed, and the next builds from scratch (Sphinx would load its half-written state)."""


def build_book(book_dir: str | os.PathLike = BOOK_DIR, strict: bool = True) -> Path:
    """Build the Jupyter Book (strict: any warning fails); returns the path of index.html.

    A build that follows one that did not end (killed, or failed) starts from an empty ``_build``.

    Raises
    ------
    FileNotFoundError
        If a chapter has not been executed, or its last run failed.
    BuildFailed
        With the build's first warnings, if the build fails.
    """
    book_dir = Path(book_dir)
    missing = [s for s in layout.chapters() if not (book_dir / "chapters" / f"{s}.ipynb").exists()]
    if missing:
        failed = [s for s in missing if (book_dir / "_failed" / f"{s}.ipynb").exists()]
        detail = f"; the last run of {', '.join(failed)} failed (see {book_dir / '_failed'})" if failed else ""
        raise FileNotFoundError(
            f"chapters not executed yet: {', '.join(missing)}{detail} (run `python -m dkrc_lib run` first)"
        )
    write_status_page(book_dir)
    building = book_dir / "_build" / _BUILDING
    if building.exists():  # the last build was killed: Sphinx's saved state may be half written
        shutil.rmtree(book_dir / "_build")
    building.parent.mkdir(parents=True, exist_ok=True)
    building.write_text(f"{os.getpid()}\n")
    exe = Path(sys.executable).with_name("jupyter-book")
    cmd = [str(exe if exe.exists() else "jupyter-book"), "build", str(book_dir)]
    if strict:
        cmd += ["-W", "-n", "--keep-going"]
    result = subprocess.run(cmd, capture_output=True, text=True)
    sys.stdout.write(result.stdout[-2000:] if result.returncode == 0 else "")
    if result.returncode != 0:
        lines = re.sub(r"\x1b\[[0-9;]*m", "", result.stdout + "\n" + result.stderr).splitlines()
        warnings = [ln for ln in lines if re.search(r"\b(WARNING|ERROR|CRITICAL)\b", ln)]
        shown = "\n".join(warnings[:10]) or "\n".join(lines[-10:])
        more = f"\n... and {len(warnings) - 10} more" if len(warnings) > 10 else ""
        raise BuildFailed(f"the book did not build ({len(warnings)} warnings or errors):\n{shown}{more}")
    index = book_dir / "_build" / "html" / "index.html"
    if not index.exists():
        raise BuildFailed(f"the build wrote no {index}")
    building.unlink()
    return index.resolve()
