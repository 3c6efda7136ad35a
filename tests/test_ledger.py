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
    with pytest.raises(ValueError, match="claim 'el-eom' is about no method"):
        led.record("el-eom", "x", "reproduced", method="paper")
    about = ledger.Ledger("03_dkrc_control", "quick")
    with pytest.raises(ValueError, match="is about a method: record it with method= one of"):
        about.record("dkrc-samples", "x", "reproduced")
    with pytest.raises(ValueError, match="is about a method"):
        about.record("dkrc-samples", "x", "reproduced", method="best")
    about.record("dkrc-samples", "x", "reproduced", method="paper")
    about.record("dkrc-samples", "y", "partly", method="working")
    with pytest.raises(ValueError, match="already recorded for method 'working'"):
        about.record("dkrc-samples", "y", "partly", method="working")
    assert ledger.VERDICTS == ("reproduced", "partly", "inconclusive", "not reproduced", "not yet tested")


def test_ledger_round_trip_and_report(data_dir):
    led = ledger.Ledger("01_euler_lagrange", "quick")
    led.record("el-eom", "derived = paper", "reproduced")
    led.record("pcc-printed", "r = 0.8916", "partly", note="rounding")
    path = led.save()
    assert path == data_dir / "results" / "quick" / "ledger" / "01_euler_lagrange.json"
    assert list(led.frame()["claim_id"]) == ["el-eom", "pcc-printed"]
    frame = ledger.report_frame("quick")
    # every claim in the registry's order, once per method it is judged on
    expected = [c["id"] for c in paper.claims()
                for _ in ([m for m in ledger.METHODS if m in c["methods"]] if c.get("methods") else [None])]
    assert list(frame["id"]) == expected
    by_id = frame.set_index("id")
    assert by_id.loc["el-eom", "verdict"] == "reproduced" and by_id.loc["el-eom", "evidence"] == "01_euler_lagrange"
    assert by_id.loc["pcc-printed", "note"] == "rounding"
    noise = frame[frame["id"] == "robust-noise"]
    assert list(noise["method"]) == ["paper", "working"] and set(noise["verdict"]) == {"not yet tested"}
    assert noise["evidence"].isna().all()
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
        led.record("dkrc-all-starts", verdict, verdict, method="working")
        led.save()
    rows = ledger.report_frame("quick").query("id == 'dkrc-all-starts'")
    assert list(zip(rows["method"], rows["evidence"].fillna(""), rows["verdict"])) == [
        ("paper", "", "not yet tested"), ("working", "03_dkrc_control", "partly"),
        ("working", "06_strategies", "reproduced")]


def test_the_counts_take_each_method_once():
    frame = pd.DataFrame({
        "id": ["a", "b", "b", "b", "c"], "method": ["paper", "paper", "working", "working", None],
        "verdict": ["reproduced", "not reproduced", "partly", "reproduced", "reproduced"]})
    counts = ledger.verdict_counts(frame)
    assert list(counts.index) == list(ledger.VERDICTS)
    assert counts["the paper's method"].to_dict() == {"reproduced": 1, "partly": 0, "inconclusive": 0,
                                                      "not reproduced": 1, "not yet tested": 0}
    assert counts["the working method"]["partly"] == 1 and counts["the working method"].sum() == 1  # first row
    assert counts["claims about no method"]["reproduced"] == 1


def test_rendered_rows_show_each_claim_with_both_verdicts_and_intervals(data_dir):
    from dkrc_lib.book import verdicts

    led = ledger.Ledger("01_euler_lagrange", "quick")
    led.record("el-eom", "derived <= paper & more", "reproduced")
    led.record("pcc-learned", "r = 0.89", "inconclusive", note="off", method="paper",
               intervals=["r: 0.89 [0.85, 0.93] (95% bootstrap, 5 seeds x 100 games)"])
    led.record("pcc-learned", "r = 0.97", verdicts.judge(**{"high": "holds", "beyond I": "fails"}), method="working")
    with pytest.raises(TypeError, match="intervals must be a sequence of strings"):
        led.record("zoh-matrices", "x", "partly", intervals="one string")
    led.save()
    frame = ledger.report_frame("quick")
    page = pages.report_table_html(frame)
    assert '<a href="01_euler_lagrange.html">01_euler_lagrange</a>' in page
    assert "derived &lt;= paper &amp; more" in page  # measured text is escaped
    rows = {(claim_id, method): (verdict, intervals) for claim_id, method, verdict, intervals in report_rows(page)}
    assert rows[("el-eom", "")] == ("reproduced", [])
    assert rows[("pcc-learned", "paper")] == ("inconclusive", [
        "r: 0.89 [0.85, 0.93] (95% bootstrap, 5 seeds x 100 games)"])
    assert rows[("pcc-learned", "working")] == ("partly", [])
    assert "high: <em>holds</em>" in page and "beyond I: <em>fails</em>" in page  # the parts are shown
    assert rows[("zoh-matrices", "")] == ("not yet tested", [])
    assert rows[("robust-noise", "paper")] == rows[("robust-noise", "working")] == ("not yet tested", [])
    assert missing_ledger_rows(frame, page) == []


