"""Choosing a training seed's candidate model on development games (dkrc_lib.choice)."""

import json

import numpy as np
import pytest

from dkrc_lib import choice, registry, trained
from dkrc_lib.artifacts import ArtifactError
from dkrc_lib.learn.bilinear import init_seed

MAKE = "dkrc_lib.control.policies:dkrc_mpc"


def test_candidate_zero_is_the_seed_itself_and_the_others_differ():
    assert init_seed(7, 0) == 7
    others = {init_seed(7, c) for c in (1, 2, 3)} | {init_seed(8, 1)}
    assert len(others) == 4 and 7 not in others


def test_the_highest_success_rate_wins_and_the_mean_return_breaks_a_tie():
    rows = [{"success_rate": 0.9, "mean_return": -150.0, "steps": 40, "seconds": 1.0},
            {"success_rate": 1.0, "mean_return": -300.0, "steps": 40, "seconds": 2.0},
            {"success_rate": 1.0, "mean_return": -200.0, "steps": 40, "seconds": 3.0}]
    made = choice._decide(rows, games=2)
    assert made.candidate == 2 and made.transitions == 120 and made.success_rates == (0.9, 1.0, 1.0)
    assert made.seconds == 6.0


def test_a_choice_is_made_once_kept_and_used_by_the_controller(tiny_profile, monkeypatch):
    made = choice.choose("bilinear", MAKE, "tiny", 0)
    assert len(made.success_rates) == tiny_profile.candidates == 2 and made.games == tiny_profile.choice_games
    assert made.transitions == tiny_profile.candidates * tiny_profile.choice_games * 200  # whole games
    a, b = (trained.load_model("bilinear", "tiny", 0, {"candidate": c}) for c in (0, 1))
    assert a.history["n_train"] == b.history["n_train"] and not np.allclose(a.A, b.A)  # same data, other start

    monkeypatch.setattr(choice, "_play", lambda job: pytest.fail("a kept choice is played again"))
    assert choice.choose("bilinear", MAKE, "tiny", 0) == made
    c = registry.load("dkrc-mpc", "tiny", 0)
    assert c.choice == made and c.train_samples == tiny_profile.dkrc_transitions + made.transitions
    assert c.train_seconds == made.seconds > a.train_seconds + b.train_seconds  # and the games' time
    chosen = trained.load_model("bilinear", "tiny", 0, {"candidate": made.candidate})
    assert np.array_equal(c.model.A, chosen.A)
    files = registry.controller_artifacts("dkrc-mpc", "tiny", 0)
    assert choice.choice_path("bilinear", MAKE, "tiny", 0) in files
    other = registry.load("dkrc-mpc", "tiny", 0, {"candidate": 1 - made.candidate})
    assert not hasattr(other, "choice") and other.train_samples == tiny_profile.dkrc_transitions


def test_side_by_side_choices_equal_serial_ones(tiny_profile):
    both = choice.prepare("bilinear", MAKE, "tiny", [0, 1], workers=2)
    for s in (0, 1):
        path = choice.choice_path("bilinear", MAKE, "tiny", s)
        kept = json.loads(path.read_text())
        path.unlink()
        again = choice.choose("bilinear", MAKE, "tiny", s)
        assert again.candidate == both[s].candidate and again.success_rates == both[s].success_rates
        assert again.mean_returns == both[s].mean_returns and again.transitions == both[s].transitions
        assert {k: v for k, v in json.loads(path.read_text()).items() if k != "seconds"} == {
            k: v for k, v in kept.items() if k != "seconds"}  # the time is measured


def test_bad_candidates_and_kept_choices_are_refused(tiny_profile):
    with pytest.raises(ValueError, match="candidate must be below the profile's 2 candidates, got 2"):
        registry.load("dkrc-mpc", "tiny", 0, {"candidate": 2})
    with pytest.raises(ValueError, match="candidate must be an integer >= 0"):
        registry.load("dkrc-mpc", "tiny", 0, {"candidate": -1})
    with pytest.raises(ValueError, match="controller dkrc-faithful-mpc takes no setting 'candidate'"):
        registry.load("dkrc-faithful-mpc", "tiny", 0, {"candidate": 1})
    made = choice.choose("bilinear", MAKE, "tiny", 0)
    path = choice.choice_path("bilinear", MAKE, "tiny", 0)
    path.write_text(json.dumps({**made.__dict__, "candidate": 7}))
    with pytest.raises(ArtifactError, match="names no candidate played of the profile's 2"):
        registry.load("dkrc-mpc", "tiny", 0)
    path.write_text("{not json")
    with pytest.raises(ArtifactError, match="corrupt JSON"):
        choice.choose("bilinear", MAKE, "tiny", 0)
    path.write_text(json.dumps({"candidate": 0}))
    with pytest.raises(ArtifactError, match="corrupt choice"):
        choice.choose("bilinear", MAKE, "tiny", 0)


