"""Artifacts: atomic writes and safe loads (JSON and safetensors only, never pickle).

A model artifact is a pair of files with the same stem: ``<stem>.safetensors``
(the tensors) and ``<stem>.json`` (metadata: kind, format version, the
configuration it was trained with, training history). Loading checks that the
metadata says what the caller expects, so that a mismatched or corrupt artifact
is refused with a clear error instead of giving a silently wrong controller.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "ArtifactError",
    "expected_meta",
    "atomic_write_bytes",
    "remove_stale_temporaries",
    "write_json",
    "read_json",
    "save_tensors",
    "load_tensors",
    "FORMAT_VERSION",
]

FORMAT_VERSION = 1


class ArtifactError(RuntimeError):
    """An artifact is missing, corrupt or does not match what was asked for."""


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes files private; artifacts are ordinary files
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


STALE_SECONDS = 600
"""Age after which a temporary file of :func:`atomic_write_bytes` is a killed writer's leftover (a
write takes a second at most)."""


def remove_stale_temporaries(folder: str | os.PathLike, older_than: float = STALE_SECONDS) -> int:
    """Delete the temporary files (``.NAME.XXXX.tmp``) that writers killed mid-write left under
    ``folder``, those not touched for ``older_than`` seconds; returns how many. Called by every
    command that writes into the data folder, once it holds the folder's lock
    (:mod:`dkrc_lib.datalock`). They were never loaded (no loader reads the name), only kept."""
    now, removed = time.time(), 0
    for tmp in Path(folder).rglob(".*.tmp") if Path(folder).is_dir() else ():
        try:
            if tmp.is_file() and now - tmp.stat().st_mtime > older_than:
                tmp.unlink()
                removed += 1
        except OSError:  # gone meanwhile, or not ours to delete
            continue
    return removed


def _jsonable(obj: Any):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, tuple):
        return list(obj)
    raise TypeError(f"cannot write {type(obj).__name__} to JSON")


def write_json(path: str | os.PathLike, obj: Any) -> Path:
    """Write ``obj`` as indented JSON, atomically (NumPy values are converted)."""
    text = json.dumps(obj, indent=2, default=_jsonable, allow_nan=False)
    return atomic_write_bytes(path, (text + "\n").encode())


def read_json(path: str | os.PathLike) -> Any:
    """Read a JSON file, turning a corrupt file into an :class:`ArtifactError`."""
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise ArtifactError(f"missing file: {path}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ArtifactError(f"corrupt JSON in {path}: {err}") from None


def save_tensors(stem: str | os.PathLike, tensors: dict, meta: dict) -> Path:
    """Save ``tensors`` (name -> torch tensor) and ``meta`` under ``stem``, atomically.

    The tensors are written first, the metadata last, so an artifact whose
    metadata exists is complete.
    """
    from safetensors.torch import save

    stem = Path(stem)
    blob = save({k: v.detach().cpu().contiguous() for k, v in tensors.items()})
    atomic_write_bytes(stem.with_suffix(".safetensors"), blob)
    meta = {"format_version": FORMAT_VERSION, **meta, "tensors": sorted(tensors)}
    write_json(stem.with_suffix(".json"), meta)
    return stem


def expected_meta(cfg=None, seed: int | None = None, **more) -> dict:
    """The metadata a model's artifact must match: its config (``cfg.to_dict()``) and seed where
    given, and any further entries."""
    expect = {k: v for k, v in more.items() if v is not None}
    if cfg is not None:
        expect["config"] = cfg.to_dict()
    if seed is not None:
        expect["seed"] = seed
    return expect


def load_tensors(stem: str | os.PathLike, kind: str, expect: dict | None = None) -> tuple[dict, dict]:
    """Load the artifact ``stem`` and check its metadata.

    Parameters
    ----------
    kind
        The ``meta["kind"]`` the caller expects (e.g. ``"dkrc"``).
    expect
        Further metadata entries that must match exactly (e.g. the config).

    Raises
    ------
    ArtifactError
        If a file is missing or corrupt, or the metadata do not match.
    """
    from safetensors import SafetensorError
    from safetensors.torch import load

    stem = Path(stem)
    meta = read_json(stem.with_suffix(".json"))
    if not isinstance(meta, dict) or meta.get("kind") != kind:
        raise ArtifactError(f"{stem}: expected an artifact of kind {kind!r}, found {meta.get('kind') if isinstance(meta, dict) else meta!r}")
    if meta.get("format_version") != FORMAT_VERSION:
        raise ArtifactError(f"{stem}: format version {meta.get('format_version')!r}, expected {FORMAT_VERSION}")
    for key, value in (expect or {}).items():
        if _normalise(meta.get(key)) != _normalise(value):
            raise ArtifactError(f"{stem}: {key} is {meta.get(key)!r}, expected {value!r}")
    try:
        tensors = load(stem.with_suffix(".safetensors").read_bytes())
    except FileNotFoundError:
        raise ArtifactError(f"missing file: {stem.with_suffix('.safetensors')}") from None
    except (SafetensorError, ValueError, OSError) as err:
        raise ArtifactError(f"corrupt tensors in {stem.with_suffix('.safetensors')}: {err}") from None
    if sorted(tensors) != meta.get("tensors"):
        raise ArtifactError(f"{stem}: tensors {sorted(tensors)} do not match the metadata {meta.get('tensors')}")
    return tensors, meta


def _normalise(value):
    return json.loads(json.dumps(value, default=_jsonable))
