"""Values and claims transcribed from the paper (``data/paper/``).

Numbers are stored as the strings the paper prints, so that comparisons can use
the printed precision: :func:`printed_tolerance` is half a unit in the last
printed digit.
"""

from __future__ import annotations

from decimal import Decimal
from functools import lru_cache

import numpy as np

from .artifacts import read_json
from .paths import PAPER_DIR

__all__ = ["values", "value", "matrix", "angle", "printed_tolerance", "where", "claims", "success_test", "claim",
           "paper_starts", "compare_printed"]

_START_NAMES = {"pi": "lowest", "pi/2": "left horizontal", "-pi/2": "right horizontal",
                "pi/18": "close left upright", "-pi/18": "close right upright"}
"""How the paper's section 4.1 describes its initial angles."""


@lru_cache(maxsize=1)
def values() -> dict:
    """All transcribed values: name -> {where, description, value}."""
    return read_json(PAPER_DIR / "values.json")["values"]


def _entry(name: str) -> dict:
    try:
        return values()[name]
    except KeyError:
        raise KeyError(f"no paper value {name!r}; known: {', '.join(values())}") from None


def value(name: str) -> float:
    """A scalar value printed in the paper, as a float."""
    raw = _entry(name)["value"]
    if not isinstance(raw, str):
        raise TypeError(f"paper value {name!r} is not a scalar")
    return float(raw)


def matrix(name: str) -> np.ndarray:
    """A matrix printed in the paper, as a float array."""
    raw = _entry(name)["value"]
    return np.array([[float(x) for x in row] for row in raw])


def angle(text: str) -> float:
    """An angle printed as a multiple of pi (``"pi"``, ``"-pi/2"``, ``"pi/18"``) or a number, in radians."""
    raw = text.strip().replace(" ", "")
    sign = -1.0 if raw.startswith("-") else 1.0
    raw = raw.lstrip("+-")
    if raw.startswith("pi"):
        rest = raw[2:]
        if rest == "":
            return sign * np.pi
        if rest.startswith("/"):
            return sign * np.pi / float(rest[1:])
        raise ValueError(f"cannot read the angle {text!r}")
    return sign * float(raw)


def paper_starts() -> dict[str, tuple[float, float]]:
    """The paper's five initial states of section 4.1: ``{label: (theta0, thetadot0)}``.

    Read from ``values.json`` (``initial_angles``, ``initial_speed``); the label is the
    paper's description with the angle as printed, e.g. ``"lowest (pi)"``.
    """
    speed = value("initial_speed")
    return {f"{_START_NAMES.get(a, 'theta0')} ({a})": (angle(a), speed) for a in _entry("initial_angles")["value"]}


def compare_printed(name: str, candidates: dict[str, np.ndarray]):
    """Each printed entry of the matrix ``name`` beside the same entry of each candidate matrix.

    Returns a table with one row per entry: the printed string, and for every
    candidate its value and whether it agrees, i.e. lies within half a unit in the
    last printed digit (the printed value is then the candidate rounded).
    """
    import pandas as pd

    printed, tol = matrix(name), printed_tolerance(name)
    raw = _entry(name)["value"]
    rows = []
    for (i, j), p in np.ndenumerate(printed):
        row = {"matrix": name, "entry": f"[{i},{j}]", "printed": raw[i][j]}
        for label, computed in candidates.items():
            computed = np.asarray(computed, dtype=float)
            if computed.shape != printed.shape:
                raise ValueError(f"{label} has shape {computed.shape}, the printed {name} {printed.shape}")
            row[label] = float(computed[i, j])
            row[f"agrees ({label})"] = bool(abs(computed[i, j] - p) <= tol[i, j])
        rows.append(row)
    return pd.DataFrame(rows)


def printed_tolerance(name: str) -> np.ndarray | float:
    """Half a unit in the last printed digit of each entry of a printed value."""

    def tol(s: str) -> float:
        exponent = Decimal(s).as_tuple().exponent
        return 0.5 * 10.0 ** int(exponent)

    raw = _entry(name)["value"]
    if isinstance(raw, str):
        return tol(raw)
    return np.array([[tol(x) for x in row] for row in raw])


def where(name: str) -> str:
    """Where in the paper a value is printed."""
    return _entry(name)["where"]


@lru_cache(maxsize=1)
def claims() -> list[dict]:
    """The registry of the paper's claims (id, section, chapter, claim, paper_value)."""
    rows = read_json(PAPER_DIR / "claims.json")["claims"]
    ids = [r["id"] for r in rows]
    if len(ids) != len(set(ids)):
        raise ValueError("claims.json has duplicate ids")
    return rows


def success_test(name: str) -> float:
    """A constant of the one success test of a pendulum game (``angle``, ``speed``, ``steps``), from
    the registry of claims, where each has its reason."""
    test = read_json(PAPER_DIR / "claims.json")["success_test"]
    if name not in test:
        raise KeyError(f"the success test has no constant {name!r}; it has {', '.join(test)}")
    return test[name]["value"]


def claim(claim_id: str) -> dict:
    """One claim of the registry by id."""
    for row in claims():
        if row["id"] == claim_id:
            return row
    raise KeyError(f"no claim {claim_id!r}; known: {', '.join(r['id'] for r in claims())}")
