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


_VERDICT = re.compile(r'<span class="verdict-tag"[^>]*>(.*?)</span>', re.S)
_INTERVAL = re.compile(r'<div class="verdict-interval">(.*?)</div>', re.S)


def report_rows(page: str) -> list[tuple[str, str, list[str]]]:
    """``(verdict, claim id, intervals)`` of every row of the report's ledger table."""
    out = []
    for row in _ROW.findall(page):
        cells = _CELL.findall(row)
        tag = _VERDICT.search(cells[0]) if cells else None
        if tag is None or len(cells) < 2:
            continue
        text = lambda x: _html.unescape(_TAG.sub("", x)).strip()  # noqa: E731
        out.append((text(tag.group(1)), text(cells[1]), [text(i) for i in _INTERVAL.findall(cells[0])]))
    return out


def missing_ledger_rows(frame, page: str) -> list[tuple[str, str]]:
    """The ``(claim id, verdict)`` pairs of a ledger frame that no row of the report shows: a row
    shows a pair when its verdict tag is exactly the verdict (so "reproduced" is not found in a
    row that says "not reproduced") and its claim-id cell is the id."""
    shown = {(verdict, claim_id) for verdict, claim_id, _ in report_rows(page)}
    return [(c, v) for c, v in zip(frame["id"], frame["verdict"]) if (v, c) not in shown]
