"""The claims' rules (dkrc_lib.book.verdicts), on made-up measurements: every verdict a rule can
give is reached."""

import pytest

from dkrc_lib import paper, registry
from dkrc_lib.book import verdicts as V
from dkrc_lib.evaluate.uncertainty import Interval


def iv(low, high):
    """A made-up interval over 10 seeds."""
    return Interval((low + high) / 2, low, high, 10, 100, "bootstrap")


def verdicts_of(*judgements):
    return [j.verdict for j in judgements]


def test_every_claim_has_a_rule_and_its_thresholds_say_why():
    assert set(V.RULES) == {c["id"] for c in paper.claims()}
    for c in paper.claims():
        for name, t in c["thresholds"].items():
            assert isinstance(t["value"], (int, float)) and len(t["reason"]) > 20, (c["id"], name)
        if "methods" in c:  # both, or the paper's alone (a part of its recipe the working one lacks)
            assert set(c["methods"]) in ({"paper", "working"}, {"paper"}), c["id"]
    assert V.threshold("dkrc-samples", "success") == 0.9
    with pytest.raises(KeyError, match="claim 'dkrc-samples' has no threshold 'margin'"):
        V.threshold("dkrc-samples", "margin")
    with pytest.raises(KeyError, match="no claim 'x'"):
        V.threshold("x", "margin")


def test_the_success_test_lives_in_the_registry_with_its_reasons():
    from dkrc_lib.artifacts import read_json
    from dkrc_lib.evaluate import metrics
    from dkrc_lib.paths import PAPER_DIR

    test = read_json(PAPER_DIR / "claims.json")["success_test"]
    assert set(test) == {"angle", "speed", "steps"} and all(len(t["reason"]) > 20 for t in test.values())
    assert (metrics.SUCCESS_ANGLE, metrics.SUCCESS_SPEED, metrics.SUCCESS_STEPS) == tuple(
        test[k]["value"] for k in ("angle", "speed", "steps"))
    with pytest.raises(KeyError, match="no constant 'height'; it has angle, speed, steps"):
        paper.success_test("height")


PAPER_ALONE = {"lander-drift-not-decoder"}
"""Claims about a DKRC controller judged on the paper's method alone: the working one reads its
plans without a decoder."""


def test_the_controllers_judged_are_those_the_registry_names():
    judged = 0
    for c in paper.claims():
        methods = c.get("methods", {})
        named = V.LANDER_METHODS if c["chapter"] == "08_lunar_lander" else V.METHODS
        if methods.get("paper", "").startswith(named["paper"] + " ") or methods.get("paper") == named["paper"]:
            judged += 1
            assert all(methods[m].split()[0] == named[m] for m in methods), c["id"]
            assert set(methods) == set(named) or c["id"] in PAPER_ALONE, c["id"]
    assert judged == 17  # every claim about a DKRC controller (not the lifts of chapter 2, not DDPG's own)


def test_a_comparison_with_ddpg_pits_each_dkrc_against_the_ddpg_of_its_stage():
    compared = [c for c in paper.claims() if " against " in c.get("methods", {}).get("paper", "")]
    assert len(compared) == 8
    for c in compared:
        assert c["methods"] == {m: f"{V.METHODS[m]} against {V.DDPG_PEERS[m]}" for m in ("paper", "working")}, c["id"]
    for c in paper.claims():
        if c["id"].startswith("ddpg-") and "against" not in c.get("methods", {}).get("paper", ""):
            assert [c["methods"][m].split()[0] for m in ("paper", "working")] == [V.DDPG_PEERS["paper"],
                                                                                   V.DDPG_PEERS["working"]], c["id"]
    assert all(registry.CONTROLLERS[n].seeds == "verdict" for n in (*V.METHODS.values(), *V.DDPG_PEERS.values()))


def test_a_judgement_keeps_its_parts():
    j = V.judge(**{"first": "holds", "second": "fails"})
    assert j.verdict == "partly" and j.parts == {"first": "holds", "second": "fails"}


