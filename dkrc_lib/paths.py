"""Where the companion keeps its files.

``data/paper`` is committed (values transcribed from the paper); ``data/artifacts``
(trained models) and ``data/results`` (measurements of a build) are generated and
ignored by git. ``DKRC_DATA_DIR`` moves the generated folders elsewhere, and
:func:`data_root` does so for a block of code (a sweep's task trains into a folder of its own).
"""

from __future__ import annotations

import contextlib
import contextvars
import os
from pathlib import Path

__all__ = ["REPO_ROOT", "PAPER_DIR", "data_dir", "data_root", "in_data_root", "artifacts_dir", "results_dir"]

REPO_ROOT = Path(__file__).resolve().parents[1]
PAPER_DIR = REPO_ROOT / "data" / "paper"


_ROOT: contextvars.ContextVar[Path | None] = contextvars.ContextVar("dkrc_data_root", default=None)


def data_dir() -> Path:
    """Root of the generated data (inside :func:`data_root`, its folder; else ``$DKRC_DATA_DIR`` or ``data/``)."""
    return _ROOT.get() or Path(os.environ.get("DKRC_DATA_DIR", REPO_ROOT / "data"))


def in_data_root() -> bool:
    """Whether the code runs inside :func:`data_root` (a sweep's task, in a folder of its own)."""
    return _ROOT.get() is not None


@contextlib.contextmanager
def data_root(path: str | os.PathLike):
    """Within the block, generated data (artifacts, results) go to ``path``."""
    token = _ROOT.set(Path(path))
    try:
        yield Path(path)
    finally:
        _ROOT.reset(token)


def artifacts_dir(profile: str) -> Path:
    """Trained models of one profile."""
    return data_dir() / "artifacts" / profile


def results_dir(profile: str) -> Path:
    """Measurements of one profile's build."""
    return data_dir() / "results" / profile
