"""What a chapter's execution depends on, so that a chapter whose inputs did not change is not run again.

A chapter's *inputs* are its source, the library's source, its parameters (profile
and seed included), the values transcribed from the paper, and the files it read
while it ran: the artifacts of the learned models it loaded or trained
(:func:`record_read` is called by the registry) and the ledger and timings files
the report reads. After a successful run the pipeline writes their fingerprint
next to the executed notebook; a later run skips the chapter while the fingerprint
of the same inputs, read again, is unchanged.
"""

from __future__ import annotations

import hashlib
import json
import os
from functools import lru_cache
from pathlib import Path

from .paths import PAPER_DIR, in_data_root

__all__ = ["READS_ENV", "TRAINING_CODE", "TRAINING_PACKAGES", "record_read", "reads_of", "library_hash",
           "training_code_hash", "fingerprint"]

READS_ENV = "DKRC_READS_LOG"
"""Environment variable naming the file in which a running chapter lists the files it reads."""
_LIBRARY = Path(__file__).resolve().parents[1]


def record_read(*paths: str | os.PathLike) -> None:
    """Note that the running chapter read these files (nothing happens outside a pipeline run).

    Files read inside :func:`~dkrc_lib.book.paths.data_root` (a sweep's task, in a temporary
    folder of its own) are not the chapter's inputs and are not noted.
    """
    log = os.environ.get(READS_ENV)
    if not log or in_data_root():
        return
    with open(log, "a", encoding="utf-8") as fh:
        for path in paths:
            fh.write(f"{Path(path).resolve()}\n")


def reads_of(log: str | os.PathLike) -> list[str]:
    """The distinct files listed in a reads log, in the order first read."""
    try:
        lines = Path(log).read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        return []
    return list(dict.fromkeys(line for line in lines if line))


def _file_hash(path: Path) -> str | None:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()[:16]
    except FileNotFoundError:
        return None


@lru_cache(maxsize=1)
def library_hash() -> str:
    """Hash of the library's source (every ``dkrc_lib/**/*.py``, with its path)."""
    h = hashlib.sha256()
    for path in sorted(_LIBRARY.rglob("*.py")):
        h.update(str(path.relative_to(_LIBRARY)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


TRAINING_CODE = ("learn", "envs", "models", "registry.py", "config.py", "artifacts.py")
"""The parts of ``dkrc_lib`` that decide what a training run produces (data collection, networks,
losses, optimisers, the controllers' configurations, the artifact format)."""
TRAINING_PACKAGES = ("torch", "numpy", "gymnasium", "box2d", "stable_baselines3", "safetensors")
"""The installed packages whose versions decide it too."""


@lru_cache(maxsize=1)
def training_code_hash() -> str:
    """Hash of the code that trains the learned models: the :data:`TRAINING_CODE` sources and the
    versions of the :data:`TRAINING_PACKAGES`.

    Artifacts are stored under it (``data/artifacts/<profile>/code-<hash>/``), so a model trained by
    other code is never taken for this code's model: a change to the training code retrains,
    a change elsewhere (the MPC, the book) reuses the models.
    """
    from importlib.metadata import PackageNotFoundError, version

    h = hashlib.sha256()
    for part in TRAINING_CODE:
        root = _LIBRARY / part
        for path in sorted(root.rglob("*.py")) if root.is_dir() else [root]:
            h.update(str(path.relative_to(_LIBRARY)).encode())
            h.update(path.read_bytes())
    for package in TRAINING_PACKAGES:
        try:
            h.update(f"{package}=={version(package)}".encode())
        except PackageNotFoundError:
            h.update(f"{package} missing".encode())
    return h.hexdigest()[:12]


def fingerprint(source: Path, parameters: dict, reads: list[str]) -> dict:
    """The fingerprint of one chapter's inputs (JSON-ready); equal fingerprints mean equal inputs."""
    paper = hashlib.sha256()
    for path in sorted(PAPER_DIR.glob("*.json")):
        paper.update(path.name.encode())
        paper.update(path.read_bytes())
    return {
        "chapter": _file_hash(Path(source)),
        "library": library_hash(),
        "parameters": json.loads(json.dumps(parameters, sort_keys=True, default=str)),
        "paper": paper.hexdigest()[:16],
        "reads": {path: _file_hash(Path(path)) for path in sorted(reads)},
    }
