"""The chapters' parameters: read from each chapter's ``parameters`` cell, checked before any run.

A chapter declares its parameters in the cell tagged ``parameters``, one per line,
with a default, an optional *kind* as a string annotation, and a comment that says
what it is::

    profile = "paper"  # "quick" (CI) or "paper"
    seed = 0  # training seed of the model shown in detail
    n_checks: "int in [1, inf)" = 10_000  # random (state, torque) pairs
    horizons: "ints in [1, inf)" = [1, 2, 5]  # prediction horizons (steps)
    noise_low: "float in (0, 1]" = 0.6  # lower bound of the noise ratio

A kind is ``int``, ``float``, ``ints`` (a non-empty list of ints), ``floats``, ``str``
or ``bool``, optionally followed by ``in`` and an interval (``[a, b]``, ``(a, b]``, ...,
``inf`` for no bound; for ``str``, a set of choices ``{a, b}``), and optionally by ``or None`` (then ``None`` is accepted too,
e.g. for "the profile's value"). A parameter without a kind takes the type of its default.
``profile`` must be a known profile and ``seed`` a non-negative integer.
:func:`check_parameters` refuses, before anything runs, an unknown name (listing the
chapter's names) and a value of the wrong type or outside the interval.
"""

from __future__ import annotations

import ast
import math
import re
from dataclasses import dataclass

from ..config import COUNT_LIMIT, SEED_LIMIT
from ..profiles import get_profile
from ..workers import max_workers

__all__ = ["Parameter", "parse_kind", "read_parameters", "check_parameters"]

_KIND = re.compile(r"^\s*(int|float|ints|floats|str|bool)\s*(?:in\s*([\[(])\s*(\S+)\s*,\s*(\S+)\s*([\])]))?\s*$")
_LIST_LIMIT = 1000
"""The most values a list parameter takes (each is a study's row or curve point)."""
_CHOICES = re.compile(r"^\s*str\s+in\s*\{(.*)\}\s*$")


@dataclass(frozen=True)
class Parameter:
    """One parameter of a chapter: its name, default, kind and help text."""

    name: str
    default: object
    kind: str
    help: str = ""

    def check(self, value):
        """``value`` converted to the parameter's kind, or a ``ValueError`` naming the parameter."""
        if self.name == "profile":
            return get_profile(value).name
        if value is None and self.kind.rstrip().endswith(" or None"):
            return None
        choices = _choices(self.kind)
        if choices is not None:
            if not isinstance(value, str) or value not in choices:
                raise ValueError(f"parameter {self.name} must be one of {', '.join(choices)}, got {value!r}")
            return value
        base, lo, lo_closed, hi, hi_closed = parse_kind(self.kind)
        items = value if base in ("ints", "floats") else [value]
        if base in ("ints", "floats") and (not isinstance(value, (list, tuple)) or not value):
            raise ValueError(f"parameter {self.name} must be a non-empty list ({self.kind}), got {value!r}")
        out = []
        for item in items:
            if base in ("int", "ints"):
                ok = isinstance(item, int) and not isinstance(item, bool)
            elif base in ("float", "floats"):
                ok = isinstance(item, (int, float)) and not isinstance(item, bool) and math.isfinite(item)
                item = float(item) if ok else item
            elif base == "str":
                ok = isinstance(item, str)
            else:
                ok = isinstance(item, bool)
            if not ok:
                raise ValueError(f"parameter {self.name} must be {self._kind_words()}, got {value!r}")
            if lo is not None and (item < lo or (item == lo and not lo_closed)) \
                    or hi is not None and (item > hi or (item == hi and not hi_closed)):
                raise ValueError(f"parameter {self.name} must be {self._kind_words()}, got {value!r}")
            if base in ("int", "ints") and hi is None and item > COUNT_LIMIT:  # a count: "[1, inf)"
                raise ValueError(f"parameter {self.name} must be at most {COUNT_LIMIT:,} (no chapter does more of "
                                 f"anything in a day), got {item!r}")
            if self.name == "workers" and item > (most := max_workers()):  # the machine's bound, not the kind's
                raise ValueError(f"parameter workers must be at most {most} on this machine (a GiB of "
                                 f"memory each), got {item!r}")
            out.append(item)
        if base in ("ints", "floats") and len(out) > _LIST_LIMIT:
            raise ValueError(f"parameter {self.name} takes at most {_LIST_LIMIT} values, got {len(out):,}")
        return out if base in ("ints", "floats") else out[0]

    def _kind_words(self) -> str:
        base = parse_kind(self.kind)[0]
        words = {"int": "an integer", "float": "a number", "ints": "a list of integers",
                 "floats": "a list of numbers", "str": "a string", "bool": "True or False"}[base]
        kind = self.kind.rstrip()
        optional = kind.endswith(" or None")
        interval = kind.removesuffix(" or None").partition(" in ")[2].strip()
        words = f"{words} in {interval}" if interval else words
        return f"{words}, or None" if optional else words


