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
    # right: A settles at step 10, B at 5 (B sooner); low: B never settles, so A is sooner
    np.testing.assert_array_equal(per.first_sooner_right, [False, True])
    np.testing.assert_array_equal(per.first_less_torque, [True, True, False])
    np.testing.assert_allclose(per.final_theta["A"], [0.0, 0.05, 0.0], atol=1e-12)
    np.testing.assert_array_equal(per.upright["A"], [True, True, True])
    assert not per.upright["B"][2]  # still moving away from upright at the end

    counts = strategies.compare_strategies(table, "A", "B", right_starts=["right", "low"])
    assert (counts.n_starts, counts.same_winding, counts.first_sooner_right, counts.first_less_torque) == (3, 2, 1, 2)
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
