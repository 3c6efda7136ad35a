"""The claims ledger: what each chapter measured for the paper's claims, and its verdict.

A chapter opens a :class:`Ledger`, records one row per claim it tests, and saves
it to ``data/results/<profile>/ledger/<chapter>.json`` (replacing that chapter's
rows from an earlier run). The reproduction report merges every chapter's rows
with the registry in ``data/paper/claims.json``: a claim no chapter recorded is
"not yet tested".
"""

from __future__ import annotations

import datetime as _dt
from pathlib import Path

import pandas as pd

from ..artifacts import read_json, write_json
from .. import paper
from ..reads import record_read
from ..paths import results_dir
from ..profiles import get_profile

__all__ = ["VERDICTS", "METHODS", "Ledger", "load_rows", "report_frame", "verdict_counts", "undecided_frame",
           "compare_builds"]

VERDICTS = ("reproduced", "partly", "inconclusive", "not reproduced", "not yet tested")
"""*inconclusive*: the interval of the statistic a verdict rests on straddles its threshold
(:mod:`dkrc_lib.evaluate.uncertainty`)."""


def _ledger_dir(profile: str) -> Path:
    return results_dir(get_profile(profile).name) / "ledger"


class Ledger:
    """The rows one chapter records in one build.

    Parameters
    ----------
    chapter
        The chapter's file stem (e.g. ``"01_euler_lagrange"``): the report links to it.
    profile
        The build's profile (rows of different profiles are kept apart).
    """

    def __init__(self, chapter: str, profile: str):
        self.chapter = chapter
        self.profile = get_profile(profile).name
        self.rows: list[dict] = []

    def record(self, claim_id: str, measured: str, verdict, note: str = "", intervals=(),
               method: str | None = None) -> None:
        """Record what was measured for ``claim_id`` and the verdict.

        ``verdict`` is a :class:`~dkrc_lib.book.verdicts.Judgement` (its parts are kept and shown)
        or one of :data:`VERDICTS`. A claim about a method (one with ``methods`` in the registry)
        is recorded once per method: ``method`` is ``"paper"`` (the method as the paper states
        it) or ``"working"`` (the book's working method); a claim about no method takes none.
        ``intervals`` are the lines (:meth:`~dkrc_lib.evaluate.uncertainty.Interval.describe`)
        of the intervals over training seeds and games that the verdict rests on; the report
        shows them beside the verdict. A :class:`~dkrc_lib.book.verdicts.Judgement`'s
        ``undecided`` (each inconclusive part's interval, threshold and the seeds it would need to
        decide) is kept with the row.

        Raises
        ------
        KeyError
            If the claim is not in the registry.
        ValueError
            If the verdict is not one of :data:`VERDICTS`, the method is not one the claim
            judges, or the claim was already recorded for that method by this chapter.
        """
        entry = paper.claim(claim_id)
        methods = entry.get("methods", {})
        if methods and method not in methods:
            raise ValueError(f"claim {claim_id!r} is about a method: record it with method= one of "
                             f"{sorted(methods)}, got {method!r}")
        if not methods and method is not None:
            raise ValueError(f"claim {claim_id!r} is about no method: record it without method=, got {method!r}")
        parts = dict(getattr(verdict, "parts", {}))
        undecided = list(getattr(verdict, "undecided", []))
        verdict = getattr(verdict, "verdict", verdict)
        if verdict not in VERDICTS:
            raise ValueError(f"verdict must be one of {VERDICTS}, got {verdict!r}")
        if any(r["claim_id"] == claim_id and r.get("method") == method for r in self.rows):
            which = f" for method {method!r}" if method else ""
            raise ValueError(f"claim {claim_id!r} already recorded{which} by {self.chapter}")
        if isinstance(intervals, str) or not all(isinstance(i, str) for i in intervals):
            raise TypeError("intervals must be a sequence of strings (Interval.describe(...))")
        self.rows.append({"claim_id": claim_id, "method": method, "measured": str(measured), "verdict": verdict,
                          "parts": parts, "note": note, "intervals": list(intervals), "undecided": undecided})

    def save(self) -> Path:
        """Write this chapter's rows (atomically); returns the file."""
        payload = {
            "chapter": self.chapter,
            "profile": self.profile,
            "written": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "rows": self.rows,
        }
        return write_json(_ledger_dir(self.profile) / f"{self.chapter}.json", payload)

    def frame(self) -> pd.DataFrame:
        """This chapter's rows as a table, with the claims' text."""
        return pd.DataFrame(
            [{"claim": paper.claim(r["claim_id"])["claim"], **r} for r in self.rows]
        )


def load_rows(profile: str, chapters: list[str] | None = None) -> list[dict]:
    """Every recorded row of a profile's build (optionally only some chapters)."""
    rows = []
    folder = _ledger_dir(profile)
    for path in sorted(folder.glob("*.json")):
        record_read(path)  # the report depends on the chapters' rows
        data = read_json(path)
        if chapters is not None and data["chapter"] not in chapters:
            continue
        for row in data["rows"]:
            rows.append({**row, "chapter": data["chapter"], "written": data["written"]})
    return rows


METHODS = ("paper", "working")
"""The two methods a claim about a method is judged on: as the paper states it, and the book's working one."""


