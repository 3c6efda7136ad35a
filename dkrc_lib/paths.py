"""Where the companion keeps its files.

``data/paper`` is committed (values transcribed from the paper); ``data/artifacts``
(trained models) and ``data/results`` (measurements of a build) are generated and
ignored by git. ``DKRC_DATA_DIR`` moves the generated folders elsewhere.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["REPO_ROOT", "PAPER_DIR", "data_dir", "artifacts_dir", "results_dir"]

REPO_ROOT = Path(__file__).resolve().parent.parent
PAPER_DIR = REPO_ROOT / "data" / "paper"


def data_dir() -> Path:
    """Root of the generated data (``$DKRC_DATA_DIR`` or ``data/``)."""
    return Path(os.environ.get("DKRC_DATA_DIR", REPO_ROOT / "data"))


def artifacts_dir(profile: str) -> Path:
    """Trained models of one profile."""
    return data_dir() / "artifacts" / profile


def results_dir(profile: str) -> Path:
    """Measurements of one profile's build."""
    return data_dir() / "results" / profile
