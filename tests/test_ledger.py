"""The claims ledger (dkrc_lib.book.ledger)."""

import pandas as pd
import pytest

from dkrc_lib import paper, registry
from dkrc_lib.book import ledger, pages
from report_page import missing_ledger_rows, report_rows


def test_ledger_refuses_unknown_claims_and_verdicts(data_dir):
    led = ledger.Ledger("01_euler_lagrange", "quick")
    with pytest.raises(KeyError, match="no claim 'not-a-claim'; known: el-eom"):
        led.record("not-a-claim", "x", "reproduced")
    with pytest.raises(ValueError, match="verdict must be one of"):
        led.record("el-eom", "x", "sort of")
    led.record("el-eom", "x", "reproduced")
    with pytest.raises(ValueError, match="claim 'el-eom' already recorded by 01_euler_lagrange"):
        led.record("el-eom", "y", "partly")
    with pytest.raises(ValueError, match="unknown profile 'fast'"):
        ledger.Ledger("01_euler_lagrange", "fast")
    assert ledger.VERDICTS == ("reproduced", "partly", "inconclusive", "not reproduced", "not yet tested")


def test_ledger_round_trip_and_report(data_dir):
    led = ledger.Ledger("01_euler_lagrange", "quick")
    led.record("el-eom", "derived = paper", "reproduced")
    led.record("pcc-printed", "r = 0.8916", "partly", note="rounding")
    path = led.save()
    assert path == data_dir / "results" / "quick" / "ledger" / "01_euler_lagrange.json"
    assert list(led.frame()["claim_id"]) == ["el-eom", "pcc-printed"]
    frame = ledger.report_frame("quick")
    assert list(frame["id"]) == [c["id"] for c in paper.claims()]  # every claim once, in the registry's order
    by_id = frame.set_index("id")
    assert by_id.loc["el-eom", "verdict"] == "reproduced" and by_id.loc["el-eom", "evidence"] == "01_euler_lagrange"
    assert by_id.loc["pcc-printed", "note"] == "rounding"
    assert by_id.loc["robust-noise", "verdict"] == "not yet tested" and pd.isna(by_id.loc["robust-noise", "evidence"])
    # another profile's build sees none of it, and a chapter filter leaves the rows out
    assert set(ledger.report_frame("paper")["verdict"]) == {"not yet tested"}
    assert set(ledger.report_frame("quick", chapters=["02_dkrc_model"])["verdict"]) == {"not yet tested"}


def test_a_new_run_replaces_the_chapters_rows(data_dir):
    first = ledger.Ledger("01_euler_lagrange", "quick")
    first.record("el-eom", "a", "reproduced")
    first.record("pcc-printed", "b", "partly")
    first.save()
    second = ledger.Ledger("01_euler_lagrange", "quick")
    second.record("el-eom", "c", "not reproduced")
    second.save()
    by_id = ledger.report_frame("quick").set_index("id")
    assert by_id.loc["el-eom", "verdict"] == "not reproduced" and by_id.loc["el-eom", "measured"] == "c"
    assert by_id.loc["pcc-printed", "verdict"] == "not yet tested"


def test_a_claim_recorded_by_two_chapters_has_two_rows(data_dir):
    for chapter, verdict in (("03_dkrc_control", "partly"), ("06_strategies", "reproduced")):
        led = ledger.Ledger(chapter, "quick")
        led.record("dkrc-all-starts", verdict, verdict)
        led.save()
    rows = ledger.report_frame("quick").query("id == 'dkrc-all-starts'")
    assert list(zip(rows["evidence"], rows["verdict"])) == [("03_dkrc_control", "partly"),
                                                            ("06_strategies", "reproduced")]


