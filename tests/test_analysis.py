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


def test_step_times_reads_an_iterative_lqr_planners_own_time():
    from dkrc_lib.control import local, policies

    planner = policies.BilinearILQR(local.ExactPendulum(), horizon=5)
    times = analysis.step_times(planner, 0.1, 0.0, steps=4)
    assert len(planner.solver_seconds) == 4 and planner.solves == 4  # one plan per step, after a reset
    assert 0 < times["solver ms (median)"] <= times["median ms/step"]


def _rotation_block(a, b):
    """The real block of the pair a +- ib: [[a, b], [-b, a]]."""
    return np.array([[a, b], [-b, a]])


def _block_diagonal(*blocks):
    blocks = [np.atleast_2d(np.asarray(b, dtype=float)) for b in blocks]
    out = np.zeros((sum(len(b) for b in blocks),) * 2)
    i = 0
    for b in blocks:
        out[i:i + len(b), i:i + len(b)] = b
        i += len(b)
    return out


def _similar(A, seed=0):
    """S A S^-1 for a random, well-conditioned S: the same eigenvalues in other coordinates."""
    rng = np.random.default_rng(seed)
    S = np.eye(len(A)) + 0.3 * rng.standard_normal(A.shape)
    return S @ A @ np.linalg.inv(S)


def test_top_eigen_modes_keeps_the_largest_modes_of_a_block_diagonal_matrix():
    # |eigenvalues|: 0.5 (row 0), 0.9 +- 0.3i = 0.949 (rows 1-2), 0.99 (row 3), 0.2 (row 4),
    # -0.95 (row 5): by magnitude 0.99, -0.95, the pair, 0.5, 0.2
    A = _block_diagonal(0.5, _rotation_block(0.9, 0.3), 0.99, 0.2, -0.95)
    B = np.arange(1.0, 7.0)[:, None]
    one = analysis.top_eigen_modes(A, 1, B)
    np.testing.assert_allclose(one.A, [[0.99]], atol=1e-12)
    np.testing.assert_allclose(np.abs(one.V[:, 0]), np.eye(6)[3], atol=1e-12)  # row 3's mode
    np.testing.assert_allclose(one.B, [[4.0]], atol=1e-12)  # its row of B (sign fixed: V > 0)
    two = analysis.top_eigen_modes(A, 2)
    np.testing.assert_allclose(two.A, np.diag([0.99, -0.95]), atol=1e-12)  # magnitude, not sign
    assert two.B is None
    four = analysis.top_eigen_modes(A, 4, B)
    np.testing.assert_allclose(four.A, _block_diagonal(0.99, -0.95, _rotation_block(0.9, 0.3)),
                               atol=1e-12)
    np.testing.assert_allclose(four.eigenvalues, [0.99, -0.95, 0.9 + 0.3j, 0.9 - 0.3j], atol=1e-12)
    # the kept modes live in rows 1, 2, 3 and 5 only; rows 0 and 4 are the modes left out
    np.testing.assert_allclose(four.V[[0, 4]], 0.0, atol=1e-12)
    np.testing.assert_allclose(four.W[:, [0, 4]], 0.0, atol=1e-12)
    # the pair's plane has an orthogonal basis of norm 1 in all, so W scales its rows of B by sqrt 2
    assert np.linalg.norm(four.B[2:]) == pytest.approx(np.sqrt(2) * np.linalg.norm(B[1:3]))
    np.testing.assert_allclose(four.W @ A, four.A @ four.W, atol=1e-12)  # xi = W z is the reduced state
    np.testing.assert_allclose(A @ four.V, four.V @ four.A, atol=1e-12)
    np.testing.assert_allclose(four.W @ four.V, np.eye(4), atol=1e-12)
    # the same matrix in other coordinates: the same modal form, the basis moved with it
    other = analysis.top_eigen_modes(_similar(A), 4)
    np.testing.assert_allclose(other.A, four.A, atol=1e-9)
    np.testing.assert_allclose(_similar(A) @ other.V, other.V @ other.A, atol=1e-9)