def report_frame(profile: str, chapters: list[str] | None = None) -> pd.DataFrame:
    """The whole ledger: every claim of the registry, one row per method it is judged on (those
    of :data:`METHODS` its entry names: both for a claim about a method, the paper's alone for a
    claim about a part of the paper's recipe that the working method does not have; one row with
    ``method`` None for a claim about no method), with
    what was recorded or "not yet tested"; a (claim, method) recorded by two chapters has a row
    for each."""
    recorded: dict[tuple, list[dict]] = {}
    for row in load_rows(profile, chapters):
        recorded.setdefault((row["claim_id"], row.get("method")), []).append(row)
    out = []
    for c in paper.claims():
        methods = c.get("methods", {})
        for method in ([m for m in METHODS if m in methods] if methods else (None,)):
            rows = recorded.get((c["id"], method)) or [
                {"measured": "", "verdict": "not yet tested", "note": "", "chapter": None, "intervals": [],
                 "parts": {}, "undecided": []}
            ]
            for r in rows:
                out.append(
                    {
                        "id": c["id"],
                        "section": c["section"],
                        "claim": c["claim"],
                        "paper": c["paper_value"],
                        "method": method,
                        "judged": methods.get(method, "") if method else "",
                        "measured": r["measured"],
                        "verdict": r["verdict"],
                        "parts": dict(r.get("parts", {})),
                        "note": r["note"],
                        "intervals": list(r.get("intervals", [])),
                        "undecided": list(r.get("undecided", [])),
                        "evidence": r["chapter"],
                    }
                )
    return pd.DataFrame(out)


def verdict_counts(frame: pd.DataFrame) -> pd.DataFrame:
    """How many claims have each verdict, for the paper's method, for the working method, and
    for the claims about no method (columns), counting each (claim, method) once, with the
    verdict of the first chapter that recorded it."""
    first = frame.drop_duplicates(["id", "method"], keep="first")
    column = first["method"].map({"paper": "the paper's method", "working": "the working method"}).fillna(
        "claims about no method")
    table = pd.crosstab(first["verdict"], column).reindex(index=list(VERDICTS), fill_value=0)
    cols = ["the paper's method", "the working method", "claims about no method"]
    return table.reindex(columns=cols, fill_value=0).rename_axis(index="verdict", columns=None)


def undecided_frame(frame: pd.DataFrame, wide_seeds: int) -> pd.DataFrame:
    """One row per inconclusive part of each inconclusive verdict (each (claim, method) once, as
    in :func:`verdict_counts`): the interval, the threshold it straddles, the training seeds it was
    computed from, the seeds it would need to decide at the spread it measured, and whether
    ``wide_seeds`` seeds would ("no number" when the estimate is on the threshold, "?" when the
    part had no interval to scale: no game, or a subset of too few seeds' games)."""
    first = frame.drop_duplicates(["id", "method"], keep="first")
    rows = []
    for _, r in first[first["verdict"] == "inconclusive"].iterrows():
        for u in r["undecided"] or [{"part": "", "interval": None, "threshold": None, "seeds": None,
                                     "seeds_needed": None}]:
            needed = u["seeds_needed"]
            if u["interval"] is None or u["threshold"] is None:  # no interval of enough seeds to scale
                within = "?"
            elif needed is None:
                within = "no number"
            else:
                within = "yes" if needed <= wide_seeds else "no"
            method = r["method"] if isinstance(r["method"], str) else ""  # None or NaN: no method
            rows.append({"claim": r["id"], "method": method, "judged": r["judged"],
                         "part": u["part"], "interval": u["interval"] or "", "threshold": u["threshold"],
                         "seeds": u["seeds"], "seeds needed": needed,
                         f"decided by {wide_seeds} seeds": within})
    columns = ["claim", "method", "judged", "part", "interval", "threshold", "seeds", "seeds needed",
               f"decided by {wide_seeds} seeds"]
    return pd.DataFrame(rows, columns=columns)


def compare_builds(profile_a: str, profile_b: str) -> pd.DataFrame:
    """The verdicts of two builds side by side, e.g. on disjoint training seeds (``paper`` and
    ``paper-alt-seeds``): one row per (claim, method, chapter) that both builds tested.

    ``agree`` is true when the verdicts are equal or one of them is *inconclusive* (an interval
    that straddles its threshold does not contradict a firm verdict); a firm verdict that
    flips between the builds is a disagreement.

    Raises
    ------
    ValueError
        If either build has recorded no verdict.
    """
    frames = {}
    for p in (profile_a, profile_b):
        rows = [{**r, "method": r.get("method") or ""} for r in load_rows(p) if r["verdict"] != "not yet tested"]
        if not rows:
            raise ValueError(f"the {get_profile(p).name} build has recorded no verdict: run its chapters first")
        frames[p] = pd.DataFrame(rows).set_index(["claim_id", "method", "chapter"])["verdict"]
    both = pd.concat([frames[profile_a].rename(f"verdict ({profile_a})"),
                      frames[profile_b].rename(f"verdict ({profile_b})")], axis=1, join="inner")
    a, b = both.iloc[:, 0], both.iloc[:, 1]
    both["agree"] = (a == b) | (a == "inconclusive") | (b == "inconclusive")
    return both.reset_index()
