"""How a chapter's page shows itself to a reader: the parameters it ran with, and its tables.

Every chapter calls :func:`setup` once (pandas shows whole texts, never "...") and
shows :func:`ran_with`, the line "ran with profile=..., seed=..." computed from the
values its parameters had in this execution (papermill's injected cell is removed
from the page, so the parameters cell alone would show the defaults). :func:`table`
shows a frame with its numbers rounded.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Mapping

import pandas as pd

__all__ = ["setup", "ran_with", "ran_with_text", "table", "download", "downloads_dir", "report_table_html"]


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


def _declared(chapter: str) -> list[str]:
    """The names of the parameters ``chapter`` declares: from the pipeline's note to the kernel
    (:data:`~dkrc_lib.book.layout.PARAMETERS_ENV`) when it names this chapter, else read from it."""
    from .layout import PARAMETERS_ENV, chapter_parameters

    stem, _, names = os.environ.get(PARAMETERS_ENV, "").partition(":")
    if stem == chapter and names:
        return names.split(",")
    return list(chapter_parameters(chapter))


def _assignments(chapter: str, namespace: Mapping) -> list[str]:
    names = _declared(chapter)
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


def downloads_dir() -> Path:
    """The folder of the book's CSV files: ``<book>/_static/downloads``, in the book folder of
    ``$DKRC_BOOK_DIR`` (:data:`~dkrc_lib.book.layout.BOOK_DIR_ENV`, set for a chapter's kernel
    by the pipeline) or the repository's ``book/``."""
    from .layout import BOOK_DIR, BOOK_DIR_ENV, DOWNLOADS

    return Path(os.environ.get(BOOK_DIR_ENV) or BOOK_DIR) / DOWNLOADS


def download(frame: pd.DataFrame, name: str) -> str:
    """Write ``frame`` to ``<name>.csv`` beside the book, whole or not at all, and return the HTML
    of a link to it from a chapter's page. The file has one header line and one line per row of
    the table: the index becomes the first column(s), levels of the columns are joined by " / ",
    and every value is unrounded (``pandas.read_csv`` reads it back).

    Raises
    ------
    ValueError
        If ``name`` is not a plain file name (lower-case letters, digits and dashes).
    """
    from ..artifacts import atomic_write_bytes
    from .layout import DOWNLOADS

    if not isinstance(name, str) or not re.fullmatch(r"[a-z0-9][a-z0-9-]*", name):
        raise ValueError(f"a download's name is lower-case letters, digits and dashes, got {name!r}")
    flat = frame.copy()
    if isinstance(flat.columns, pd.MultiIndex):
        flat.columns = [" / ".join(str(x) for x in c if str(x)) for c in flat.columns]
    index_names = [n if n is not None else ("index" if flat.index.nlevels == 1 else f"level {i}")
                   for i, n in enumerate(flat.index.names)]
    flat = flat.rename_axis(index_names).reset_index()
    atomic_write_bytes(downloads_dir() / f"{name}.csv", flat.to_csv(index=False).encode())
    return (f'<a class="dkrc-download" href="../{DOWNLOADS.as_posix()}/{name}.csv" download>'
            f"download this table (CSV)</a>")


def figure_html(fig, alt: str, caption: str = "") -> str:
    """A matplotlib figure as HTML that carries its image inside it (a PNG data URI) with a real
    alt text: a figure another page pastes by ``{glue}`` with ``:doc:`` (MyST-NB's pasted images
    take their file name as alt text). The figure is closed."""
    import base64
    import io
    from html import escape

    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, bbox_inches="tight")
    plt.close(fig)
    data = base64.b64encode(buf.getvalue()).decode()
    figcaption = f"<figcaption>{escape(caption)}</figcaption>" if caption else ""
    return (f'<figure class="dkrc-figure"><img alt="{escape(alt)}" src="data:image/png;base64,{data}"'
            f' style="max-width: 100%">{figcaption}</figure>')


def table(frame: pd.DataFrame, formats: Mapping[str, str] | None = None, precision: int = 3,
          hide_index: bool = False, download_as: str | None = None):
    """``frame`` as a styled table: floats to ``precision`` decimals, or as ``formats`` says per
    column (``{"mean return": "{:.1f}", "success rate": "{:.0%}"}``). With ``download_as`` the
    frame is also written as CSV (:func:`download`) and the table's caption links to it."""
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
    if download_as is not None:
        styler = styler.set_caption(download(frame, download_as))
    return styler


_VERDICT_COLOURS = {"reproduced": "#d9f2d9", "partly": "#fff2cc", "inconclusive": "#dbe9f6",
                    "not reproduced": "#f8d7da", "not yet tested": "#eeeeee"}


EVIDENCE_CHARS = 200
"""Characters of the one line of evidence a ledger cell shows before its details are unfolded."""


