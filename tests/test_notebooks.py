"""Every chapter executed by papermill in the quick profile, then a strict book build.

The chapters run in book order into a temporary book folder, with generated data
in a temporary folder too, so nothing from an earlier build is reused.
"""

import re

import pytest

import browser
from dkrc_lib.book import ledger, paper, pipeline
from report_page import missing_ledger_rows

pytestmark = pytest.mark.notebooks


@pytest.fixture(scope="module")
def book(tmp_path_factory):
    root = tmp_path_factory.mktemp("book")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("DKRC_DATA_DIR", str(root / "data"))
        yield pipeline.prepare_book_dir(root / "book")


@pytest.mark.parametrize("chapter", pipeline.chapters())
def test_chapter_executes(book, chapter):
    pipeline.run_chapters([chapter], "quick", book, echo=lambda *a, **k: None)
    assert (book / "chapters" / f"{chapter}.ipynb").exists()
    assert not (book / "_failed" / f"{chapter}.ipynb").exists()


def test_every_written_chapter_records_its_claims(book):
    frame = ledger.report_frame("quick")
    stems = pipeline.chapters()
    for claim in paper.claims():
        if claim["chapter"] not in stems:
            continue  # a chapter not written yet
        rows = frame[frame["id"] == claim["id"]]
        assert claim["chapter"] in set(rows["evidence"]), f"{claim['chapter']} recorded no row for {claim['id']}"
        verdicts = set(rows["verdict"])
        assert verdicts <= set(ledger.VERDICTS) - {"not yet tested"}, (claim["id"], verdicts)


@pytest.mark.book
def test_book_builds_strictly_and_offline(book):
    index = pipeline.build_book(book, strict=True)
    html_dir = index.parent
    pages = list(html_dir.rglob("*.html"))
    assert len(pages) >= len(pipeline.chapters()) + 1
    remote = re.compile(r'<(?:script|link|img|iframe)[^>]+(?:src|href)="(?:https?:)?//', re.I)
    offenders = [p.name for p in pages if remote.search(p.read_text(errors="ignore"))]
    assert offenders == [], f"pages loading remote assets: {offenders}"
    assert (html_dir / "_static" / "mathjax" / "tex-chtml.js").exists()
    # the report page shows every recorded claim with its verdict, in the same table row
    report = (html_dir / "chapters" / "99_report.html").read_text()
    frame = ledger.report_frame("quick", [c for c in pipeline.chapters() if c != "99_report"])
    assert missing_ledger_rows(frame, report) == []
    tested = frame[frame["verdict"] != "not yet tested"]
    assert len(tested) > 0 and set(tested["evidence"]) <= set(pipeline.chapters())


@pytest.mark.book
def test_every_page_reads_right_in_a_real_browser(book):
    """Every page opened in headless Chromium: no console error, all math rendered by MathJax,
    every image loaded, every internal link resolves (to a file, and to its anchor)."""
    why_not = browser.available()
    if why_not:
        pytest.skip(f"no browser: {why_not}")
    html_dir = book / "_build" / "html"
    if not (html_dir / "index.html").exists():
        pipeline.build_book(book, strict=True)
    assert len(browser.pages(html_dir)) >= len(pipeline.chapters()) + 1
    assert browser.check_book(html_dir) == {}