def _choices(kind: str) -> list[str] | None:
    """The choices of a kind such as ``"str in {serial, ray}"`` (None for any other kind)."""
    match = _CHOICES.match(kind.rstrip().removesuffix(" or None"))
    if not match:
        return None
    choices = [c.strip() for c in match.group(1).split(",") if c.strip()]
    if not choices:
        raise ValueError(f"no choices in the parameter kind {kind!r}")
    return choices


def parse_kind(kind: str):
    """``(base, low, low_closed, high, high_closed)`` of a kind such as ``"int in [1, inf)"``
    (``("str", None, True, None, True)`` for ``"str in {a, b}"``)."""
    if _choices(kind) is not None:
        return "str", None, True, None, True
    match = _KIND.match(kind.rstrip().removesuffix(" or None"))
    if not match:
        raise ValueError(f"unknown parameter kind {kind!r}")
    base, left, lo, hi, right = match.groups()
    if left is None:
        return base, None, True, None, True
    if base in ("str", "bool"):
        raise ValueError(f"a {base} parameter takes no interval: {kind!r}")
    bound = lambda text: None if text.lstrip("+-") == "inf" else float(text)  # noqa: E731
    return base, bound(lo), left == "[", bound(hi), right == "]"


def _infer_kind(name: str, default) -> str:
    if name == "seed":
        return f"int in [0, {SEED_LIMIT}]"
    if isinstance(default, bool):
        return "bool"
    if isinstance(default, int):
        return "int"
    if isinstance(default, float):
        return "float"
    if isinstance(default, str):
        return "str"
    if isinstance(default, (list, tuple)) and default and all(isinstance(v, int) and not isinstance(v, bool)
                                                               for v in default):
        return "ints"
    if isinstance(default, (list, tuple)) and default and all(isinstance(v, (int, float)) for v in default):
        return "floats"
    raise ValueError(f"parameter {name}: give it a kind, its default {default!r} has none")


def read_parameters(source: str) -> dict[str, Parameter]:
    """The parameters declared by the source of a ``parameters`` cell, in order.

    Raises
    ------
    ValueError
        If a line is not ``name = literal`` or ``name: "kind" = literal``, or a kind is unknown.
    """
    try:
        tree = ast.parse(source)
    except SyntaxError as err:
        raise ValueError(f"the parameters cell does not parse: {err}") from None
    lines = source.splitlines()
    params: dict[str, Parameter] = {}
    for node in tree.body:
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and node.value is not None:
            name, value_node = node.target.id, node.value
            if not (isinstance(node.annotation, ast.Constant) and isinstance(node.annotation.value, str)):
                raise ValueError(f"parameter {name}: its kind must be a string such as \"int in [1, inf)\"")
            kind = node.annotation.value
        elif isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
            name, value_node, kind = node.targets[0].id, node.value, None
        else:
            raise ValueError(f"line {node.lineno} of the parameters cell is not 'name = value'")
        try:
            default = ast.literal_eval(value_node)
        except ValueError:
            raise ValueError(f"parameter {name}: its default is not a literal") from None
        kind = kind or _infer_kind(name, default)
        line = lines[node.lineno - 1]
        help_text = line.split("#", 1)[1].strip() if "#" in line else ""
        param = Parameter(name, default, kind, help_text)
        if name != "profile":
            param.check(default)  # the default itself must be of its kind
        params[name] = param
    return params


def check_parameters(chapter: str, declared: dict[str, Parameter], values: dict) -> dict:
    """``values`` checked against a chapter's ``declared`` parameters (and converted to their kinds).

    Raises
    ------
    ValueError
        For a name the chapter does not declare, or a value of the wrong kind.
    """
    unknown = [n for n in values if n not in declared]
    if unknown:
        raise ValueError(f"chapter {chapter} has no parameter {unknown[0]!r}; its parameters are "
                         f"{', '.join(declared)}")
    return {name: declared[name].check(value) for name, value in values.items()}
