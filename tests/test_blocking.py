"""Move blocking (dkrc_lib.control.blocking): the blocks' maps, the plan's reach, its warm start."""

import numpy as np
import pytest

import golden_controllers as golden
from dkrc_lib.control import task
from dkrc_lib.control.blocking import MoveBlockedMPC, block_maps, check_lengths
from dkrc_lib.control.policies import BilinearRTI


@pytest.fixture(scope="module")
def flight_model():
    return golden.models()["lander-flight"]


def test_a_block_map_is_its_steps_composed_with_the_input_held():
    rng = np.random.default_rng(0)
    T, n, m = 6, 4, 2
    As, Bs, cs = rng.normal(size=(T, n, n)) / 2, rng.normal(size=(T, n, m)), rng.normal(size=(T, n))
    lengths = [1, 2, 3]
    z0, u = rng.normal(size=n), rng.normal(size=(3, m))
    Phi, Gam, c = block_maps(As, Bs, cs, lengths)
    z, zb, t = z0, z0, 0
    for b, k in enumerate(lengths):
        for _ in range(k):
            z = As[t] @ z + Bs[t] @ u[b] + cs[t]
            t += 1
        zb = Phi[b] @ zb + Gam[b] @ u[b] + c[b]
        np.testing.assert_allclose(zb, z, rtol=1e-12, atol=1e-12)


def test_blocks_of_one_step_plan_exactly_as_the_unblocked_mpc(flight_model):
    blocked = MoveBlockedMPC(flight_model, [1] * 30, task=task.LANDER_FLIGHT)
    plain = BilinearRTI(flight_model, 30, "obs", task=task.LANDER_FLIGHT)
    assert golden.play(blocked, "lander") == golden.play(plain, "lander")


def test_the_plan_spans_its_blocks_and_holds_each_input(flight_model):
    c = MoveBlockedMPC(flight_model, [1] * 5 + [4] * 10, task=task.LANDER_FLIGHT, override=False)
    assert c.horizon == 15 and c.steps == 45
    c.act(golden.observations("lander")[0])
    assert c.mpc.plan_u.shape == (15, 2)
    assert len({tuple(u) for u in c.mpc.plan_u[:8].round(6)}) >= 6  # a plan that moves: checks below bite
    z = c.planned_z()
    assert z.shape == (16, flight_model.n)
    per_step = np.repeat(c.mpc.plan_u, c.lengths, axis=0)
    np.testing.assert_allclose(z[-1], flight_model.rollout(c._z0, per_step)[-1])
    # the next plan starts from this one moved on by one step, read at the new blocks' starts
    nxt = c.nominal_inputs()
    np.testing.assert_array_equal(nxt[:4], c.mpc.plan_u[1:5])
    np.testing.assert_array_equal(nxt[4], c.mpc.plan_u[5])  # new step 4 = old step 5 (old block 5)
    np.testing.assert_array_equal(nxt[5], c.mpc.plan_u[5])  # new block 5 starts at old step 6 (block 5)
    np.testing.assert_array_equal(nxt[6], c.mpc.plan_u[6])  # new block 6 starts at old step 10 (block 6)


@pytest.mark.parametrize("bad", [[], [0], [1, 2.5], "abc", [True, 2], 3, None])
def test_lengths_other_than_whole_numbers_are_refused(bad):
    with pytest.raises(ValueError, match="lengths"):
        check_lengths(bad)


def test_maps_of_the_wrong_number_of_steps_are_refused():
    with pytest.raises(ValueError, match="steps"):
        block_maps(np.zeros((3, 2, 2)), np.zeros((3, 2, 1)), np.zeros((3, 2)), [1, 1])