def test_the_euler_lagrange_claims():
    assert verdicts_of(V.el_eom(True, 0.0), V.el_eom(True, 1.0), V.el_eom(False, 1.0)) == [
        "reproduced", "partly", "not reproduced"]
    assert verdicts_of(V.zoh_matrices(True, True), V.zoh_matrices(False, True), V.zoh_matrices(False, False)) == [
        "reproduced", "partly", "not reproduced"]
    assert verdicts_of(V.torque_one_move(131), V.torque_one_move(30)) == ["reproduced", "not reproduced"]
    assert verdicts_of(V.pcc_printed(0.888, 0.895, 0.8926), V.pcc_printed(0.80, 0.85, 0.8926)) == [
        "reproduced", "not reproduced"]
    grid = Interval(23, 23, 24, 1, 1, "angle grid")
    assert V.el_mpc_range(grid, 23.4).verdict == "reproduced"
    assert V.el_mpc_range(Interval(60, 60, 61, 1, 1, "angle grid"), 23.4).verdict == "not reproduced"
    assert V.el_mpc_range(Interval(26, 26, 27, 1, 1, "angle grid"), 23.4).verdict == "inconclusive"


def test_the_learned_model_claims():
    r_identity = 0.874
    assert verdicts_of(V.pcc_learned(iv(0.95, 0.98), r_identity), V.pcc_learned(iv(0.85, 0.88), r_identity),
                       V.pcc_learned(iv(0.6, 0.7), r_identity), V.pcc_learned(iv(0.9, 0.95), r_identity)) == [
        "reproduced", "partly", "not reproduced", "inconclusive"]
    assert verdicts_of(V.dkrc_b_matrix(iv(0.9, 0.95), iv(0.1, 0.2)), V.dkrc_b_matrix(iv(0.6, 0.7), iv(1.6, 1.9)),
                       V.dkrc_b_matrix(iv(0.01, 0.02), iv(1.6, 1.9)), V.dkrc_b_matrix(iv(0.9, 1.0), iv(0.8, 1.2)),
                       V.dkrc_b_matrix(iv(3.0, 5.0), iv(0.1, 0.2))) == [
        "reproduced", "partly", "not reproduced", "inconclusive", "partly"]  # too much authority also fails


def test_the_control_claims():
    assert verdicts_of(V.dkrc_samples(iv(0.95, 1.0), 2000, 2000), V.dkrc_samples(iv(0.95, 1.0), 20000, 2000),
                       V.dkrc_samples(iv(0.0, 0.06), 20000, 2000), V.dkrc_samples(iv(0.8, 1.0), 2000, 2000)) == [
        "reproduced", "partly", "not reproduced", "inconclusive"]
    for claim in ("dkrc-all-starts", "ddpg-all-starts"):
        assert verdicts_of(V.all_starts(claim, iv(0.95, 1), iv(0.92, 1)), V.all_starts(claim, iv(0.95, 1), iv(0, 0.6)),
                           V.all_starts(claim, iv(0, 0.1), iv(0, 0.06)), V.all_starts(claim, iv(0.8, 1), iv(0.95, 1))) == [
            "reproduced", "partly", "not reproduced", "inconclusive"]
    with pytest.raises(ValueError, match="all_starts judges"):
        V.all_starts("robust-noise", iv(0, 1), iv(0, 1))
    assert verdicts_of(V.mpc_plan_followed(iv(0.1, 0.3)), V.mpc_plan_followed(iv(1.1, 1.4)),
                       V.mpc_plan_followed(iv(0.3, 0.7))) == ["reproduced", "not reproduced", "inconclusive"]


