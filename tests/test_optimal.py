"""The dynamic-programming optimum (dkrc_lib.control.optimal)."""

import itertools

import numpy as np
import pytest

from dkrc_lib import envs
from dkrc_lib.control import optimal
from dkrc_lib.control.optimal import ValueGrid


def _grid(V, n_theta, n_thetadot):
    theta = -np.pi + 2 * np.pi * np.arange(n_theta) / n_theta
    thetadot = np.linspace(-8, 8, n_thetadot)
    return ValueGrid(theta, thetadot, np.asarray(V, dtype=np.float64), np.array([-2.0, 0.0, 2.0]))


def test_interp_is_exact_at_grid_points():
    rng = np.random.default_rng(0)
    g = _grid(rng.normal(size=(2, 6, 5)), 6, 5)
    TH, W = np.meshgrid(g.theta, g.thetadot, indexing="ij")
    np.testing.assert_allclose(g.interp(1, TH, W), g.V[1], atol=1e-12)
    np.testing.assert_allclose(g.interp(0, TH, W), g.V[0], atol=1e-12)
    assert g.steps == 1


def test_interp_is_bilinear_between_grid_points():
    # V = a + b i + c j + d i j in grid indices is reproduced exactly inside the grid
    n_th, n_w = 8, 5
    i, j = np.meshgrid(np.arange(n_th), np.arange(n_w), indexing="ij")
    g = _grid((1.0 + 2.0 * i - 3.0 * j + 0.5 * i * j)[None], n_th, n_w)
    dth, dw = 2 * np.pi / n_th, 16 / (n_w - 1)
    rng = np.random.default_rng(1)
    fi, fj = rng.uniform(0, n_th - 1, 50), rng.uniform(0, n_w - 1, 50)
    th, w = -np.pi + fi * dth, -8 + fj * dw
    np.testing.assert_allclose(g.interp(0, th, w), 1.0 + 2.0 * fi - 3.0 * fj + 0.5 * fi * fj, atol=1e-9)


def test_interp_is_periodic_in_theta():
    rng = np.random.default_rng(2)
    g = _grid(rng.normal(size=(1, 6, 5)), 6, 5)
    th, w = rng.uniform(-np.pi, np.pi, 20), rng.uniform(-8, 8, 20)
    np.testing.assert_allclose(g.interp(0, th + 2 * np.pi, w), g.interp(0, th, w), atol=1e-9)
    np.testing.assert_allclose(g.interp(0, th - 4 * np.pi, w), g.interp(0, th, w), atol=1e-9)
    # between the last angle (pi - dth) and pi = -pi, the first: the mean of the two halfway
    dth = 2 * np.pi / 6
    halfway = g.interp(0, np.full(5, np.pi - dth / 2), g.thetadot)
    np.testing.assert_allclose(halfway, 0.5 * (g.V[0, -1] + g.V[0, 0]), atol=1e-9)


def test_interp_is_clamped_in_thetadot():
    rng = np.random.default_rng(3)
    g = _grid(rng.normal(size=(1, 6, 5)), 6, 5)
    np.testing.assert_allclose(g.interp(0, g.theta, np.full(6, 50.0)), g.V[0, :, -1], atol=1e-6)
    np.testing.assert_allclose(g.interp(0, g.theta, np.full(6, -50.0)), g.V[0, :, 0], atol=1e-12)


def test_value_before_the_last_step_is_the_stage_cost():
    # V_{T-1}(x) = min_u c(x, u) exactly at grid points (V_T = 0): th^2 + 0.1 thd^2 with u = 0 available
    g = optimal.solve_dp(12, 9, n_actions=5, steps=3)
    TH, W = np.meshgrid(g.theta, g.thetadot, indexing="ij")
    np.testing.assert_allclose(g.V[2], envs.angle_normalize(TH) ** 2 + 0.1 * W**2, rtol=1e-6)
    np.testing.assert_array_equal(g.V[3], 0.0)
    assert g.V.shape == (4, 12, 9) and g.steps == 3
    np.testing.assert_allclose(g.actions, [-2, -1, 0, 1, 2])


