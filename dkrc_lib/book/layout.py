"""Where the book's parts are: the chapters' sources and their parameters, the book folder they are
published into, and the files a chapter's run leaves there and in the data folder.

Each chapter is a jupytext (MyST markdown) notebook in ``notebooks/`` with a cell tagged
``parameters`` (:mod:`.parameters` reads and checks it); its executed notebook is published as
``<book>/chapters/<stem>.ipynb``, with the record of its run in ``<book>/_stamps/<stem>.json``
(:mod:`.execute`), from which :mod:`.status` writes the execution-status page that
:mod:`.build` builds with the rest.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

from ..paths import REPO_ROOT, results_dir
from ..profiles import get_profile
from .parameters import Parameter, check_parameters, read_parameters

__all__ = [
    "NOTEBOOK_DIR",
    "BOOK_DIR",
    "BOOK_DIR_ENV",
    "PARAMETERS_ENV",
    "DOWNLOADS",
    "GENERATED",
    "STATUS_PAGE",
    "chapters",
    "resolve_chapters",
    "chapter_parameters",
    "plan_parameters",
    "prepare_book_dir",
    "stamp_path",
    "timing_path",
]

NOTEBOOK_DIR = REPO_ROOT / "notebooks"


BOOK_DIR = REPO_ROOT / "book"


BOOK_DIR_ENV = "DKRC_BOOK_DIR"
"""Environment variable naming the book folder a chapter's kernel runs for (set by
:func:`run_chapter`; unset, :data:`BOOK_DIR`): its tables' CSV files go there."""


PARAMETERS_ENV = "DKRC_CHAPTER_PARAMETERS"
"""Environment variable with the chapter a kernel runs and the names of its parameters
(``"03_dkrc_control:profile,seed"``), set by :func:`run_chapter`: the kernel's line "This page ran
with ..." (:func:`dkrc_lib.book.pages.ran_with`) takes them from it instead of reading the chapter
with jupytext, whose import (nbformat's jsonschema) costs seconds. Unset (a chapter opened in
JupyterLab), the kernel reads the chapter."""


DOWNLOADS = Path("_static") / "downloads"
"""Where in the book folder the tables' CSV files go (:func:`dkrc_lib.book.pages.download`;
Sphinx copies ``_static`` beside the pages)."""


GENERATED = {"_build", "chapters", "_failed", "_stamps", "status.md"}


STATUS_PAGE = "status.md"
"""The execution-status page, generated in the book folder by :func:`build_book` (never committed)."""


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


def chapter_parameters(stem: str) -> dict[str, Parameter]:
    """The parameters a chapter declares in its cell tagged ``parameters``.

    Raises
    ------
    ValueError
        If the chapter has no such cell, or the cell does not declare ``profile`` and ``seed``.
    """
    import jupytext

    (stem,) = resolve_chapters([stem])
    notebook = jupytext.read(NOTEBOOK_DIR / f"{stem}.md")
    cells = [c for c in notebook.cells if "parameters" in c.metadata.get("tags", [])]
    if len(cells) != 1:
        raise ValueError(f"chapter {stem} must have exactly one cell tagged 'parameters', has {len(cells)}")
    try:
        params = read_parameters(cells[0].source)
    except ValueError as err:
        raise ValueError(f"chapter {stem}: {err}") from None
    for required in ("profile", "seed"):
        if required not in params:
            raise ValueError(f"chapter {stem} declares no '{required}' parameter")
    return params


def plan_parameters(stems: list[str], profile: str, seed: int = 0, extra: dict | None = None) -> dict[str, dict]:
    """The checked parameters of each chapter: ``{stem: {name: value}}``.

    ``profile`` and ``seed`` go to every chapter; each ``extra`` parameter goes to the
    chapters that declare it and must be declared by at least one of ``stems``.

    Raises
    ------
    ValueError
        For an unknown profile, a bad seed, an extra parameter no chapter declares
        (naming the chapters' parameters), or a value of the wrong kind.
    """
    extra = dict(extra or {})
    for reserved in ("profile", "seed"):
        if reserved in extra:
            raise ValueError(f"set {reserved} with --{reserved}, not -p")
    declared = {stem: chapter_parameters(stem) for stem in stems}
    for name in extra:
        if not any(name in params for params in declared.values()):
            if len(stems) == 1:
                raise ValueError(f"chapter {stems[0]} declares no parameter {name!r}; its parameters are "
                                 f"{', '.join(declared[stems[0]])}")
            raise ValueError(f"no chapter of {', '.join(stems)} declares a parameter {name!r}; their parameters "
                             f"are {', '.join(dict.fromkeys(n for params in declared.values() for n in params))}")
    plan = {}
    for stem, params in declared.items():
        values = {"profile": profile, "seed": seed, **{k: v for k, v in extra.items() if k in params}}
        plan[stem] = check_parameters(stem, params, values)
    return plan


def prepare_book_dir(dest: str | os.PathLike) -> Path:
    """Copy the book's static sources (config, toc, pages) into ``dest`` for a build elsewhere."""
    dest = Path(dest)
    if dest.resolve() == BOOK_DIR.resolve():
        return dest
    dest.mkdir(parents=True, exist_ok=True)
    for item in BOOK_DIR.iterdir():
        if item.name in GENERATED:
            continue
        target = dest / item.name
        if item.is_dir():  # not another build's tables
            shutil.copytree(item, target, dirs_exist_ok=True,
                            ignore=shutil.ignore_patterns(DOWNLOADS.name) if item.name == "_static" else None)
        else:
            shutil.copy2(item, target)
    return dest


def stamp_path(stem: str, book_dir: Path) -> Path:
    return Path(book_dir) / "_stamps" / f"{stem}.json"


def timing_path(profile: str, stem: str) -> Path:
    return results_dir(get_profile(profile).name) / "timings" / f"{stem}.json"