def test_the_settling_time_is_two_sided():
    settles = iv(0.72, 1.0)
    assert V.dkrc_vs_el_time(settles, iv(0.15, 0.25), True, 0.2).verdict == "reproduced"
    assert V.dkrc_vs_el_time(settles, iv(0.01, 0.05), True, 0.2).verdict == "partly"  # far faster: not 20%
    assert V.dkrc_vs_el_time(settles, iv(1.06, 7.0), True, 0.2).verdict == "not reproduced"
    assert V.dkrc_vs_el_time(settles, iv(0.25, 0.5), True, 0.2).verdict == "inconclusive"
    assert V.dkrc_vs_el_time(settles, None, False, 0.2).verdict == "partly"  # only DKRC settles
    assert V.dkrc_vs_el_time(iv(0.0, 0.28), None, True, 0.2).verdict == "not reproduced"  # DKRC never settles


def test_the_strategy_claims():
    for claim in ("similar-strategies", "ddpg-faster-right", "ddpg-smaller-torque"):
        enough = int(V.threshold(claim, "min_games"))
        assert verdicts_of(V.most_games(claim, iv(0.76, 1), enough), V.most_games(claim, iv(0, 0.2), enough),
                           V.most_games(claim, iv(0.3, 0.7), enough)) == ["reproduced", "not reproduced", "inconclusive"]
        # too few games where both succeed, none, or one seed's: the comparison cannot be made
        assert verdicts_of(V.most_games(claim, iv(0.9, 1), enough - 1), V.most_games(claim, None, 0),
                           V.most_games(claim, Interval(0.95, 0.9, 1, 1, 50, "bootstrap"), 50)) == ["inconclusive"] * 3
    with pytest.raises(ValueError, match="most_games judges"):
        V.most_games("energy-lower", iv(0, 1), 50)
    assert verdicts_of(V.dkrc_exact_upright(iv(0.95, 1), iv(0.0, 0.005)), V.dkrc_exact_upright(iv(0.95, 1), iv(0.02, 0.03)),
                       V.dkrc_exact_upright(iv(0, 0.05), None), V.dkrc_exact_upright(iv(0.74, 1), iv(0.0, 0.005))) == [
        "reproduced", "partly", "not reproduced", "inconclusive"]
    assert verdicts_of(V.ddpg_not_exact(iv(0.05, 0.09), iv(0.05, 0.09)), V.ddpg_not_exact(iv(0.05, 0.09), iv(-0.1, -0.05)),
                       V.ddpg_not_exact(iv(0, 1e-4), iv(-0.1, -0.05)), V.ddpg_not_exact(iv(0.05, 0.09), None)) == [
        "reproduced", "partly", "not reproduced", "inconclusive"]
    assert verdicts_of(V.dkrc_less_training(iv(0.95, 1), iv(0.3, 0.9)),
                       V.dkrc_less_training(iv(0.95, 1), iv(-0.5, -0.2)),
                       V.dkrc_less_training(iv(0, 0.06), iv(-0.5, -0.2)),
                       V.dkrc_less_training(iv(0.78, 1), iv(0.3, 0.9))) == [
        "reproduced", "partly", "not reproduced", "inconclusive"]
    n = 100  # deployment games where both end upright
    assert verdicts_of(V.deployment_patterns(iv(1.11, 1.14), n), V.deployment_patterns(iv(0.8, 1.0), n),
                       V.deployment_patterns(iv(1.0, 1.2), n)) == ["reproduced", "not reproduced", "inconclusive"]
    low, high, open_ = iv(-0.5, -0.1), iv(0.1, 0.5), iv(-0.14, 0.64)
    assert verdicts_of(V.energy_lower(low, low, n), V.energy_lower(high, high, n), V.energy_lower(open_, open_, n),
                       V.energy_lower(high, low, n)) == ["reproduced", "not reproduced", "inconclusive", "partly"]
    for claim, rule in (("deployment-patterns", lambda x, g: V.deployment_patterns(x, g)),
                        ("energy-lower", lambda x, g: V.energy_lower(x, x, g))):
        # no game where both succeed (a method that fails every game), or too few: no comparison
        few = int(V.threshold(claim, "min_games")) - 1
        assert verdicts_of(rule(None, 0), rule(iv(1.5, 2.0) if claim != "energy-lower" else low, few)) == \
            ["inconclusive"] * 2, claim