def test_rendered_rows_show_each_claim_with_its_verdict_and_intervals(data_dir):
    led = ledger.Ledger("01_euler_lagrange", "quick")
    led.record("el-eom", "derived <= paper & more", "reproduced")
    led.record("pcc-printed", "r = 0.89", "inconclusive", note="off",
               intervals=["r: 0.89 [0.85, 0.93] (95% bootstrap, 5 seeds x 100 games)"])
    with pytest.raises(TypeError, match="intervals must be a sequence of strings"):
        led.record("zoh-matrices", "x", "partly", intervals="one string")
    led.save()
    frame = ledger.report_frame("quick")
    page = pages.report_table_html(frame)
    assert '<a href="01_euler_lagrange.html">01_euler_lagrange</a>' in page
    assert "derived &lt;= paper &amp; more" in page  # measured text is escaped
    rows = {claim_id: (verdict, intervals) for verdict, claim_id, intervals in report_rows(page)}
    assert rows["el-eom"] == ("reproduced", [])
    assert rows["pcc-printed"] == ("inconclusive", [
        "r: 0.89 [0.85, 0.93] (95% bootstrap, 5 seeds x 100 games)"])
    assert rows["zoh-matrices"] == ("not yet tested", [])
    assert missing_ledger_rows(frame, page) == []


def test_the_report_check_can_fail():
    frame = pd.DataFrame({"id": ["el-eom", "pcc-printed"], "verdict": ["reproduced", "partly"]})
    tag = '<span class="verdict-tag">{}</span>'
    page = (f"<table><tr><td>{tag.format('not reproduced')}</td><td>el-eom</td></tr>"
            f"<tr><td>{tag.format('partly')}</td><td>pcc-printed</td></tr>"
            f"<tr><td>{tag.format('reproduced')}</td><td>x</td></tr></table>")
    # "reproduced" is a substring of "not reproduced" and appears in another row: neither counts
    assert missing_ledger_rows(frame, page) == [("el-eom", "reproduced")]
    assert missing_ledger_rows(frame, "") == [("el-eom", "reproduced"), ("pcc-printed", "partly")]


def _record(profile, verdicts):
    led = ledger.Ledger("03_dkrc_control", profile)
    for claim_id, verdict in verdicts.items():
        led.record(claim_id, "m", verdict)
    led.save()


def test_two_builds_agree_unless_a_firm_verdict_flips(data_dir, capsys):
    from dkrc_lib import cli

    _record("paper", {"dkrc-all-starts": "partly", "dkrc-samples": "inconclusive", "el-mpc-range": "reproduced"})
    _record("paper-alt-seeds", {"dkrc-all-starts": "partly", "dkrc-samples": "partly", "el-mpc-range": "reproduced"})
    table = ledger.compare_builds("paper", "paper-alt-seeds")
    assert list(table["claim_id"]) == ["dkrc-all-starts", "dkrc-samples", "el-mpc-range"]
    assert table["agree"].all()
    assert cli.main(["ledger-check", "paper", "paper-alt-seeds"]) == 0
    _record("paper-alt-seeds", {"dkrc-all-starts": "not reproduced", "dkrc-samples": "partly",
                                "el-mpc-range": "reproduced"})
    table = ledger.compare_builds("paper", "paper-alt-seeds")
    assert list(table.loc[~table["agree"], "claim_id"]) == ["dkrc-all-starts"]
    assert cli.main(["ledger-check", "paper", "paper-alt-seeds"]) == 1
    assert "1 firm verdict(s) differ" in capsys.readouterr().out
    with pytest.raises(ValueError, match="the quick build has recorded no verdict"):
        ledger.compare_builds("paper", "quick")
    assert cli.main(["ledger-check", "paper", "quick"]) == 2


def test_the_alternative_seeds_profile_is_the_paper_profile_on_disjoint_seeds():
    from dkrc_lib.profiles import get_profile

    paper, alt = get_profile("paper"), get_profile("paper-alt-seeds")
    assert alt.replace(name="paper", description=paper.description, first_seed=0) == paper
    for name in ("dkrc-mpc", "ddpg", "dkrc-faithful-mpc", "lander-ddpg", "lander-dkrc-mpc"):
        ours, theirs = registry.seeds_for(name, paper), registry.seeds_for(name, alt)
        assert ours and not set(ours) & set(theirs)
    assert registry.seeds_for("dkrc-mpc", alt) == list(range(10, 20))
    assert registry.seeds_for("lander-sb3", alt) == list(range(10, 15))
