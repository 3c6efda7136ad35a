"""Two strategies side by side (dkrc_lib.evaluate.strategies)."""

import numpy as np
import pytest
from games import pendulum_game

from dkrc_lib import envs
from dkrc_lib.evaluate import strategies


def _game(theta_end, u, settle_at, steps=60):
    """A game that goes from pi to ``theta_end`` (unwrapped), at rest from step ``settle_at`` on
    (never, if None: it keeps moving), spending a constant torque ``u``."""
    if settle_at is None:
        theta = np.linspace(np.pi, theta_end, steps)
        thetadot = np.full(steps, 3.0)
    else:
        theta = np.concatenate([np.linspace(np.pi, theta_end, settle_at), np.full(steps - settle_at, theta_end)])
        thetadot = np.concatenate([np.full(settle_at, 3.0), np.zeros(steps - settle_at)])
    return pendulum_game(theta, thetadot, u)


def _table():
    runs = {
        "A": {"left": _game(0.0, 0.5, 10), "right": _game(2 * np.pi + 0.05, 0.5, 10),
              "low": _game(0.0, 1.5, 30)},
        "B": {"left": _game(0.0, 1.0, 20), "right": _game(2 * np.pi, 1.0, 5),
              "low": _game(2 * np.pi + 0.001, 1.0, None)},
    }
    return strategies.strategy_table(runs)


def test_start_outcomes_per_start_and_their_counts():
    table = _table()
    per = strategies.start_outcomes(table, "A", "B", right_starts=["right", "low"])
    assert per.starts == ("left", "right", "low")
    np.testing.assert_array_equal(per.same_winding, [True, True, False])  # low: A winds 0, B once
    # right: A settles at step 10, B at 5 (B sooner); low: B never settles: no comparison, A is not
    # "sooner" than a method that fails
    np.testing.assert_array_equal(per.first_sooner_right, [False, False])
    np.testing.assert_array_equal(per.both_settle_right, [True, False])
    np.testing.assert_array_equal(per.both_upright, [True, True, False])
    np.testing.assert_array_equal(per.first_less_torque, [True, True, False])
    np.testing.assert_allclose(per.final_theta["A"], [0.0, 0.05, 0.0], atol=1e-12)
    np.testing.assert_array_equal(per.upright["A"], [True, True, True])
    assert not per.upright["B"][2]  # still moving away from upright at the end

    counts = strategies.compare_strategies(table, "A", "B", right_starts=["right", "low"])
    assert (counts.n_starts, counts.same_winding, counts.first_sooner_right, counts.first_less_torque) == (3, 2, 0, 2)
    assert counts.upright_at_end == {"A": 3, "B": 2}
    assert counts.final_theta["A"] == pytest.approx(0.05 / 3)


def test_start_outcomes_refuses_unknown_methods_and_starts():
    table = _table()
    with pytest.raises(ValueError, match="method 'C' is not in the table"):
        strategies.start_outcomes(table, "A", "C", right_starts=[])
    with pytest.raises(ValueError, match=r"right_starts \['up'\] are not starts"):
        strategies.start_outcomes(table, "A", "B", right_starts=["up"])


def test_the_mechanical_energy_is_kinetic_plus_potential():
    m, g, l = envs.M, envs.G, envs.L
    assert strategies.mechanical_energy(0.0, 0.0) == pytest.approx(m * g * l / 2)  # upright at rest
    assert strategies.mechanical_energy(np.pi, 0.0) == pytest.approx(-m * g * l / 2)  # hanging at rest
    # a swing that trades height for speed keeps it: from rest upright to the bottom, 1/2 I w^2 = m g l
    w = np.sqrt(2 * m * g * l / (m * l**2 / 3))
    assert strategies.mechanical_energy(np.pi, w) == pytest.approx(m * g * l / 2)
    # unlike the paper's term, it has no torque in it
    assert strategies.energy(0.0, 0.0, 1.0) != strategies.energy(0.0, 0.0, 0.0)



def _record(runs_by_seed, right, claim, flag, mask):
    """The chapter's measurement of a strategy claim, DDPG against DKRC over training seeds
    (``notebooks/06_strategies.md``): the share of ``flag`` on the games of ``mask``, judged by
    the claim's rule."""
    from dkrc_lib.book import verdicts
    from dkrc_lib.evaluate import uncertainty

    outs = [strategies.start_outcomes(strategies.strategy_table(r), "DDPG", "DKRC", right) for r in runs_by_seed]
    flags, masks = [getattr(o, flag) for o in outs], [getattr(o, mask) for o in outs]
    kept = [f[m].astype(float) for f, m in zip(flags, masks) if m.any()]
    share = uncertainty.mean_interval(kept) if kept else None
    return verdicts.most_games(claim, share, int(sum(m.sum() for m in masks))).verdict


def _starts(loser_fails: bool, n: int = 8):
    """``n`` starts where the winner swings up and settles soon with a small torque, and the loser
    never swings up (``loser_fails``) or settles later with more torque."""
    labels = [f"s{i}" for i in range(n)]
    win = {k: _game(2 * np.pi * (i % 2), 0.2, 10) for i, k in enumerate(labels)}
    lose = {k: _game(np.pi / 2, 2.0, None) if loser_fails else _game(2 * np.pi * (i % 2), 1.5, 40)
            for i, k in enumerate(labels)}
    return labels, win, lose


@pytest.mark.parametrize("claim, flag, mask", [
    ("ddpg-faster-right", "first_sooner_right", "both_settle_right"),
    ("ddpg-smaller-torque", "first_less_torque", "both_upright"),
])
def test_a_method_that_fails_every_game_supports_no_comparison_and_a_swap_never_reproduces_both_ways(
        claim, flag, mask):
    seeds = 3
    labels, win, lose = _starts(loser_fails=True)
    right = labels[: len(labels) // 2]
    # DDPG settles sooner with less torque from every start, against a DKRC that never swings up:
    # no game where both succeed, no comparison
    assert _record([{"DDPG": win, "DKRC": lose}] * seeds, right, claim, flag, mask) == "inconclusive"
    # the same against a DKRC that succeeds later, with more torque: the claim holds; with the two
    # methods' games swapped it fails (never reproduced both ways)
    labels, win, lose = _starts(loser_fails=False)
    assert _record([{"DDPG": win, "DKRC": lose}] * seeds, right, claim, flag, mask) == "reproduced"
    assert _record([{"DDPG": lose, "DKRC": win}] * seeds, right, claim, flag, mask) == "not reproduced"


def test_the_same_winding_is_not_counted_against_a_method_that_never_swings_up():
    labels, win, lose = _starts(loser_fails=True)
    runs = [{"DDPG": win, "DKRC": lose}] * 3
    assert _record(runs, labels[:4], "similar-strategies", "same_winding", "both_upright") == "inconclusive"
    labels, win, lose = _starts(loser_fails=False)  # both swing up, each start the same way
    assert _record([{"DDPG": win, "DKRC": lose}] * 3, labels[:4], "similar-strategies", "same_winding",
                   "both_upright") == "reproduced"
