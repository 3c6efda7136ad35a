import numpy as np
import pytest

from dkrc_lib import paper
from dkrc_lib.evaluate import metrics


def test_pcc_hand_checked():
    # deviations a = [-1.5, -.5, .5, 1.5], b = [-1.5, .5, -.5, 1.5]: sum ab = 4, sum a^2 = sum b^2 = 5
    assert metrics.pcc([[1, 2], [3, 4]], [[1, 3], [2, 4]]) == pytest.approx(0.8)


def test_pcc_is_invariant_to_affine_maps_and_sign():
    rng = np.random.default_rng(1)
    A, B = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
    r = metrics.pcc(A, B)
    assert metrics.pcc(2 * A + 1, 3 * B - 4) == pytest.approx(r)
    assert metrics.pcc(A, -B) == pytest.approx(-r)
    assert metrics.pcc(A, A) == pytest.approx(1.0)


def test_pcc_of_printed_matrices_against_numpy():
    A_d, A_k = paper.matrix("A_d"), paper.matrix("A_DKRC")[:3, :3]
    expected = np.corrcoef(A_d.ravel(), A_k.ravel())[0, 1]
    assert metrics.pcc(A_d, A_k) == pytest.approx(expected)
    assert round(metrics.pcc(A_d, A_k), 4) == 0.8916


@pytest.mark.parametrize(
    "A, B, match",
    [
        (np.eye(3), np.eye(2), "same shape"),
        (np.ones((2, 2)), np.eye(2), "constant"),
        (np.eye(2), [[np.nan, 0], [0, 1]], "finite"),
    ],
)
def test_pcc_refuses(A, B, match):
    with pytest.raises(ValueError, match=match):
        metrics.pcc(A, B)


def test_pcc_range_brackets_the_value():
    A_d, A_k = paper.matrix("A_d"), paper.matrix("A_DKRC")[:3, :3]
    lo, hi = metrics.pcc_range(A_d, A_k, 0.005)
    r = metrics.pcc(A_d, A_k)
    assert lo < r < hi
    assert -1 <= lo and hi <= 1
    # a random matrix within the rounding stays inside the range
    rng = np.random.default_rng(0)
    for _ in range(50):
        assert lo - 1e-9 <= metrics.pcc(A_d, A_k + rng.uniform(-0.005, 0.005, A_k.shape)) <= hi + 1e-9


def test_success_criterion():
    n = 200
    up = np.zeros(n)
    assert metrics.is_success(up, up)
    late = up.copy()
    late[-1] = 0.2  # one of the last 20 steps outside the angle band
    assert not metrics.is_success(late, up)
    fast = up.copy()
    fast[-5] = 0.6
    assert not metrics.is_success(up, fast)
    early = up.copy()
    early[:-20] = 3.0  # away before the last 20 steps is fine
    assert metrics.is_success(early, up)
    assert metrics.is_success(up + 2 * np.pi, up)  # angles are wrapped
    with pytest.raises(ValueError, match="need two 1-d series of at least 20 states"):
        metrics.is_success(up[:10], up[:10])


def test_mean_ci():
    mean, half = metrics.mean_ci([1.0, 2.0, 3.0])
    # t(0.975, 2) = 4.302652729911275, sem = 1/sqrt(3)
    assert mean == 2.0 and half == pytest.approx(4.302652729911275 / np.sqrt(3))
    assert metrics.mean_ci([5.0]) == (5.0, 0.0)
    with pytest.raises(ValueError, match="mean_ci needs at least one value"):
        metrics.mean_ci([])
    with pytest.raises(ValueError, match=r"confidence must be in \(0, 1\)"):
        metrics.mean_ci([1.0, 2.0], confidence=1.0)


def test_settling_step():
    th = np.array([3.0, 1.0, 0.05, 0.3, 0.05, 0.0, 0.0])
    thd = np.zeros(7)
    assert metrics.settling_step(th, thd) == 4  # inside from step 4 to the end
    assert metrics.settling_step(th[:4], thd[:4]) is None  # outside at the end
    assert metrics.settling_step(np.zeros(3), np.zeros(3)) == 0
    fast = thd.copy()
    fast[5] = 0.6  # upright but too fast at step 5
    assert metrics.settling_step(th, fast) == 6
    assert metrics.settling_step(th + 2 * np.pi, thd) == 4  # angles are wrapped
