"""Measurements on games and models (dkrc_lib.evaluate.analysis)."""

import numpy as np
import pytest
from games import pendulum_game

from dkrc_lib import envs
from dkrc_lib.evaluate import analysis, metrics
from dkrc_lib.learn.transitions import collect_transitions


def _trajectory(theta, thetadot, plans=None):
    """A game through these states: every one but the last before a step, the last after it."""
    return pendulum_game(theta[:-1], thetadot[:-1], plans=plans, last=(theta[-1], thetadot[-1]))


def test_plan_gaps_by_hand():
    tr = _trajectory([0.1, 0.2, 0.3, 0.4], [1.0, 2.0, 3.0, 4.0])
    obs = tr.executed()
    up = np.array([0.0, 0.0, 1.0])
    tr.plans = [
        np.array([obs[0], obs[1] + 0.3 * up, obs[2] + 0.5 * up]),  # gaps 0.3 (k=1) and 0.5 (k=2)
        None,  # no plan at step 1
        np.array([obs[2], obs[3] + 0.1 * up, obs[3]]),  # gap 0.1 at k=1; step 4 was never played
        np.array([obs[3], obs[0], obs[0]]),  # nothing after the last step
    ]
    np.testing.assert_allclose(analysis.plan_gaps(tr), [0.2, 0.5])


def test_plan_gap_matrix_by_hand():
    tr = _trajectory([0.1, 0.2, 0.3, 0.4, 0.5], [1.0, 2.0, 3.0, 4.0, 5.0])
    obs = tr.executed()
    up, side = np.array([0.0, 0.0, 1.0]), np.array([0.6, 0.8, 0.0])
    tr.plans = [
        np.array([obs[0], obs[1] + 0.3 * up, obs[2] + 0.5 * side, obs[3] - 2.0 * up]),
        np.array([obs[1], obs[2]]),  # a shorter plan: one step ahead only
        None,  # no plan at step 2
        np.array([obs[3], obs[4] + 0.25 * side, obs[0], obs[0]]),  # step 5 never played
        np.array([obs[4], obs[0], obs[0], obs[0]]),  # nothing after the last step
    ]
    nan = np.nan
    expected = [[0.3, 0.5, 2.0], [0.0, nan, nan], [nan, nan, nan], [0.25, nan, nan],
                [nan, nan, nan]]
    gaps = analysis.plan_gap_matrix(tr)
    assert gaps.shape == (5, 3)  # (steps, the longest plan's horizon)
    np.testing.assert_allclose(gaps, expected, atol=1e-12)
    # plan_gaps is its mean over the replanning times, NaN left out
    np.testing.assert_allclose(analysis.plan_gaps(tr), [0.55 / 3, 0.5, 2.0], atol=1e-12)


@pytest.mark.parametrize("measure", [analysis.plan_gaps, analysis.plan_gap_matrix])
def test_plan_gaps_refuses_games_without_plans(measure):
    tr = _trajectory([0.1, 0.2], [0.0, 0.0])
    with pytest.raises(ValueError, match="not recorded with record_plans=True"):
        measure(tr)
    tr.plans = [None, None]
    with pytest.raises(ValueError, match="the controller made no plan in this game"):
        measure(tr)


def test_basin():
    angles = [0.0, 10.0, 20.0, 30.0]
    assert analysis.basin(angles, [True, True, False, True]) == 10.0  # the first failure ends it
    assert analysis.basin(angles, [True, True, True, True]) == 30.0
    assert np.isnan(analysis.basin(angles, [False, True, True, True]))
    with pytest.raises(ValueError, match="angles must be strictly increasing"):
        analysis.basin([0.0, 20.0, 10.0], [True, True, True])
    with pytest.raises(ValueError, match="the same, non-zero length"):
        analysis.basin([0.0, 10.0], [True])
    with pytest.raises(ValueError, match="the same, non-zero length"):
        analysis.basin([], [])