def test_l2_controllable_needs_every_seed_controllable_and_more_so_than_without_l2():
    every, one_fails = Interval(1.0, 1.0, 1.0, 10, 1, "bootstrap"), Interval(0.9, 0.7, 1.0, 10, 1, "bootstrap")
    assert verdicts_of(V.l2_controllable(every, iv(0.5, 2.0)), V.l2_controllable(every, iv(-1.0, -0.2)),
                       V.l2_controllable(one_fails, iv(-1.0, -0.2)), V.l2_controllable(every, iv(-0.5, 0.5))) == [
        "reproduced", "partly", "not reproduced", "inconclusive"]


def test_the_plans_outliers_near_0_and_pi_and_at_the_wrap():
    there, spread, open_ = iv(1.5, 3.0), iv(0.4, 0.9), iv(0.7, 1.6)
    assert verdicts_of(V.mpc_plan_outliers(there, there), V.mpc_plan_outliers(there, spread),
                       V.mpc_plan_outliers(spread, spread), V.mpc_plan_outliers(open_, there),
                       V.mpc_plan_outliers(there, None)) == [
        "reproduced", "partly", "not reproduced", "inconclusive", "inconclusive"]


def test_ddpg_is_deterministic_only_when_every_replay_is_the_same_game():
    every = Interval(1.0, 1.0, 1.0, 10, 5, "bootstrap")
    all_but_one = Interval(0.98, 0.94, 1.0, 10, 5, "bootstrap")
    assert verdicts_of(V.ddpg_deterministic(every), V.ddpg_deterministic(all_but_one),
                       V.ddpg_deterministic(iv(0, 0))) == ["reproduced", "not reproduced", "not reproduced"]


def test_a_part_on_the_games_of_one_seed_is_not_decided():
    one_seed = Interval(-0.097, -0.097, -0.097, 1, 1, "bootstrap")  # the one game both end upright
    assert V.ddpg_not_exact(iv(0.05, 0.09), one_seed).parts["larger than DKRC's"] == "inconclusive"
    assert V.ddpg_not_exact(iv(0.05, 0.09), one_seed).verdict == "inconclusive"
    assert V.dkrc_exact_upright(iv(0, 0.12), Interval(0.05, 0.0, 0.09, 1, 1, "bootstrap")).verdict == "inconclusive"
    two = Interval(-0.097, -0.12, -0.05, (2, 2), 0, "bootstrap of the difference")
    assert V.ddpg_not_exact(iv(0.05, 0.09), two).verdict == "partly"


def test_the_noise_and_lander_claims():
    assert verdicts_of(V.robust_noise(iv(0.8, 0.95), iv(0, 0.05), iv(0.7, 0.9)),
                       V.robust_noise(iv(0.01, 0.43), iv(0, 0.05), iv(-0.05, 0.3)),
                       V.robust_noise(iv(0.0, 0.1), iv(0.5, 0.9), iv(-0.9, -0.4)),
                       V.robust_noise(iv(0.3, 0.7), iv(0, 0.58), iv(-0.2, 0.4))) == [
        "reproduced", "partly", "not reproduced", "inconclusive"]
    assert verdicts_of(V.lunar_lander(iv(0.92, 0.99), iv(220, 260)), V.lunar_lander(iv(0.33, 0.77), iv(205, 220)),
                       V.lunar_lander(iv(0, 0), iv(-723, -357)), V.lunar_lander(iv(0.33, 0.77), iv(97, 220))) == [
        "reproduced", "partly", "not reproduced", "inconclusive"]
    grows, flat = iv(0.01, 0.02), iv(-0.01, -0.002)
    assert verdicts_of(V.lander_plan_followed(iv(0.03, 0.04), grows), V.lander_plan_followed(iv(0.03, 0.04), flat),
                       V.lander_plan_followed(iv(0.8, 1.2), flat), V.lander_plan_followed(iv(0.03, 0.04), iv(-0.01, 0.01)),
                       V.lander_plan_followed(iv(0.4, 0.6), grows)) == [
        "reproduced", "partly", "not reproduced", "inconclusive", "inconclusive"]
    assert V.lander_plan_followed(None, None).verdict == "not reproduced"  # no plan reaches its end
    assert verdicts_of(V.lander_drift_not_decoder(iv(0.02, 0.1)), V.lander_drift_not_decoder(iv(0.6, 1.4)),
                       V.lander_drift_not_decoder(iv(0.1, 0.4)), V.lander_drift_not_decoder(None)) == [
        "reproduced", "not reproduced", "inconclusive", "not reproduced"]


