"""Every chapter executed by papermill in the quick profile, then a strict book build.

The chapters run into a temporary book folder, with generated data in a temporary folder too, so
nothing from an earlier build is reused; two at a time (the machine's two cores), each once the
chapters it builds on are done (``execute.BUILDS_ON``): a chapter's quick kernel mostly keeps one
core busy.
"""

import json
import os
import re
from pathlib import Path

import jupytext
import pytest

import browser
import runs
from dkrc_lib import paper
from dkrc_lib.book import animation, build, execute, layout, ledger
from report_page import missing_ledger_rows

ANIMATED = {"chapters/06_strategies.html", "chapters/07_robustness.html", "chapters/08_lunar_lander.html"}
"""The pages that must show an animation of games."""
NOT_OURS: set[str] = set()  # chapters exempt from the reader-first checks (none)

pytestmark = [pytest.mark.notebooks, pytest.mark.xdist_group("chapters")]  # one process: one book


@pytest.fixture(scope="module")
def book(tmp_path_factory):
    root = runs.chapters_root(tmp_path_factory)  # the fault tests' uninterrupted run of their chapter
    root.mkdir()
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("DKRC_DATA_DIR", str(root / "data"))
        yield layout.prepare_book_dir(root / "book")


@pytest.fixture(scope="module")
def executed(book):
    """Every chapter run, two side by side; the error that stopped the run, or None. Its course is
    marked for the fault tests, which wait for one of its chapters (``runs.chapters_root``)."""
    (book.parent / "started").touch()
    try:
        execute.run_chapters(None, "quick", book, echo=lambda *a, **k: None, jobs=2)
    except execute.ChapterFailed as err:
        return str(err)
    finally:
        (book.parent / "ended").touch()
    return None


@pytest.mark.parametrize("chapter", layout.chapters())
def test_chapter_executes(book, executed, chapter):
    assert not (book / "_failed" / f"{chapter}.ipynb").exists(), executed
    assert (book / "chapters" / f"{chapter}.ipynb").exists(), executed or f"{chapter} did not run"


def _stamps(book) -> dict[str, dict]:
    """Each chapter's stamp: what it read (``inputs``) and how it ran (``run``)."""
    return {stem: json.loads((book / "_stamps" / f"{stem}.json").read_text()) for stem in layout.chapters()}


def test_chapters_run_side_by_side_read_nothing_the_other_made_meanwhile(book, executed):
    """``execute.BUILDS_ON`` names every chapter a chapter reuses: of two chapters that ran at the
    same time, neither read a model or a game the other wrote meanwhile (a file of the data folder
    written after both had started)."""
    assert executed is None, executed
    data = (book.parent / "data").resolve()
    reads, windows = {}, {}  # per chapter: the files it read; when it started and ended
    for stem, stamp in _stamps(book).items():
        end = os.path.getmtime(book / "chapters" / f"{stem}.ipynb")  # its executed notebook's time
        reads[stem], windows[stem] = set(stamp["inputs"]["reads"]), (end - stamp["run"]["seconds"], end)
    made = {stem: {p for p in reads[stem] if Path(p).is_relative_to(data) and os.path.getmtime(p) > start + 2.0}
            for stem, (start, _) in windows.items()}  # what it read that was written while it ran
    pairs = [(a, b) for a in windows for b in windows if a < b
             and windows[a][0] < windows[b][1] and windows[b][0] < windows[a][1]]
    assert pairs, "no two chapters ran at the same time"
    shared = {(a, b): sorted(Path(p).name for p in (made[a] | made[b]) & reads[a] & reads[b]) for a, b in pairs}
    assert {pair: files for pair, files in shared.items() if files} == {}


def test_every_written_chapter_records_its_claims(book):
    frame = ledger.report_frame("quick")
    stems = layout.chapters()
    for claim in paper.claims():
        if claim["chapter"] not in stems:
            continue  # a chapter not written yet
        rows = frame[frame["id"] == claim["id"]]
        assert claim["chapter"] in set(rows["evidence"]), f"{claim['chapter']} recorded no row for {claim['id']}"
        verdicts = set(rows["verdict"])
        assert verdicts <= set(ledger.VERDICTS) - {"not yet tested"}, (claim["id"], verdicts)


NOT_LEARNED = {"el-eom", "zoh-matrices", "torque-one-move", "pcc-printed", "el-mpc-range"}
"""Claims about the paper's Euler-Lagrange model and printed matrices: no learned model, no seeds."""


