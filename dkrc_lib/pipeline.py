"""The book's pipeline: MyST notebooks -> papermill-executed notebooks -> Jupyter Book.

Each chapter is a jupytext (MyST markdown) notebook in ``notebooks/`` with a cell
tagged ``parameters``. :func:`run_chapters` converts each with jupytext, executes
it with papermill into ``<book>/chapters/<stem>.ipynb``, and hides the cell
papermill injects. :func:`build_book` runs a strict Jupyter Book build.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .artifacts import write_json
from .paths import REPO_ROOT, results_dir
from .profiles import get_profile

__all__ = [
    "NOTEBOOK_DIR",
    "BOOK_DIR",
    "ChapterFailed",
    "chapters",
    "resolve_chapters",
    "prepare_book_dir",
    "run_chapter",
    "run_chapters",
    "build_book",
]

NOTEBOOK_DIR = REPO_ROOT / "notebooks"
BOOK_DIR = REPO_ROOT / "book"
_GENERATED = {"_build", "chapters"}


class ChapterFailed(RuntimeError):
    """A chapter raised while papermill executed it."""


def chapters() -> list[str]:
    """The chapters, by file stem, in book order (their file names sort in that order)."""
    return sorted(p.stem for p in NOTEBOOK_DIR.glob("*.md"))


def resolve_chapters(names: list[str] | None) -> list[str]:
    """Map chapter names (stems, or stems without their number) to stems, in book order.

    Raises
    ------
    ValueError
        If a name is not a chapter.
    """
    known = chapters()
    if not names:
        return known
    short = {re.sub(r"^\d+_", "", stem): stem for stem in known}
    picked = []
    for name in names:
        stem = name if name in known else short.get(name)
        if stem is None:
            raise ValueError(
                f"unknown chapter {name!r}; choose from {', '.join(known)}"
            )
        picked.append(stem)
    return [s for s in known if s in picked]


def _check_parameters(parameters: dict) -> dict:
    parameters = dict(parameters)
    if "profile" in parameters:
        parameters["profile"] = get_profile(parameters["profile"]).name
    if "seed" in parameters:
        seed = parameters["seed"]
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return parameters


def prepare_book_dir(dest: str | os.PathLike) -> Path:
    """Copy the book's static sources (config, toc, pages) into ``dest`` for a build elsewhere."""
    dest = Path(dest)
    if dest.resolve() == BOOK_DIR.resolve():
        return dest
    dest.mkdir(parents=True, exist_ok=True)
    for item in BOOK_DIR.iterdir():
        if item.name in _GENERATED:
            continue
        target = dest / item.name
        if item.is_dir():
            shutil.copytree(item, target, dirs_exist_ok=True)
        else:
            shutil.copy2(item, target)
    return dest


def _hide_injected_parameters(path: Path) -> None:
    nb = json.loads(path.read_text())
    for cell in nb["cells"]:
        tags = cell.get("metadata", {}).get("tags", [])
        if "injected-parameters" in tags and "remove-cell" not in tags:
            tags.append("remove-cell")
            cell["metadata"]["tags"] = tags
    path.write_text(json.dumps(nb, indent=1) + "\n")


def run_chapter(stem: str, parameters: dict, book_dir: str | os.PathLike = BOOK_DIR) -> Path:
    """Execute one chapter with papermill; returns the executed notebook.

    Raises
    ------
    ChapterFailed
        Naming the notebook, the cell and the error, if a cell raised.
    """
    import jupytext
    import papermill as pm
    from papermill.exceptions import PapermillExecutionError

    (stem,) = resolve_chapters([stem])
    parameters = _check_parameters(parameters)
    out_dir = Path(book_dir) / "chapters"
    out_dir.mkdir(parents=True, exist_ok=True)
    output = out_dir / f"{stem}.ipynb"
    notebook = jupytext.read(NOTEBOOK_DIR / f"{stem}.md")
    if not any("parameters" in c.metadata.get("tags", []) for c in notebook.cells):
        raise ChapterFailed(f"{stem}: no cell is tagged 'parameters'")
    with tempfile.TemporaryDirectory() as tmp:
        source = Path(tmp) / f"{stem}.ipynb"
        jupytext.write(notebook, source)
        try:
            pm.execute_notebook(
                str(source),
                str(output),
                parameters=parameters,
                kernel_name="python3",
                cwd=str(REPO_ROOT),
                progress_bar=False,
                log_output=False,
            )
        except PapermillExecutionError as err:
            raise ChapterFailed(
                f"chapter {stem} failed in cell {err.cell_index} (execution count "
                f"{err.exec_count}): {err.ename}: {err.evalue}\n"
                f"the partly executed notebook is {output}"
            ) from None
    _hide_injected_parameters(output)
    return output


def run_chapters(
    names: list[str] | None,
    profile: str,
    book_dir: str | os.PathLike = BOOK_DIR,
    seed: int = 0,
    extra: dict | None = None,
    echo=print,
) -> dict[str, float]:
    """Execute chapters in book order; returns their wall times in seconds.

    Everything is checked (profile, chapter names, parameters) before the first
    chapter runs. The times are also written to ``data/results/<profile>/timings.json``.
    """
    profile = get_profile(profile).name
    stems = resolve_chapters(names)
    parameters = _check_parameters({**(extra or {}), "profile": profile, "seed": seed})
    book_dir = prepare_book_dir(book_dir)
    timings_path = results_dir(profile) / "timings.json"
    try:
        timings = json.loads(timings_path.read_text())
    except (OSError, json.JSONDecodeError):
        timings = {}
    durations = {}
    for i, stem in enumerate(stems, 1):
        echo(f"[{i}/{len(stems)}] {stem} (profile {profile}) ...", flush=True)
        start = time.perf_counter()
        run_chapter(stem, parameters, book_dir)
        durations[stem] = time.perf_counter() - start
        timings[stem] = round(durations[stem], 1)
        write_json(timings_path, timings)
        echo(f"[{i}/{len(stems)}] {stem} done in {durations[stem]:.1f} s", flush=True)
    return durations


def build_book(book_dir: str | os.PathLike = BOOK_DIR, strict: bool = True) -> Path:
    """Build the Jupyter Book (strict: any warning fails); returns the path of index.html."""
    book_dir = Path(book_dir)
    missing = [s for s in chapters() if not (book_dir / "chapters" / f"{s}.ipynb").exists()]
    if missing:
        raise FileNotFoundError(
            f"chapters not executed yet: {', '.join(missing)} (run `python -m dkrc_lib run` first)"
        )
    exe = Path(sys.executable).with_name("jupyter-book")
    cmd = [str(exe if exe.exists() else "jupyter-book"), "build", str(book_dir)]
    if strict:
        cmd += ["-W", "-n", "--keep-going"]
    subprocess.run(cmd, check=True)
    index = book_dir / "_build" / "html" / "index.html"
    if not index.exists():
        raise FileNotFoundError(f"the build wrote no {index}")
    return index.resolve()
