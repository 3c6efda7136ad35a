"""Configurations and argument checks shared by the whole library.

:class:`Config` is the base of every configuration dataclass (DKRC, DDPG, SB3, the
run profiles): frozen, convertible to and from JSON-ready dicts, and refusing
unknown fields. The ``check_*`` functions are the one place where an argument's
type and range are checked, so every refusal reads the same.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from typing import Any

import numpy as np

__all__ = ["Config", "RunError", "SEED_LIMIT", "COUNT_LIMIT", "check_int", "check_count", "check_positive",
           "check_choice", "check_seed", "machine_memory"]

SEED_LIMIT = 2**32 - 1
"""The largest seed: NumPy's, torch's and Gymnasium's seeding all take the seeds below 2^32 alike."""
COUNT_LIMIT = 10**7
"""The largest count of anything the library does one by one (steps, transitions, checks): ten
million of its cheapest items (a DDPG update, about 3 ms) is a day and more of work on one core."""


class RunError(RuntimeError):
    """Work could not be done as asked (e.g. a cluster is unreachable, or a task failed on it)."""


def check_int(name: str, value: Any, minimum: int = 1) -> int:
    """``value`` as an ``int`` if it is an integer >= ``minimum``, else a ``ValueError`` naming ``name``.

    Booleans are refused (``True`` is not a count).

    Examples
    --------
    >>> check_int("episodes", 3)
    3
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Integral, np.integer)):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def check_seed(seed: Any, name: str = "seed") -> int:
    """A seed: an integer in [0, :data:`SEED_LIMIT`]."""
    seed = check_int(name, seed, minimum=0)
    if seed > SEED_LIMIT:
        raise ValueError(f"{name} must be at most 2^32 - 1 = {SEED_LIMIT:,} (NumPy's, torch's and Gymnasium's "
                         f"seeds), got {seed:,}")
    return seed


def machine_memory() -> int:
    """This machine's physical memory in bytes."""
    import os

    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # not a POSIX system: assume 8 GiB
        return 8 * 2**30


def _size(n: float) -> str:
    units = ("B", "KiB", "MiB", "GiB", "TiB", "PiB")
    for unit in units[:-1]:
        if n < 1024:
            return f"{n:,.0f} {unit}"
        n /= 1024
    return f"{n:,.0f} {units[-1]}"


def check_count(name: str, value: Any, minimum: int = 1, maximum: int = COUNT_LIMIT, item_bytes: int = 0) -> int:
    """A count the user passes (games, steps, seeds, workers...): an integer in [``minimum``,
    ``maximum``] whose items, ``item_bytes`` each, fit in half of this machine's memory.

    Examples
    --------
    >>> check_count("episodes", 100, item_bytes=20_000)
    100
    """
    value = check_int(name, value, minimum)
    if value > maximum:
        raise ValueError(f"{name} must be at most {maximum:,}, got {value:,}")
    room = machine_memory() // 2
    if item_bytes and value * item_bytes > room:
        raise ValueError(f"{name} = {value:,} needs about {_size(value * item_bytes)} of memory for its records; "
                         f"this machine has {_size(2 * room)} (at most {room // item_bytes:,} fit in half of it)")
    return value


def check_positive(name: str, value: Any, allow_zero: bool = False) -> float:
    """``value`` as a float if it is a finite number > 0 (>= 0 with ``allow_zero``)."""
    bound = ">= 0" if allow_zero else "> 0"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise ValueError(f"{name} must be a finite number {bound}, got {value!r}")
    value = float(value)
    if not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        raise ValueError(f"{name} must be a finite number {bound}, got {value!r}")
    return value


def check_choice(name: str, value: Any, choices) -> Any:
    """``value`` if it is one of ``choices``, else a ``ValueError`` listing them."""
    choices = list(choices)
    if value not in choices:
        raise ValueError(f"unknown {name} {value!r}; choose from {', '.join(map(str, choices))}")
    return value


@dataclasses.dataclass(frozen=True)
class Config:
    """Base of the configuration dataclasses: ``replace``, ``to_dict``, ``from_dict``."""

    def replace(self, **changes):
        """A copy with some fields changed (an unknown field is refused)."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ValueError(f"unknown {type(self).__name__} fields: {sorted(unknown)}")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """The fields as a JSON-ready dict (tuples become lists)."""
        return {k: _listify(v) for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict):
        """Rebuild from :meth:`to_dict`'s output; unknown fields are refused."""
        if not isinstance(data, dict):
            raise ValueError(f"{cls.__name__} needs a dict, got {type(data).__name__}")
        unknown = set(data) - {f.name for f in dataclasses.fields(cls)}
        if unknown:
            raise ValueError(f"unknown {cls.__name__} fields: {sorted(unknown)}")
        return cls(**{k: _tuplify(v) for k, v in data.items()})


def _listify(value):
    if isinstance(value, tuple):
        return [_listify(v) for v in value]
    return value


def _tuplify(value):
    if isinstance(value, list):
        return tuple(_tuplify(v) for v in value)
    return value