def test_every_verdict_on_a_learned_model_shows_its_interval(book):
    frame = ledger.report_frame("quick")
    tested = frame[frame["verdict"] != "not yet tested"]
    bare = sorted(set(tested.loc[tested["intervals"].map(len) == 0, "id"]) - NOT_LEARNED)
    assert bare == [], f"verdicts on learned models without an interval over seeds: {bare}"
    assert NOT_LEARNED <= set(tested["id"])  # the exemptions are claims the book does test


def _built(book):
    """The book's HTML folder: the strict build the tests before made (the one after the killed
    build), or one of its own when a test runs alone."""
    html_dir = book / "_build" / "html"
    if not (html_dir / "index.html").exists():
        build.build_book(book, strict=True)
    return html_dir


@pytest.mark.book
def test_a_build_killed_while_sphinx_writes_pages_builds_again(book):
    """The HTML build killed (SIGKILL of the command's group) once it has written pages: the next
    strict build succeeds and writes every page (the tests below check that build's pages)."""
    data = book.parent / "data"
    building = runs.start(["build", "--book-dir", str(book)], data)
    runs.kill_when(building, lambda: len(runs.files(book / "_build" / "html" / "chapters", "*.html")) >= 3)
    assert runs.none_left(data)
    index = build.build_book(book, strict=True)
    assert {p.stem for p in (index.parent / "chapters").glob("*.html")} == set(layout.chapters())


DOWNLOADS = {"ledger", "head-to-head", "03-controllers", "05-ddpg-seeds", "06-every-controller", "07-noise",
             "08-lander-controllers", "09-final-models"}
"""Tables whose CSV the book must offer (among others): the ledger, the head-to-head and the
tables the verdicts of chapters 3, 5, 6, 7, 8 and 9 rest on."""


def _cells(row_html: str) -> list[str]:
    return [re.sub(r"<[^>]+>|&nbsp;", "", c).strip() for c in re.findall(r"<t[hd][^>]*>(.*?)</t[hd]>", row_html, re.S)]


@pytest.mark.book
def test_every_table_offered_for_download_opens_in_pandas_and_is_the_table_on_its_page(book):
    """Each link to a CSV file leads to a file of the built site that pandas reads, with a row for
    each row of the page's table (the table the link captions, or the one just before it) and
    that row's label among its values; the status page links the environment."""
    import pandas as pd

    html_dir = _built(book)
    found = set()
    for page in sorted(html_dir.rglob("*.html")):
        text = page.read_text()
        for m in re.finditer(r'class="dkrc-download" href="([^"]+)"', text):
            path = (page.parent / m.group(1)).resolve()
            assert path.is_file() and path.is_relative_to(html_dir.resolve()), (page.name, m.group(1))
            frame = pd.read_csv(path)
            start = text.rfind("<table", 0, m.start())
            body = re.search(r"<tbody>(.*?)</tbody>", text[start:text.find("</table>", start)], re.S).group(1)
            rows = re.findall(r"<tr[^>]*>(.*?)</tr>", body, re.S)
            if path.stem == "ledger":  # the page: a row per claim; the file: per claim and method
                assert len(rows) == frame["id"].nunique() and all(i in body for i in frame["id"])
                found.add(path.stem)
                continue
            assert len(rows) == len(frame), (path.name, len(rows), len(frame))
            values = [{str(v) for v in r} for r in frame.astype(str).itertuples(index=False)]
            for row, vals in zip(rows, values):
                label = _cells(row)[0]
                assert label == "" or label in vals or any(label in v for v in vals), (path.name, label)
            found.add(path.stem)
    assert DOWNLOADS <= found, DOWNLOADS - found
    assert len(pd.read_csv(html_dir / "_static" / "downloads" / "ledger.csv")) == len(ledger.report_frame("quick"))
    env = (html_dir / "_static" / "downloads" / "environment.txt").read_text()
    assert 'href="_static/downloads/environment.txt"' in (html_dir / "status.html").read_text()
    assert "processor:" in env and "torch==" in env and "numerics state:" in env


