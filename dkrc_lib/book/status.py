"""The book's execution-status page: how each chapter's published page was made, written from the
records its runs left (:mod:`.execute`) just before the book is built, and the environment of the build."""

from __future__ import annotations

import os
from pathlib import Path

from ..artifacts import ArtifactError, atomic_write_bytes, read_json
from ..paths import REPO_ROOT
from . import layout
from .layout import BOOK_DIR, DOWNLOADS, STATUS_PAGE, stamp_path

__all__ = ["write_status_page", "write_environment"]

def write_status_page(book_dir: str | os.PathLike = BOOK_DIR) -> Path:
    """Write the execution-status page (``<book>/status.md``) from the chapters' stamps:
    for each chapter, how its published page was made. Returns the page."""
    book_dir = Path(book_dir)
    head = ["chapter", "profile", "seed", "other parameters", "wall time (s)", "engine", "dkrc_lib", "git commit",
            "finished (UTC)"]
    lines = [
        "(status)=",
        "# How each chapter ran",
        "",
        "Every chapter of this build was executed by papermill (`python -m dkrc_lib run`); this page is",
        "written from the record each run leaves beside its page, just before the book is built. A chapter",
        "whose inputs had not changed since its last run was not executed again: its row is that run's.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for stem in layout.chapters():
        try:
            run = read_json(stamp_path(stem, book_dir))["run"]
        except (ArtifactError, KeyError, TypeError):
            run = {}
        others = {k: v for k, v in (run.get("parameters") or {}).items() if k not in ("profile", "seed")}
        cells = [
            f"{{doc}}`chapters/{stem}`",
            run.get("profile", "unknown"),
            run.get("seed", "unknown"),
            ", ".join(f"`{k}={v}`" for k, v in others.items()) or "none",
            f"{run['seconds']:.1f}" if isinstance(run.get("seconds"), (int, float)) else "unknown",
            run.get("engine", "unknown"),
            run.get("library_version", "unknown"),
            f"`{run['commit']}`" if run.get("commit") else "unknown",
            str(run.get("finished", "unknown")).replace("T", " ").replace("+00:00", "")[:16],
        ]
        lines.append("| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |")
    seconds = [read_json(stamp_path(s, book_dir)).get("run", {}).get("seconds")
               for s in layout.chapters() if stamp_path(s, book_dir).exists()]
    total = sum(x for x in seconds if isinstance(x, (int, float)))
    lines += ["", f"The chapters' wall times add up to {total:.0f} s ({total / 60:.1f} min). A commit marked * "
              "had local changes to the library, the notebooks or the paper's values when the chapter ran.", ""]
    paths = sorted({str(read_json(stamp_path(s, book_dir)).get("run", {}).get("numerics", "not recorded"))
                    for s in layout.chapters() if stamp_path(s, book_dir).exists()})
    lines += ["The numeric libraries' code paths the chapters ran on (`dkrc_lib.numerics`; the README's "
              "*The same numbers on any machine*):", ""] + [f"- `{p}`" for p in paths] + [""]
    env = write_environment(book_dir)
    lines += [f'The environment of this build (the processor, the numeric paths, every package of the lock and '
              f'its version): <a href="{env.relative_to(book_dir).as_posix()}" download>environment.txt</a>.', ""]
    page = book_dir / STATUS_PAGE
    page.write_text("\n".join(lines), encoding="utf-8")
    return page


def write_environment(book_dir: str | os.PathLike = BOOK_DIR) -> Path:
    """Write ``<book>/_static/downloads/environment.txt``: the processor, Python, the numeric
    libraries' paths in this process (:func:`dkrc_lib.numerics.report`) and the lock's pinned
    packages, for the status page to link. Returns the file."""
    import platform

    from .. import numerics

    lock = REPO_ROOT / "environment.lock"
    pins = [line for line in lock.read_text(encoding="utf-8").splitlines()
            if line and not line.startswith((" ", "#"))] if lock.exists() else ["(no environment.lock)"]
    text = [f"processor: {numerics._cpu_name()} ({platform.machine()}, {os.cpu_count()} cores)",
            f"python: {platform.python_version()}",
            *(f"numerics {k}: {v}" for k, v in numerics.report().items()),
            "", "packages (environment.lock):", *pins, ""]
    path = Path(book_dir) / DOWNLOADS / "environment.txt"
    atomic_write_bytes(path, "\n".join(text).encode())
    return path
