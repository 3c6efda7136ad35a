"""Values and claims transcribed from the paper (dkrc_lib.paper)."""

import numpy as np
import pytest

from dkrc_lib import paper
from dkrc_lib.book import layout


def test_paper_values_parse_with_their_precision():
    assert paper.matrix("A_d").shape == (3, 3)
    assert paper.matrix("A_DKRC").shape == (8, 8)
    assert paper.value("r_Ad_ADKRC") == 0.8926
    tol = paper.printed_tolerance("A_d")
    assert tol[0, 0] == pytest.approx(5e-5) and tol[0, 1] == pytest.approx(5e-6) and tol[0, 2] == 0.5
    assert paper.printed_tolerance("A_DKRC")[6, 1] == pytest.approx(5e-4)  # the lone "0.014"
    assert paper.printed_tolerance("ddpg_tau") == pytest.approx(5e-4)
    with pytest.raises(KeyError, match="no paper value 'nope'; known:"):
        paper.value("nope")
    with pytest.raises(TypeError, match="paper value 'A_d' is not a scalar"):
        paper.value("A_d")


def test_claims_registry_is_well_formed():
    claims = paper.claims()
    assert len({c["id"] for c in claims}) == len(claims)
    for c in claims:
        assert set(c) >= {"id", "section", "chapter", "claim", "paper_value"}
    assert paper.claim("el-eom")["chapter"] == "01_euler_lagrange"
    with pytest.raises(KeyError, match="no claim 'nope'"):
        paper.claim("nope")


def test_every_claim_names_its_chapter_by_file_stem():
    import re

    for c in paper.claims():
        assert re.fullmatch(r"\d\d_[a-z0-9_]+", c["chapter"]), c["id"]
    # every chapter but the report is a claim's home, except chapter 4, which builds dkrc-mpc and
    # records the working model's verdicts on chapter 2's claims
    tested = {c for c in layout.chapters() if c not in ("04_lifted_mpc", "99_report")}
    assert {c["chapter"] for c in paper.claims()} >= tested


@pytest.mark.parametrize("text, expected", [("pi", np.pi), ("-pi/2", -np.pi / 2), ("pi/18", np.pi / 18),
                                            (" - pi / 2 ", -np.pi / 2), ("0.5", 0.5), ("-1", -1.0)])
def test_angle(text, expected):
    assert paper.angle(text) == pytest.approx(expected)


def test_angle_refuses_what_it_cannot_read():
    with pytest.raises(ValueError, match=r"cannot read the angle 'pi\*2'"):
        paper.angle("pi*2")


def test_paper_starts_are_read_from_the_values():
    starts = paper.paper_starts()
    assert list(starts) == ["lowest (pi)", "left horizontal (pi/2)", "right horizontal (-pi/2)",
                            "close left upright (pi/18)", "close right upright (-pi/18)"]
    assert starts["lowest (pi)"] == (pytest.approx(np.pi), 1.0)
    assert starts["close right upright (-pi/18)"][0] == pytest.approx(-np.pi / 18)
    assert {thd for _, thd in starts.values()} == {paper.value("initial_speed")}


def test_compare_printed_marks_each_entry():
    printed = paper.matrix("A_d")
    off = printed.copy()
    off[0, 1] += 1e-3  # beyond half a unit of the printed digit
    table = paper.compare_printed("A_d", {"same": printed, "off": off})
    assert len(table) == 9 and list(table.columns[:3]) == ["matrix", "entry", "printed"]
    assert table["agrees (same)"].all()
    assert list(table.loc[~table["agrees (off)"], "entry"]) == ["[0,1]"]
    with pytest.raises(ValueError, match=r"bad has shape \(2, 2\), the printed A_d \(3, 3\)"):
        paper.compare_printed("A_d", {"bad": np.eye(2)})
