"""How chapters show themselves (dkrc_lib.book.pages) and the execution-status page (dkrc_lib.book.status)."""

import pandas as pd
import pytest

from dkrc_lib.book import execute, layout, ledger, pages, status
from report_page import table_rows


def test_ran_with_shows_every_declared_parameter_with_its_value_in_effect():
    namespace = {"profile": "quick", "seed": 3, "n_checks": 12, "other": 1}
    assert pages.ran_with_text("01_euler_lagrange", namespace) == "ran with profile=quick, seed=3, n_checks=12"
    line = pages.ran_with("09_sample_efficiency", {"profile": "quick", "seed": 0, "transitions": [40, 80],
                                                   "engine": None, "episodes": 2}).data
    assert "`transitions=[40, 80]`" in line and "`engine=None`" in line and line.startswith("This page ran with")
    with pytest.raises(KeyError, match=r"parameters \['n_checks'\] are not defined"):
        pages.ran_with_text("01_euler_lagrange", {"profile": "quick", "seed": 0})


def test_a_kernel_of_the_pipeline_takes_the_parameters_it_declares_from_the_pipelines_note(monkeypatch):
    """The note (layout.PARAMETERS_ENV) names what the chapter declares; a note about another
    chapter (a kernel that runs a second chapter by hand) is not taken for this one's."""
    namespace = {"profile": "quick", "seed": 3, "n_checks": 12}
    read = pages.ran_with_text("01_euler_lagrange", namespace)  # no note: read from the chapter
    monkeypatch.setenv(layout.PARAMETERS_ENV, "01_euler_lagrange:profile,seed,n_checks")
    assert pages.ran_with_text("01_euler_lagrange", namespace) == read
    monkeypatch.setenv(layout.PARAMETERS_ENV, "01_euler_lagrange:profile")
    assert pages.ran_with_text("01_euler_lagrange", namespace) == "ran with profile=quick"  # the note is used
    monkeypatch.setenv(layout.PARAMETERS_ENV, "09_sample_efficiency:profile,seed,transitions")
    assert pages.ran_with_text("01_euler_lagrange", namespace) == read


def test_tables_are_rounded_and_refuse_unknown_columns():
    frame = pd.DataFrame({"mean return": [-1556.207373], "success rate": [0.25], "name": ["x"]})
    html = pages.table(frame, {"success rate": "{:.0%}"}, precision=1).to_html()
    assert "-1556.2" in html and "25%" in html and "1556.207" not in html
    with pytest.raises(KeyError, match="no columns \\['nope'\\]"):
        pages.table(frame, {"nope": "{:.1f}"})


def test_the_report_table_shows_both_methods_and_links_the_evidence():
    row = {"section": "4.1", "claim": "a claim", "paper": "1", "parts": {}, "intervals": [], "judged": ""}
    frame = pd.DataFrame([
        {**row, "id": "c1", "method": "paper", "judged": "dkrc-faithful-mpc", "measured": "2",
         "verdict": "partly", "note": "why", "evidence": "06_strategies", "parts": {"p1": "holds", "p2": "fails"}},
        {**row, "id": "c1", "method": "working", "judged": "dkrc-mpc", "measured": "3", "verdict": "reproduced",
         "note": "", "evidence": "06_strategies"},
        {**row, "id": "c2", "method": None, "measured": "", "verdict": "not yet tested", "note": "",
         "evidence": None}])
    html = pages.report_table_html(frame)
    rows = table_rows(html)
    assert rows[0] == ["claim (its id; section of the paper)", "the paper",
                       "the paper's method, as it states it", "the book's working method"]
    assert rows[1][0] == "c1 a claim (§4.1)" and rows[1][2].startswith("partly dkrc-faithful-mpc")
    assert rows[1][3].startswith("reproduced dkrc-mpc") and rows[2][0].startswith("c2") and len(rows[2]) == 3
    assert '<td colspan="2">' in html  # a claim about no method: one verdict across both columns
    alone = pages.report_table_html(frame[frame["method"] != "working"])
    assert "judged on the paper's method alone" in alone
    assert '<a href="06_strategies.html">' in html and "<em>why</em>" in html and "p2: <em>fails</em>" in html
    assert set(frame["verdict"]) <= set(ledger.VERDICTS)