def test_the_report_check_can_fail():
    frame = pd.DataFrame({"id": ["el-eom", "pcc-learned", "pcc-learned"], "method": [None, "paper", "working"],
                          "verdict": ["reproduced", "partly", "partly"]})
    tag = '<span class="verdict-tag" data-method="{}">{}</span>'
    page = (f'<table><tr><td><span class="claim-id">el-eom</span></td><td>{tag.format("", "not reproduced")}</td></tr>'
            f'<tr><td><span class="claim-id">pcc-learned</span></td><td>{tag.format("paper", "partly")}</td>'
            f'<td>{tag.format("working", "reproduced")}</td></tr>'
            f'<tr><td><span class="claim-id">x</span></td><td>{tag.format("", "reproduced")}</td></tr></table>')
    # "reproduced" is a substring of "not reproduced" and appears in another row: neither counts
    assert missing_ledger_rows(frame, page) == [("el-eom", "", "reproduced"), ("pcc-learned", "working", "partly")]
    assert len(missing_ledger_rows(frame, "")) == 3


def _record(profile, verdicts):
    led = ledger.Ledger("03_dkrc_control", profile)
    for claim_id, verdict in verdicts.items():
        led.record(claim_id, "m", verdict, method=None if claim_id == "el-mpc-range" else "working")
    led.save()


def test_two_builds_agree_unless_a_firm_verdict_flips(data_dir, capsys):
    from dkrc_lib import cli

    _record("paper", {"dkrc-all-starts": "partly", "dkrc-samples": "inconclusive", "el-mpc-range": "reproduced"})
    _record("paper-alt-seeds", {"dkrc-all-starts": "partly", "dkrc-samples": "partly", "el-mpc-range": "reproduced"})
    table = ledger.compare_builds("paper", "paper-alt-seeds")
    assert list(table["claim_id"]) == ["dkrc-all-starts", "dkrc-samples", "el-mpc-range"]
    assert list(table["method"]) == ["working", "working", ""]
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
    assert registry.seeds_for("lander-sb3", alt) == list(range(10, 13))


def test_the_report_says_how_many_seeds_each_inconclusive_part_needs(data_dir):
    from dkrc_lib.book import verdicts
    from dkrc_lib.evaluate import uncertainty as U

    near = U.Interval(0.85, 0.70, 0.95, 10, 50, "bootstrap")  # 10 * (0.15/0.05)^2 = 90 to decide 0.8
    close = U.Interval(0.85, 0.75, 0.95, 10, 50, "bootstrap")  # 10 * (0.10/0.05)^2 = 40
    led = ledger.Ledger("07_robustness", "quick")
    led.record("robust-noise", "m", verdicts.judge(a=U.compare(near, 0.8), b=U.compare(near, 0.5)), method="paper")
    led.record("robust-noise", "m", verdicts.judge(a=U.compare(close, 0.8)), method="working")
    led.record("pcc-printed", "m", "inconclusive")  # a verdict with no interval to scale
    led.record("el-eom", "m", verdicts.judge(a=U.compare(near, 0.5)))  # decided: not listed
    led.save()
    table = ledger.undecided_frame(ledger.report_frame("quick"), 50).set_index(["claim", "method"])
    assert sorted(table.index) == [("pcc-printed", ""), ("robust-noise", "paper"), ("robust-noise", "working")]
    paper_row, working_row = table.loc[("robust-noise", "paper")], table.loc[("robust-noise", "working")]
    assert (paper_row["part"], paper_row["threshold"], paper_row["seeds"]) == ("a", 0.8, 10)
    assert (paper_row["seeds needed"], paper_row["decided by 50 seeds"]) == (90, "no")
    assert (working_row["seeds needed"], working_row["decided by 50 seeds"]) == (40, "yes")
    assert table.loc[("pcc-printed", ""), "decided by 50 seeds"] == "?"


def test_the_wide_profile_is_the_paper_profile_with_thirty_seeds_where_verdicts_rest():
    from dkrc_lib.profiles import WIDE_SEEDS, get_profile

    paper, wide = get_profile("paper"), get_profile("paper-wide")
    assert wide.replace(name="paper", description=paper.description, verdict_seeds=paper.verdict_seeds,
                        n_train_seeds=paper.n_train_seeds, lander_train_seeds=paper.lander_train_seeds) == paper
    for name in ("dkrc-mpc", "ddpg", "dkrc-faithful-mpc", "dkrc-mpc-kalman", "sb3-ddpg", "lander-dkrc-mpc",
                 "lander-dkrc-faithful-mpc"):
        assert registry.seeds_for(name, wide) == list(range(WIDE_SEEDS)), name
    for name in ("lander-ddpg", "lander-sb3"):  # no verdict rests on them
        assert registry.seeds_for(name, wide) == registry.seeds_for(name, paper), name


def test_a_part_on_too_few_seeds_has_no_seed_count(data_dir):
    from dkrc_lib.book import verdicts
    from dkrc_lib.evaluate import uncertainty as U

    one_seed = U.Interval(0.5, 0.2, 0.8, 1, 10, "bootstrap")
    judged = verdicts.judge(exact=verdicts._on_subset(one_seed, lambda iv: U.compare(iv, 0.4)))
    assert judged.verdict == "inconclusive" and judged.undecided[0]["seeds_needed"] is None
    led = ledger.Ledger("01_euler_lagrange", "quick")
    led.record("pcc-printed", "m", judged)
    led.save()
    table = ledger.undecided_frame(ledger.report_frame("quick"), 30)
    assert table["decided by 30 seeds"].tolist() == ["?"]