def test_top_eigen_modes_keeps_a_conjugate_pair_together():
    # the largest is the pair 0.96 +- 0.2i (|lambda| = 0.981), then 0.97, then 0.5
    A = _similar(_block_diagonal(_rotation_block(0.96, 0.2), 0.97, 0.5), seed=1)
    with pytest.raises(analysis.SplitPairError, match=r"split the conjugate pair 0.96 \+- 0.2i.*: n = 2$"):
        analysis.top_eigen_modes(A, 1)
    two = analysis.top_eigen_modes(A, 2)
    np.testing.assert_allclose(two.A, _rotation_block(0.96, 0.2), atol=1e-9)  # b > 0 above the diagonal
    np.testing.assert_allclose(two.eigenvalues, [0.96 + 0.2j, 0.96 - 0.2j], atol=1e-9)
    three = analysis.top_eigen_modes(A, 3)
    np.testing.assert_allclose(three.A, _block_diagonal(_rotation_block(0.96, 0.2), 0.97), atol=1e-9)
    # a real 0.99 first: then n = 2 would split the pair, n = 1 and n = 3 keep it whole
    A = _block_diagonal(0.99, _rotation_block(0.96, 0.2), 0.5)
    with pytest.raises(analysis.SplitPairError, match=r"n = 1 or n = 3$"):
        analysis.top_eigen_modes(A, 2)
    # only pairs: no real model of odd dimension exists; a SplitPairError is a ValueError
    pairs = _similar(_block_diagonal(_rotation_block(0.9, 0.1), _rotation_block(0.5, 0.4)))
    for n in (1, 3):
        with pytest.raises(ValueError, match="split the conjugate pair"):
            analysis.top_eigen_modes(pairs, n)
    assert analysis.top_eigen_modes(pairs, 2).eigenvalues == pytest.approx([0.9 + 0.1j, 0.9 - 0.1j])


def test_top_eigen_modes_with_every_mode_is_similar_to_a():
    A = np.random.default_rng(3).standard_normal((7, 7))
    lam = np.linalg.eigvals(A)
    assert np.any(lam.imag != 0) and np.any(lam.imag == 0)  # real modes and pairs
    full = analysis.top_eigen_modes(A, 7, np.ones(7))
    key = lambda z: (round(z.real, 9), round(z.imag, 9))  # noqa: E731
    np.testing.assert_allclose(sorted(np.linalg.eigvals(full.A), key=key), sorted(lam, key=key), atol=1e-9)
    np.testing.assert_allclose(sorted(full.eigenvalues, key=key), sorted(lam, key=key), atol=1e-9)
    np.testing.assert_allclose(full.V @ full.A @ full.W, A, atol=1e-9)  # A = V A_N V^-1
    np.testing.assert_allclose(full.V @ full.B, np.ones((7, 1)), atol=1e-9)
    mags = np.abs(full.eigenvalues)
    assert np.all(np.diff(mags) <= 1e-12)  # largest first


def test_top_eigen_modes_refuses_bad_input():
    A = np.diag([0.9, 0.8, 0.7])
    with pytest.raises(ValueError, match=r"A must be a square matrix, got shape \(2, 3\)"):
        analysis.top_eigen_modes(np.ones((2, 3)), 1)
    with pytest.raises(ValueError, match="finite entries"):
        analysis.top_eigen_modes(np.diag([0.9, np.nan]), 1)
    for n in (0, 4, -1, 1.5, True):
        with pytest.raises(ValueError, match=r"n must be an integer in \[1, 3\] \(the size of A\)"):
            analysis.top_eigen_modes(A, n)
    with pytest.raises(ValueError, match=r"B must have 3 rows \(the size of A\), got shape \(2, 1\)"):
        analysis.top_eigen_modes(A, 1, np.ones((2, 1)))
    with pytest.raises(ValueError, match="A is not diagonalisable"):
        analysis.top_eigen_modes([[1.0, 1.0], [0.0, 1.0]], 1)  # a Jordan block
