"""Small trainings and games whose bytes are the same on every x86-64 machine with AVX2 when the
numeric paths are pinned (:mod:`dkrc_lib.numerics`); ``tests/test_numerics.py`` compares them with
the hashes in ``tests/data/golden_bytes.json``.

Record the hashes again (only after a deliberate change of the trainings' numbers) with::

    .venv/bin/python tests/golden_bytes.py --write

Each entry trains in the "quick" profile into a temporary data folder: the paper's DKRC lift, the
bilinear lifted model (one candidate), 300 updates of the paper's DDPG, and one game planned by
iterative LQR on that bilinear model (its actions and observations).
"""

from __future__ import annotations

import dkrc_lib  # noqa: F401  (first: it pins the numeric paths before NumPy and torch load)

import hashlib
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

GOLDEN = Path(__file__).with_name("data") / "golden_bytes.json"
PROFILE = "quick"


def _tensors_hash(stem: Path) -> str:
    """The hash of a model's tensors (names, dtypes, shapes, bytes), not of its file's metadata."""
    from safetensors.numpy import load_file

    h = hashlib.sha256()
    for name, array in sorted(load_file(f"{stem}.safetensors").items()):
        h.update(f"{name}:{array.dtype}:{array.shape}".encode())
        h.update(np.ascontiguousarray(array).tobytes())
    return h.hexdigest()[:16]


def _model(name: str, settings: dict | None = None) -> str:
    from dkrc_lib import trained

    trained.load_model(name, PROFILE, 0, settings)
    return _tensors_hash(trained.model_stem(name, PROFILE, 0, settings))


def _planned_game() -> str:
    from dkrc_lib import registry
    from dkrc_lib.evaluate.rollouts import rollout

    controller = registry.load("dkrc-mpc", PROFILE, 0, {"candidate": 0})
    game = rollout(controller, seed=12345, steps=60)
    h = hashlib.sha256(np.ascontiguousarray(game.actions, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(game.observations, dtype=np.float64).tobytes())
    return h.hexdigest()[:16]


ENTRIES = {
    "dkrc-faithful lift (quick)": lambda: _model("dkrc-faithful"),
    "bilinear model, candidate 0 (quick)": lambda: _model("bilinear", {"candidate": 0}),
    "ddpg, 300 updates (quick)": lambda: _model("ddpg"),
    "dkrc-mpc game, 60 steps (iLQR on candidate 0)": _planned_game,
}
"""Each entry's name and how it is computed (the game trains the bilinear model if it is missing)."""


def compute(names=None) -> dict[str, str]:
    """The hashes of the entries ``names`` (default: all), computed in a fresh data folder."""
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["DKRC_DATA_DIR"] = tmp
        return {name: ENTRIES[name]() for name in (names or ENTRIES)}


def main(argv: list[str]) -> int:
    """``[--write] [--only NAME ...]``: print the entries' hashes as JSON (``--write``: record them)."""
    from dkrc_lib import numerics

    only = argv[argv.index("--only") + 1:] if "--only" in argv else None
    hashes = compute(only)
    if "--write" in argv:
        GOLDEN.write_text(json.dumps({"numerics": numerics.state(), "hashes": hashes}, indent=1) + "\n")
        print(f"wrote {GOLDEN}")
    print(json.dumps({"numerics": numerics.report(), "hashes": hashes}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
