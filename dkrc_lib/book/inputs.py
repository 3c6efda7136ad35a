"""What a chapter's execution depends on, so that a chapter whose inputs did not change is not run again.

A chapter's *inputs* are its source, its parameters (profile and seed included), the values
transcribed from the paper, the code it ran and the files it read while it ran. The code is the
set of the library's modules its kernel imported, keyed by their syntax trees
(:mod:`dkrc_lib.codekeys`: a docstring or comment edit changes nothing); the files are those the
read log lists (:mod:`dkrc_lib.reads`): the artifacts of the learned models it loaded or trained
and the ledger and timings files the report reads. After a successful run the pipeline writes
their fingerprint next to the executed notebook; a later run skips the chapter while the
fingerprint of the same inputs, read again, is unchanged.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from ..codekeys import library
from ..paths import PAPER_DIR

__all__ = ["fingerprint"]


def _file_hash(path: Path) -> str | None:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()[:16]
    except FileNotFoundError:
        return None


def _code_key(modules: list[str]) -> str | None:
    try:
        return library().key(modules)
    except ValueError:  # a module the library no longer has
        return None


def fingerprint(source: Path, parameters: dict, reads: list[str], modules: list[str]) -> dict:
    """The fingerprint of one chapter's inputs (JSON-ready); equal fingerprints mean equal inputs."""
    paper = hashlib.sha256()
    for path in sorted(PAPER_DIR.glob("*.json")):
        paper.update(path.name.encode())
        paper.update(path.read_bytes())
    return {
        "chapter": _file_hash(Path(source)),
        "modules": sorted(modules),
        "code": _code_key(modules),
        "parameters": json.loads(json.dumps(parameters, sort_keys=True, default=str)),
        "paper": paper.hexdigest()[:16],
        "reads": {path: _file_hash(Path(path)) for path in sorted(reads)},
    }
