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

__all__ = ["values", "value", "matrix", "printed_tolerance", "where", "claims", "claim"]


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


def claim(claim_id: str) -> dict:
    """One claim of the registry by id."""
    for row in claims():
        if row["id"] == claim_id:
            return row
    raise KeyError(f"no claim {claim_id!r}; known: {', '.join(r['id'] for r in claims())}")