def test_it_keeps_the_candidate_that_controls_when_the_others_do_not(tiny_profile, monkeypatch):
    """Two candidates whose closed-loop quality is known: candidate 1 plans on the exact pendulum
    (it swings up), candidate 0 leaves the pendulum hanging (zero torque)."""
    from dkrc_lib.control import local, policies
    from dkrc_lib.control.policy import Policy

    class Hanging(Policy):
        def act(self, obs):
            return np.zeros(1)

    def known(model, horizon=None, estimator=None):
        return policies.BilinearILQR(local.ExactPendulum()) if model.cfg.candidate else Hanging()

    monkeypatch.setattr(policies, "dkrc_mpc", known)
    made = choice.choose("bilinear", MAKE, "tiny", 3)
    assert made.candidate == 1 and made.success_rates == (0.0, 1.0)


def _played(rate, steps=300, data=10_000):
    return {"success_rate": rate, "mean_return": 100.0 * rate, "steps": steps, "data": data, "seconds": 1.0}


def test_the_landers_rule_stops_at_the_first_winner_and_within_the_budget():
    r = choice.Rule(candidates=4, games=3, steps=500, budget=20_000, first_winner=True)
    assert not choice._goes_on(r, [_played(1.0)])  # it landed every game: kept
    assert choice._goes_on(r, [_played(2 / 3)])  # 10,300 used, 1,500 more fit
    assert not choice._goes_on(r, [_played(0.0, steps=8_600)])  # 18,600 + 1,500 > 20,000
    assert choice._goes_on(r, [_played(0.0, steps=8_500)])  # exactly 20,000 at the longest
    assert not choice._goes_on(r, [_played(0.0, steps=10)] * 4)  # no candidate left
    every = choice.Rule(candidates=2, games=3)  # the pendulum's: every candidate plays
    assert choice._goes_on(every, [_played(1.0)]) and not choice._goes_on(every, [_played(0.0)] * 2)
    assert choice.rule("quick", "lander-bilinear").first_winner and not choice.rule("quick", "bilinear").first_winner
    with pytest.raises(ValueError, match="unknown model 'nope'"):
        choice.rule("quick", "nope")
    with pytest.raises(ValueError, match="a budget of transitions needs games of bounded steps"):
        choice.Rule(candidates=2, games=3, budget=1_000)


def test_the_lander_keeps_the_first_candidate_that_lands_within_the_budget(tiny_profile, monkeypatch):
    """Three lander candidates of known quality: candidate 0 falls with the engines off, 1 and 2 fly
    Gymnasium's heuristic (which lands these games); the choice keeps 1 and never plays 2."""
    from dkrc_lib import profiles
    from dkrc_lib.control import lander
    from dkrc_lib.control.policy import Policy

    class EnginesOff(Policy):
        def act(self, obs):
            return np.array([-1.0, 0.0], dtype=np.float32)

    monkeypatch.setitem(profiles.PROFILES, "tiny", tiny_profile.replace(
        lander_candidates=3, lander_choice_games=2, lander_choice_steps=1_000, lander_games=10,
        lander_bilinear_steps=5))
    monkeypatch.setattr(lander, "lander_dkrc_mpc",
                        lambda model: lander.HeuristicLander() if model.cfg.candidate else EnginesOff())
    made = choice.choose("lander-bilinear", "dkrc_lib.control.lander:lander_dkrc_mpc", "tiny", 0)
    assert made.candidate == 1 and made.success_rates == (0.0, 1.0)
    assert made.mean_returns[1] > 200 > made.mean_returns[0]
    c = registry.load("lander-dkrc-mpc", "tiny", 0)
    assert c.choice == made and c.train_samples == made.transitions  # the stand-in learned nothing
    monkeypatch.setitem(profiles.PROFILES, "tiny", profiles.PROFILES["tiny"].replace(lander_budget=1_500))
    poor = choice.choose("lander-bilinear", "dkrc_lib.control.lander:lander_dkrc_mpc", "tiny", 0)
    assert poor.success_rates == (0.0,)  # no second candidate fits in the budget
