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


def missing_ledger_rows(frame, page: str) -> list[tuple[str, str]]:
    """The ``(claim id, verdict)`` pairs of a ledger frame that no row of the page shows.

    A row shows a pair when its first cell is the claim id and one of its cells is exactly
    the verdict (so "reproduced" is not found in a row that says "not reproduced").
    """
    rows = table_rows(page)
    missing = []
    for claim_id, verdict in zip(frame["id"], frame["verdict"]):
        if not any(cells and cells[0] == claim_id and verdict in cells[1:] for cells in rows):
            missing.append((claim_id, verdict))
    return missing
