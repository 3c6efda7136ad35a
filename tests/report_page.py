"""Reading the reproduction report's ledger table back from HTML (used by test_ledger and test_notebooks)."""

from __future__ import annotations

import html as _html
import re

_ROW = re.compile(r"<tr\b[^>]*>(.*?)</tr>", re.S | re.I)
_CELL = re.compile(r"<t[dh]\b[^>]*>(.*?)</t[dh]>", re.S | re.I)
_TAG = re.compile(r"<[^>]+>")


def table_rows(page: str) -> list[list[str]]:
    """The text of every cell of every table row of an HTML page (tags removed, entities decoded)."""
    return [[_html.unescape(_TAG.sub("", cell)).strip() for cell in _CELL.findall(row)] for row in _ROW.findall(page)]


_VERDICT = re.compile(r'<span class="verdict-tag" data-method="([^"]*)"[^>]*>(.*?)</span>', re.S)
_INTERVAL = re.compile(r'<div class="verdict-interval">(.*?)</div>', re.S)
_CLAIM = re.compile(r'<span class="claim-id">(.*?)</span>', re.S)
_CELLS = re.compile(r'<td\b[^>]*>(.*?)</td>', re.S)


def _text(x: str) -> str:
    return _html.unescape(_TAG.sub("", x)).strip()


def report_rows(page: str) -> list[tuple[str, str, str, list[str]]]:
    """``(claim id, method, verdict, intervals)`` of every verdict of the report's ledger table
    (method "" for a claim about no method)."""
    out = []
    for row in _ROW.findall(page):
        claim = _CLAIM.search(row)
        if claim is None:
            continue
        for cell in _CELLS.findall(row):
            for entry in cell.split("<hr>"):
                tag = _VERDICT.search(entry)
                if tag is not None:
                    out.append((_text(claim.group(1)), tag.group(1), _text(tag.group(2)),
                                [_text(i) for i in _INTERVAL.findall(entry)]))
    return out


def missing_ledger_rows(frame, page: str) -> list[tuple[str, str, str]]:
    """The ``(claim id, method, verdict)`` of a ledger frame that no verdict of the report shows: a
    verdict shows one when its tag is exactly the verdict (so "reproduced" is not found in a tag
    that says "not reproduced"), its method is the method, and its row is the claim's."""
    shown = {(c, m, v) for c, m, v, _ in report_rows(page)}
    methods = [m if isinstance(m, str) else "" for m in frame["method"]]  # None (or NaN) for no method
    return [(c, m, v) for c, m, v in zip(frame["id"], methods, frame["verdict"]) if (c, m, v) not in shown]