def test_dp_equals_brute_force_when_the_dynamics_stay_on_the_grid():
    # dynamics that map grid points to grid points need no interpolation: the DP must then equal
    # the minimum over every action sequence, found by exhaustive search
    n_th, n_w, steps = 8, 5, 3
    dth, dw = 2 * np.pi / n_th, 16 / (n_w - 1)

    def step(th, thd, u):
        k = np.round(np.asarray(u) / 2.0)  # actions -2, 0, 2 -> -1, 0, 1 grid cells
        return th + k * dth, np.clip(thd - k * dw, -8, 8)

    g = optimal.solve_dp(n_th, n_w, n_actions=3, steps=steps, predict=step)
    for i, j in itertools.product(range(n_th), range(n_w)):
        best = np.inf
        for seq in itertools.product(g.actions, repeat=steps):
            th, thd, total = g.theta[i], g.thetadot[j], 0.0
            for u in seq:
                total += float(envs.pendulum_cost(th, thd, u))
                th, thd = step(th, thd, u)
            best = min(best, total)
        assert g.V[0, i, j] == pytest.approx(best, rel=1e-5), (i, j)


def test_dp_with_the_real_dynamics_is_bounded_by_brute_force():
    # two steps from grid points: V_0 = min_u0 c + V_1(f), with V_1 = min_u1 c interpolated; the
    # interpolation of the convex th^2 + 0.1 thd^2 near the top over-estimates it, never under
    g = optimal.solve_dp(40, 33, n_actions=5, steps=2)
    for i in range(16, 25):  # angles within 0.7 rad of the top: no wrap-around
        for j in range(8, 25):
            th, thd = g.theta[i], g.thetadot[j]
            exact = min(float(envs.pendulum_cost(th, thd, u0) + envs.pendulum_cost(*envs.pendulum_step(th, thd, u0), u1))
                        for u0 in g.actions for u1 in g.actions)
            assert exact - 1e-5 <= g.V[0, i, j] <= exact + 0.25 * ((2 * np.pi / 40) ** 2 + 0.1 * 0.5**2) + 1e-5


def test_solve_dp_refuses_tiny_grids():
    with pytest.raises(ValueError, match="n_theta must be an integer >= 2, got 1"):
        optimal.solve_dp(1, 21)
    with pytest.raises(ValueError, match="steps must be an integer >= 2"):
        optimal.solve_dp(5, 5, steps=1)


def test_the_value_grid_is_solved_once_and_kept_on_disk(data_dir, monkeypatch):
    from dkrc_lib import artifacts, codekeys
    from dkrc_lib.control import optimal

    optimal.value_grid.cache_clear()
    first = optimal.value_grid("quick", (21, 11), 5, 4)
    stem = data_dir / "results" / "quick" / "optimal" / "value-grid-21x11-a5-s4"
    assert stem.with_suffix(".safetensors").exists()
    optimal.value_grid.cache_clear()
    monkeypatch.setattr(optimal, "solve_dp", lambda *a, **k: pytest.fail("solved again"))
    again = optimal.value_grid("quick", (21, 11), 5, 4)
    np.testing.assert_array_equal(first.V, again.V)
    np.testing.assert_array_equal(first.theta, again.theta)
    # a grid of other code is not taken: it is solved again (here: refused by the fake solver)
    monkeypatch.setattr(codekeys.CodeBase, "key", lambda self, modules: "other-code")
    optimal.value_grid.cache_clear()
    with pytest.raises(pytest.fail.Exception, match="solved again"):
        optimal.value_grid("quick", (21, 11), 5, 4)
    with pytest.raises(artifacts.ArtifactError, match="code is"):
        optimal.ValueGrid.load(stem, expect={"code": "another-code"})
    optimal.value_grid.cache_clear()