def one_line(text: str, limit: int = EVIDENCE_CHARS) -> str:
    """The first clause of ``text`` (up to its first "; " outside brackets: a chapter records what
    a verdict rests on first), cut at a word to ``limit`` characters with an ellipsis: the line of
    evidence a ledger cell shows folded."""
    text, depth, end = text.strip(), 0, None
    for i, ch in enumerate(text):
        depth += {"(": 1, "[": 1, ")": -1, "]": -1}.get(ch, 0)
        if depth <= 0 and text.startswith("; ", i):
            end = i
            break
    first = text if end is None else text[:end]
    if len(first) <= limit:
        return first + (" ..." if end is not None else "")
    return first[:limit].rsplit(" ", 1)[0] + " ..."


def _verdict_cell(rows: list, link_suffix: str) -> str:
    """One method's verdict(s) of a claim, to scan: the tag, what it judged, one line of what was
    measured and the chapter (linked); folded below (``<details>``), the parts, the intervals,
    all that was measured and the note."""
    from html import escape

    out = []
    for row in rows:
        colour = _VERDICT_COLOURS[row.verdict]
        method = escape(row.method or "")
        html = f'<span class="verdict-tag" data-method="{method}" style="background:{colour}">{escape(row.verdict)}</span>'
        if row.judged:
            html += f' <span class="verdict-judged">{escape(row.judged)}</span>'
        if row.measured:
            html += f'<div class="verdict-line">{escape(one_line(row.measured))}</div>'
        if row.evidence:
            html += f'<div class="verdict-evidence"><a href="{escape(row.evidence)}{link_suffix}">{escape(row.evidence)}</a></div>'
        details = ""
        parts = row.parts or {}
        if parts:
            details += '<ul class="verdict-parts">' + "".join(
                f"<li>{escape(p)}: <em>{escape(o)}</em></li>" for p, o in parts.items()) + "</ul>"
        details += "".join(f'<div class="verdict-interval">{escape(i)}</div>' for i in (row.intervals or []))
        if row.measured:
            details += f'<div class="verdict-measured">{escape(row.measured)}</div>'
        if row.note:
            details += f'<div class="verdict-note"><em>{escape(row.note)}</em></div>'
        if details:
            folded = [w for w, there in (("parts", parts), ("intervals", row.intervals), ("all measured", row.measured),
                                         ("note", row.note)) if there]
            html += (f'<details class="verdict-details"><summary>{escape(", ".join(folded))}</summary>'
                     f"{details}</details>")
        out.append(html)
    return "<hr>".join(out)


def report_table_html(frame: pd.DataFrame, link_suffix: str = ".html") -> str:
    """The reproduction report's ledger as an HTML table a reader can scan at 1280 px: one row per
    claim, with the claim (its id first, its section last) and the paper's value, then the verdict on the
    paper's method as the paper states it and on the book's working method (one cell across both
    for a claim about no method). Each verdict shows its tag, what it judged, one line of what was
    measured and the chapter that measured it (linked); the outcome of each part, the intervals
    over training seeds and games it rests on, all that was measured and the note are folded
    below it (``table.ledger`` in the book's style sheet)."""
    from html import escape

    columns = [("claim", "claim (its id; section of the paper)"), ("paper", "the paper"),
               ("method", "the paper's method, as it states it"), ("method", "the book's working method")]
    out = ['<table class="ledger">', "<colgroup>" + "".join(f'<col class="{c}">' for c, _ in columns) + "</colgroup>",
           "<thead><tr>" + "".join(f"<th>{escape(h)}</th>" for _, h in columns) + "</tr></thead>", "<tbody>"]
    frame = frame.astype(object).where(frame.notna(), "")
    for claim_id, rows in frame.groupby("id", sort=False):
        rows = list(rows.itertuples(index=False))
        first = rows[0]
        cells = [f'<td><span class="claim-id">{escape(claim_id)}</span> {escape(first.claim)}'
                 f" <em>(§{escape(str(first.section))})</em></td>",
                 f"<td>{escape(str(first.paper))}</td>"]
        by_method = {m: [r for r in rows if r.method == m] for m in ("paper", "working")}
        if any(by_method.values()):
            cells += [f"<td>{_verdict_cell(by_method[m], link_suffix)}</td>" if by_method[m] else
                      '<td><span class="verdict-none">judged on the paper\'s method alone: the book\'s working'
                      " method does not use that part of the recipe</span></td>" for m in ("paper", "working")]
        else:
            cells.append(f'<td colspan="2">{_verdict_cell(rows, link_suffix)}</td>')
        out.append("<tr>" + "".join(cells) + "</tr>")
    out += ["</tbody>", "</table>"]
    return "\n".join(out)
