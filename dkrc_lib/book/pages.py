"""How a chapter's page shows itself to a reader: the parameters it ran with, and its tables.

Every chapter calls :func:`setup` once (pandas shows whole texts, never "...") and
shows :func:`ran_with`, the line "ran with profile=..., seed=..." computed from the
values its parameters had in this execution (papermill's injected cell is removed
from the page, so the parameters cell alone would show the defaults). :func:`table`
shows a frame with its numbers rounded.
"""

from __future__ import annotations

from typing import Mapping

import pandas as pd

__all__ = ["setup", "ran_with", "ran_with_text", "table", "report_table_html"]


def setup() -> None:
    """Pandas display options for the book: whole cell texts and every column."""
    pd.set_option("display.max_colwidth", None)
    pd.set_option("display.max_columns", None)
    pd.set_option("display.width", 200)
    pd.set_option("display.precision", 3)


def ran_with_text(chapter: str, namespace: Mapping) -> str:
    """``"ran with profile=quick, seed=0, n_checks=10000"``: each parameter ``chapter`` declares,
    with its value in ``namespace`` (the notebook's globals)."""
    return "ran with " + ", ".join(_assignments(chapter, namespace))


def _assignments(chapter: str, namespace: Mapping) -> list[str]:
    from .pipeline import chapter_parameters

    names = list(chapter_parameters(chapter))
    missing = [n for n in names if n not in namespace]
    if missing:
        raise KeyError(f"chapter {chapter}: parameters {missing} are not defined in the namespace given")
    return [f"{n}={namespace[n]}" for n in names]


def ran_with(chapter: str, namespace: Mapping):
    """The line :func:`ran_with_text` as Markdown, with the library's version, to ``display``."""
    from IPython.display import Markdown

    from .. import __version__

    values = ", ".join(f"`{item}`" for item in _assignments(chapter, namespace))
    return Markdown(f"This page ran with {values} (dkrc_lib {__version__}).")


def table(frame: pd.DataFrame, formats: Mapping[str, str] | None = None, precision: int = 3,
          hide_index: bool = False):
    """``frame`` as a styled table: floats to ``precision`` decimals, or as ``formats`` says per
    column (``{"mean return": "{:.1f}", "success rate": "{:.0%}"}``)."""
    formats = dict(formats or {})
    unknown = [c for c in formats if c not in frame.columns]
    if unknown:
        raise KeyError(f"no columns {unknown} in the table; its columns are {list(frame.columns)}")
    styler = frame.style
    rest = [c for c in frame.columns if c not in formats]
    if rest:
        styler = styler.format(precision=precision, na_rep="", subset=rest)
    if formats:
        styler = styler.format(formats, na_rep="", subset=list(formats))
    if hide_index:
        styler = styler.hide(axis="index")
    return styler


_VERDICT_COLOURS = {"reproduced": "#d9f2d9", "partly": "#fff2cc", "inconclusive": "#dbe9f6",
                    "not reproduced": "#f8d7da", "not yet tested": "#eeeeee"}


def report_table_html(frame: pd.DataFrame, link_suffix: str = ".html") -> str:
    """The reproduction report's ledger as an HTML table that fits a page 1280 px wide: the verdict
    first, then the claim's id, the claim (with its section), the paper's value, what was measured
    (with its note) and the chapter that measured it (linked); under the verdict, the intervals over
    training seeds and games it rests on; long texts wrap (``table.ledger`` in
    the book's style sheet)."""
    from html import escape

    columns = [("verdict", "verdict"), ("id", "claim id"), ("claim", "claim (section of the paper)"),
               ("paper", "the paper"), ("measured", "measured in this build"), ("evidence", "evidence")]
    out = ['<table class="ledger">', "<colgroup>" + "".join(f'<col class="{c}">' for c, _ in columns) + "</colgroup>",
           "<thead><tr>" + "".join(f"<th>{escape(h)}</th>" for _, h in columns) + "</tr></thead>", "<tbody>"]
    frame = frame.astype(object).where(frame.notna(), "")
    for row in frame.itertuples(index=False):
        evidence = f'<a href="{escape(row.evidence)}{link_suffix}">{escape(row.evidence)}</a>' if row.evidence else ""
        measured = escape(row.measured) + (f"<br><em>{escape(row.note)}</em>" if row.note else "")
        colour = _VERDICT_COLOURS[row.verdict]
        intervals = "".join(f'<div class="verdict-interval">{escape(i)}</div>' for i in (getattr(row, "intervals", None) or []))
        cells = [f'<span class="verdict-tag" style="background:{colour}">{escape(row.verdict)}</span>{intervals}',
                 escape(row.id), f"{escape(row.claim)} <em>(§{escape(str(row.section))})</em>",
                 escape(str(row.paper)), measured, evidence]
        out.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    out += ["</tbody>", "</table>"]
    return "\n".join(out)