def test_the_status_page_says_how_each_chapter_ran(tmp_path, monkeypatch):
    monkeypatch.setattr(layout, "chapters", lambda: ["01_a", "02_b"])
    stamps = tmp_path / "_stamps"
    stamps.mkdir()
    run = execute.run_record({"profile": "quick", "seed": 2, "n": 5}, 12.34)
    assert run["profile"] == "quick" and run["seed"] == 2 and run["seconds"] == 12.3 and run["commit"]
    (stamps / "01_a.json").write_text(pd.Series({"chapter": "01_a", "inputs": {}, "run": run}).to_json())
    page = status.write_status_page(tmp_path).read_text()
    assert page.startswith("(status)=\n# How each chapter ran")
    assert "| {doc}`chapters/01_a` | quick | 2 | `n=5` | 12.3 | " in page
    assert "| {doc}`chapters/02_b` | unknown | unknown | none | unknown |" in page
    from dkrc_lib import numerics

    assert run["numerics"] == numerics.state() and f"- `{numerics.state()}`" in page
    assert layout.STATUS_PAGE in layout.GENERATED  # generated, never copied as a source


def test_the_seed_spread_has_a_row_per_controller_and_a_dot_per_seed():
    import matplotlib

    matplotlib.use("Agg")
    from dkrc_lib.book import plots

    frame = pd.DataFrame({"controller": ["a", "a", "a", "b"], "rate": [0.5, 1.0, 0.9, 0.1],
                          "ret": [-1.0, -2.0, -3.0, -4.0]})
    fig, axes = plots.seed_spread(frame, "controller", [("rate", "rate (%)", 100), ("ret", "return", 1)])
    assert [t.get_text() for t in axes[0].get_yticklabels()] == ["a", "b"]
    dots = [line.get_xdata() for line in axes[0].get_lines()]
    assert [list(d) for d in dots] == [[50.0, 100.0, 90.0], [10.0]]
    assert axes[0].get_xlabel() == "rate (%)"
    with pytest.raises(KeyError, match=r"no columns \['nope'\]"):
        plots.seed_spread(frame, "controller", [("nope", "x", 1)])


def test_a_download_is_one_header_line_and_a_line_per_row_and_reads_back(tmp_path, monkeypatch):

    monkeypatch.setenv(layout.BOOK_DIR_ENV, str(tmp_path))
    frame = pd.DataFrame({("success", "clean"): [0.25, 1.0], ("success", "noise"): [0.0, 0.5]},
                         index=pd.Index(["dkrc-mpc", "ddpg"], name="controller"))
    link = pages.download(frame, "07-noise")
    path = tmp_path / "_static" / "downloads" / "07-noise.csv"
    assert 'href="../_static/downloads/07-noise.csv"' in link and path.exists()
    back = pd.read_csv(path)
    assert list(back.columns) == ["controller", "success / clean", "success / noise"]
    assert back["controller"].tolist() == ["dkrc-mpc", "ddpg"] and back["success / noise"].tolist() == [0.0, 0.5]
    styled = pages.table(frame, download_as="07-noise")  # the table's caption links to the file
    assert "dkrc-download" in styled.to_html()
    for bad in ("../x", "Noise", "", 7):
        with pytest.raises(ValueError, match="lower-case letters, digits and dashes"):
            pages.download(frame, bad)
    assert sorted(p.name for p in path.parent.iterdir()) == ["07-noise.csv"]  # nothing half-written


def test_a_ledger_cell_shows_one_line_of_evidence_and_folds_the_rest():
    from types import SimpleNamespace

    assert pages.one_line("success 98%; IQM 0.97") == "success 98% ..."
    assert pages.one_line("success 98%") == "success 98%"
    assert pages.one_line("from 1,200 transitions (K: 2,000; and games) success 90%; more") == \
        "from 1,200 transitions (K: 2,000; and games) success 90% ..."  # a "; " in brackets stays
    long = "word " * 60
    line = pages.one_line(long)
    assert line.endswith(" ...") and len(line) <= pages.EVIDENCE_CHARS + 4 and " wo ..." not in line
    row = SimpleNamespace(verdict="partly", method="paper", judged="dkrc-faithful-mpc", parts={"swings up": "fails"},
                          intervals=["success 0.10 [0.05, 0.20]"], measured="success 10%; settles in 3 s",
                          note="a note", evidence="03_dkrc_control")
    cell = pages._verdict_cell([row], ".html")
    shown, folded = cell.split("<details", 1)
    assert "success 10% ..." in shown and 'href="03_dkrc_control.html"' in shown and "swings up" not in shown
    assert "swings up" in folded and "[0.05, 0.20]" in folded and "settles in 3 s" in folded and "a note" in folded
    assert "<summary>parts, intervals, all measured, note</summary>" in folded


def test_a_figure_pasted_on_another_page_carries_its_image_and_a_real_alt_text():
    import base64
    import re

    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    html = pages.figure_html(fig, 'share of seeds "above" tau', caption="a caption")
    assert 'alt="share of seeds &quot;above&quot; tau"' in html and "<figcaption>a caption</figcaption>" in html
    data = re.search(r'src="data:image/png;base64,([^"]+)"', html).group(1)
    assert base64.b64decode(data).startswith(b"\x89PNG")
    assert not plt.fignum_exists(fig.number)  # closed: the chapter does not show it twice