def test_cells_visited():
    # n = 2: four quadrants of [-pi, pi) x [-8, 8]
    assert analysis.cells_visited([-3.0, 3.0, -3.0, 3.0], [-7.0, 7.0, 7.0, -7.0], n=2) == 4
    assert analysis.cells_visited([0.1, 0.2, 0.1 + 2 * np.pi], [1.0, 1.5, 1.0], n=2) == 1  # wrapped angles
    assert analysis.cells_visited([3.0, 3.1], [8.0, 7.9], n=2) == 1  # thetadot = 8 is in the last cell
    assert analysis.cells_visited(np.linspace(-np.pi, np.pi - 1e-9, 64), np.zeros(64), n=64) == 64
    with pytest.raises(ValueError, match="n must be an integer >= 1"):
        analysis.cells_visited([0.0], [0.0], n=0)


def _exact_step(x, u):
    th, thd = envs.obs_to_state(x)
    return envs.state_to_obs(*envs.pendulum_step(th, thd, np.float32(u)))  # the env computes u's term in float32


def test_the_prediction_error_of_the_exact_model_is_zero():
    data = collect_transitions(200, 20, seed=0)
    errs = analysis.step_prediction_error(_exact_step, data, [1, 5, 20])
    assert list(errs) == [1, 5, 20] and max(errs.values()) < 1e-12


def test_the_prediction_error_of_a_biased_model_and_its_protocol():
    data = collect_transitions(200, 20, seed=0)
    bias = np.array([0.0, 0.0, 0.1])
    errs = analysis.step_prediction_error(lambda x, u: _exact_step(x, u) + bias, data, [1])
    assert errs[1] == pytest.approx(0.1, abs=1e-9)  # one step of the bias, from every start
    # the one protocol: a step model gives what the lifted models' function gives with the identity lift
    frozen = analysis.step_prediction_error(lambda x, u: x, data, [3, 7])
    assert frozen == metrics.open_loop_errors(lambda x: x, lambda x, u: x, lambda x: x, data, [3, 7])
    first = metrics.open_loop_errors(lambda x: x, lambda x, u: x, lambda x: x, data, [3], coords=1)
    assert first[3] < frozen[3]  # fewer coordinates compared, a smaller distance
    with pytest.raises(ValueError, match="horizon 21 exceeds the episode length 20"):
        analysis.step_prediction_error(_exact_step, data, [21])
    with pytest.raises(ValueError, match="horizons must name at least one horizon"):
        analysis.step_prediction_error(_exact_step, data, [])


def test_input_authority_by_hand():
    z = np.array([[1.0, 0.0], [-1.0, 0.0]])  # spread 1 around the mean 0
    assert analysis.input_authority(np.array([[3.0], [4.0]]), z) == pytest.approx(5 * 2.0)
    assert analysis.input_authority(np.array([[3.0], [4.0]]), 2 * z, umax=1.0) == pytest.approx(2.5)
    with pytest.raises(ValueError, match="B has 3 rows but z has 2 columns"):
        analysis.input_authority(np.ones((3, 1)), z)
    with pytest.raises(ValueError, match="z has no spread"):
        analysis.input_authority(np.ones((2, 1)), np.ones((4, 2)))


def test_play_starts_table_and_count():
    def zero(obs):
        return np.zeros(1, dtype=np.float32)

    starts = {"upright": (0.0, 0.0), "hanging": (np.pi, 0.0)}
    games = analysis.play_starts(zero, starts, steps=40)
    assert list(games) == ["upright", "hanging"] and len(games["upright"].theta) == 40
    assert games["upright"].success and not games["hanging"].success  # zero torque stays where it is
    assert analysis.count_solved(games) == 1 and analysis.count_solved(list(games.values())) == 1
    table = analysis.starts_table({"zero": games})
    assert table.loc["upright", ("zero", "success")] and not table.loc["hanging", ("zero", "success")]
    assert table.loc["hanging", ("zero", "return")] == pytest.approx(games["hanging"].ret)


def test_step_times_measures_an_mpc_game_and_refuses_a_controller_without_mpc():
    from dkrc_lib import registry

    controller = registry.load("el-mpc", "quick", 0)
    times = analysis.step_times(controller, 0.1, 0.0, steps=5)
    assert set(times) == {"median ms/step", "p95 ms/step", "solver ms (median)", "outside the solver ms (median)",
                          "game wall time (s)"}
    assert len(controller.mpc.solver_seconds) == 5  # one solve per step of the game, after a reset
    assert times["p95 ms/step"] >= times["median ms/step"] > 0
    with pytest.raises(TypeError, match="has no MPC"):
        analysis.step_times(registry.load("el-lqr", "quick", 0), 0.1, 0.0, steps=5)
