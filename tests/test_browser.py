"""The browser check itself: it must see what a reader would see go wrong."""

import pytest

import browser


def test_the_browser_check_catches_each_kind_of_problem(tmp_path):
    why_not = browser.available()
    if why_not:
        pytest.skip(f"no browser: {why_not}")
    (tmp_path / "ok.html").write_text('<html><body><p id="here">fine</p></body></html>')
    (tmp_path / "bad.html").write_text(
        '<html><body>'
        '<img src="missing.png">'
        '<a href="nowhere.html">a missing page</a>'
        '<a href="ok.html#not-there">a missing anchor</a>'
        '<a href="ok.html#here">a good link</a>'
        '<span class="math">\\(x^2\\)</span>'  # no MathJax on this page: it stays unrendered
        '<script>console.error("boom")</script>'
        '<div class="cell_output" style="width: 300px; overflow-x: visible"><table style="width: 900px">'
        '<tr><td>a table cut off at the column</td></tr></table></div>'
        '</body></html>')
    (tmp_path / "wide.html").write_text(  # as wide, but the output scrolls: a reader sees every column
        '<html><body><div class="cell_output" style="width: 300px; overflow-x: auto">'
        '<table style="width: 900px"><tr><td>wide</td></tr></table></div></body></html>')
    problems = browser.check_book(tmp_path)
    assert set(problems) == {"bad.html"}
    text = "\n".join(problems["bad.html"])
    assert "image not loaded: missing.png" in text
    assert "link to a missing file" in text and "nowhere.html" in text
    assert "link to a missing anchor" in text and "not-there" in text
    assert "math not rendered" in text
    assert "console" in text and "boom" in text
    assert "ok.html#here" not in text
    assert "1 table(s) wider than their cell's output with no scroll bar" in text
