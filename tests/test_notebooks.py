"""Every chapter executed by papermill in the quick profile, then a strict book build.

The chapters run in book order into a temporary book folder, with generated data
in a temporary folder too, so nothing from an earlier build is reused.
"""

import re

import pytest

from dkrc_lib import pipeline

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
    report = (html_dir / "chapters" / "99_report.html").read_text()
    assert "el-eom" in report and "reproduced" in report