def test_no_comparative_rule_counts_a_method_that_fails_every_game_for_the_claim():
    """Every rule that compares DKRC with DDPG, fed the measurements of a DKRC that fails every
    game against a DDPG that succeeds (or the other way round), gives no *reproduced*; and the
    asymmetric ones never give *reproduced* for both orders of the same two measurements."""
    lost, won = Interval(0.0, 0.0, 0.0, 10, 100, "bootstrap"), Interval(1.0, 1.0, 1.0, 10, 100, "bootstrap")
    lead_lost, lead_won = iv(-1.0, -0.9), iv(0.9, 1.0)  # DKRC's success rate minus DDPG's
    failing = {
        "robust-noise": V.robust_noise(lost, won, lead_lost),
        "dkrc-less-training": V.dkrc_less_training(lost, lead_lost),
        "ddpg-not-exact": V.ddpg_not_exact(None, None),  # no game where both end upright
        "similar-strategies": V.most_games("similar-strategies", None, 0),
        "ddpg-faster-right": V.most_games("ddpg-faster-right", None, 0),
        "ddpg-smaller-torque": V.most_games("ddpg-smaller-torque", None, 0),
        "deployment-patterns": V.deployment_patterns(None, 0),
        "energy-lower": V.energy_lower(None, None, 0),
    }
    assert {claim for claim, j in failing.items() if j.verdict == "reproduced"} == set()
    # the same two success rates in both orders: DKRC the more robust one way only
    one_way, other_way = V.robust_noise(won, lost, lead_won), V.robust_noise(lost, won, lead_lost)
    assert sorted([one_way.verdict, other_way.verdict]) == ["not reproduced", "reproduced"]


def test_no_comparative_rule_gives_reproduced_for_both_orders_of_the_same_two_measurements():
    """Swapping DKRC's and DDPG's measurements turns a share into its complement, a ratio into its
    inverse and a difference into its negative: a rule that gave *reproduced* both ways would not
    be comparing the two methods."""
    def swapped(x):  # the share of games for which the statement holds about the other method
        return iv(1 - x.high, 1 - x.low)

    n = 200
    for claim in ("similar-strategies", "ddpg-faster-right", "ddpg-smaller-torque"):
        for share in (iv(0.6, 0.9), iv(0.52, 0.99), iv(0.3, 0.7)):
            both = [V.most_games(claim, x, n).verdict for x in (share, swapped(share))]
            assert both.count("reproduced") <= 1, (claim, share, both)
    for ratio in (iv(1.12, 1.3), iv(1.5, 3.0), iv(0.9, 1.2)):
        both = [V.deployment_patterns(x, n).verdict for x in (ratio, iv(1 / ratio.high, 1 / ratio.low))]
        assert both.count("reproduced") <= 1, (ratio, both)
    for diff in (iv(-0.5, -0.1), iv(-3.0, -0.01), iv(-0.2, 0.3)):
        neg = iv(-diff.high, -diff.low)
        both = [V.energy_lower(x, x, n).verdict for x in (diff, neg)]
        assert both.count("reproduced") <= 1, (diff, both)
    won, lost = iv(0.97, 1.0), iv(0.0, 0.05)
    for lead in (iv(0.3, 0.9), iv(0.9, 1.0)):
        both = [V.dkrc_less_training(won, lead).verdict,
                V.dkrc_less_training(lost, iv(-lead.high, -lead.low)).verdict]
        assert both.count("reproduced") <= 1, (lead, both)