@pytest.mark.book
def test_book_builds_strictly_and_offline(book):
    html_dir = _built(book)
    pages = list(html_dir.rglob("*.html"))
    assert len(pages) >= len(layout.chapters()) + 1
    remote = re.compile(r'<(?:script|link|img|iframe)[^>]+(?:src|href)="(?:https?:)?//', re.I)
    offenders = [p.name for p in pages if remote.search(p.read_text(errors="ignore"))]
    assert offenders == [], f"pages loading remote assets: {offenders}"
    assert (html_dir / "_static" / "mathjax" / "tex-chtml.js").exists()
    # the report page shows every recorded claim in a row that starts with its verdict, then its id
    report = (html_dir / "chapters" / "99_report.html").read_text()
    frame = ledger.report_frame("quick", [c for c in layout.chapters() if c != "99_report"])
    assert missing_ledger_rows(frame, report) == []
    tested = frame[frame["verdict"] != "not yet tested"]
    assert len(tested) > 0 and set(tested["evidence"]) <= set(layout.chapters())
    # no image is named by its hash: its alt text is the figure's caption
    alts = re.findall(r"<img\b[^>]*>", "".join(p.read_text(errors="ignore") for p in browser.pages(html_dir)))
    bad = [tag[:120] for tag in alts if browser.bad_alt((re.search(r'\balt="([^"]*)"', tag) or [None, None])[1])]
    assert bad == []
    # the animations are there, each under 3 MB
    for page in sorted(ANIMATED):
        text = (html_dir / page).read_text()
        players = [text[i:text.index("</script>", i)] for i in [m.start() for m in re.finditer(
            r'<div class="animation">', text)]]
        assert players, f"{page} shows no animation"
        for player in players:
            assert player.count("data:image/png;base64,") >= 20
            assert len(player.encode()) < animation.MAX_BYTES
    # the front page leads with the verdict counts and the head-to-head of this build
    front = (html_dir / "intro.html").read_text()  # index.html redirects to the root page
    counts = ledger.verdict_counts(frame)
    found = re.search(r'id="what-this-build-found".*?</section>', front, re.S).group(0)
    assert re.sub(r"<[^>]+>", "", found).count("reproduced") >= 2 and "<table" in found
    for column, item in zip(counts.columns, re.findall(r"<li>(.*?)</li>", found, re.S)):
        for verdict in ("reproduced", "partly", "not reproduced"):  # each column's count, in its item
            assert f">{counts.loc[verdict, column]}</span> {verdict}" in item, (column, verdict)
    assert "dkrc-mpc" in found and "DKRC-local" in found and "DDPG" in found
    # the execution-status page has a row per chapter; each chapter offers its notebook
    status = (html_dir / "status.html").read_text()
    for stem in layout.chapters():
        assert f"chapters/{stem}.html" in status
        assert (html_dir / "_sources" / "chapters" / f"{stem}.ipynb").exists()
        assert f"_sources/chapters/{stem}.ipynb" in (html_dir / "chapters" / f"{stem}.html").read_text()
    assert "references" in (html_dir / "bibliography.html").read_text().lower()
    # each page says what it ran with
    for stem in layout.chapters():
        if stem not in NOT_OURS:
            page = (html_dir / "chapters" / f"{stem}.html").read_text()
            assert "This page ran with" in page and "profile=quick" in page, stem


@pytest.mark.parametrize("chapter", [c for c in layout.chapters() if c not in NOT_OURS])
def test_code_fits_the_column_cells_are_short_and_every_figure_is_cited(chapter):
    notebook = jupytext.read(layout.NOTEBOOK_DIR / f"{chapter}.md")
    prose = "\n".join(c.source for c in notebook.cells if c.cell_type == "markdown")
    for cell in notebook.cells:
        if cell.cell_type != "code":
            continue
        long = [line for line in cell.source.splitlines() if len(line) > 88]
        assert long == [], f"{chapter}: lines longer than 88 characters: {long}"
        lines = len(cell.source.splitlines())
        assert lines <= 40, f"{chapter}: a code cell of {lines} lines (at most 40): {cell.source[:60]}"
        figure = cell.metadata.get("mystnb", {}).get("figure")
        if "plt.subplots" in cell.source or "plt.figure" in cell.source:
            assert figure and figure.get("name"), f"{chapter}: a figure without a name: {cell.source[:60]}"
        if figure:
            assert f"{{numref}}`{figure['name']}`" in prose, f"{chapter}: figure {figure['name']} not cited"


@pytest.mark.book
def test_every_page_reads_right_in_a_real_browser(book):
    """Every page opened in headless Chromium: no console error, all math rendered by MathJax,
    every image loaded with a useful alt text, every internal link resolves (to a file, and to its
    anchor), the ledger fits the page at 1280 px, and the animated pages show their animations."""
    why_not = browser.available()
    if why_not:
        pytest.skip(f"no browser: {why_not}")
    html_dir = _built(book)
    assert len(browser.pages(html_dir)) >= len(layout.chapters()) + 1
    assert browser.check_book(html_dir, animated=ANIMATED) == {}
