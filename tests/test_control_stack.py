"""One control stack for both systems (dkrc_lib.control.task and the MPCs written against it).

The golden actions were recorded from the two copies of the stack that this one replaced (the
pendulum's ``LiftedMPC``/``BilinearMPC`` and the lander's ``LanderLiftedMPC``/``LanderBilinearMPC``;
the bilinear MPC since split into ``BilinearRTI`` and ``BilinearILQR``, one class per planner) on
fixed models and observations (``tests/golden_controllers.py``): the shared stack must act bit for
bit as they did.
"""

import json

import numpy as np
import pytest

import golden_controllers as golden
from dkrc_lib import envs
from dkrc_lib.control import task
from dkrc_lib.control.policies import BilinearRTI, LiftedMPC


@pytest.fixture(scope="module")
def played():
    m = golden.models()
    return {name: golden.play(c, system) for name, (c, system) in golden.controllers(m).items()}


@pytest.mark.parametrize("name", sorted(json.loads(golden.GOLDEN.read_text())))
def test_the_shared_stack_acts_bit_for_bit_as_the_two_copies_did(played, name):
    assert played[name] == json.loads(golden.GOLDEN.read_text())[name]


def test_the_golden_games_exercise_what_they_guard():
    gold = json.loads(golden.GOLDEN.read_text())
    # the raw reading differs from the projected one on the scaled observations
    assert gold["pendulum LiftedMPC"] != gold["pendulum LiftedMPC raw"]
    # the touchdown rule acts on the last observations (both legs down): without it, other actions
    assert gold["lander BilinearRTI"][-4:] == [[-1.0, 0.0]] * 4
    free = BilinearRTI(golden.models()["lander-flight"], task=task.LANDER_FLIGHT, override=False)
    assert golden.play(free, "lander")[-4:] != [[-1.0, 0.0]] * 4
    # the plans are not all at the bounds
    assert any(abs(a[0]) < 1.9 for a in gold["pendulum dkrc_mpc"])


def test_tasks_read_their_sizes_and_bounds_from_the_environments():
    pend, lander = envs.make_pendulum(), envs.make_lander()
    assert task.PENDULUM.obs_size == pend.observation_space.shape[0] == 3
    np.testing.assert_array_equal(task.PENDULUM.umax, pend.action_space.high)
    for t in (task.LANDER, task.LANDER_FLIGHT):
        assert t.obs_size == lander.observation_space.shape[0] and t.input_size == lander.action_space.shape[0]
        np.testing.assert_array_equal(t.umax, lander.action_space.high)
    assert task.LANDER_FLIGHT.model_size == 7 and task.LANDER.model_size == 8


def test_a_task_reads_its_coordinates_and_refuses_a_wrong_observation():
    scaled = 0.8 * envs.state_to_obs(0.3, 1.0)
    np.testing.assert_allclose(np.hypot(*task.PENDULUM.read(scaled)[:2]), 1.0)
    np.testing.assert_array_equal(task.PENDULUM.read(scaled, "raw"), scaled)
    obs = np.arange(8.0)
    np.testing.assert_array_equal(task.LANDER_FLIGHT.read(obs), [0, 1, 2, 3, 4, 5, 1])
    np.testing.assert_array_equal(task.LANDER.read(obs), obs)
    with pytest.raises(ValueError, match="shape"):
        task.LANDER.read(np.zeros(3))
    with pytest.raises(ValueError, match="reading"):
        task.PENDULUM.read(scaled, "sideways")


def test_a_controller_refuses_a_model_or_cost_of_another_task():
    m = golden.models()
    with pytest.raises(ValueError, match="lander-flight.*7 coordinates and 2 inputs, got 3 and 1"):
        BilinearRTI(m["pendulum-bilinear"], task=task.LANDER_FLIGHT)
    with pytest.raises(ValueError, match="cost"):
        BilinearRTI(m["lander-flight"], task=task.LANDER_FLIGHT, cost="angle")
    with pytest.raises(ValueError, match="pendulum"):
        LiftedMPC(m["lander-dkrc"])


def test_the_stage_costs_are_the_tasks():
    x = envs.state_to_obs(np.array([0.0, 0.5, -2.0]), np.array([0.0, 1.0, 3.0]))
    exact = float(np.sum(np.array([0.0, 0.5, -2.0]) ** 2 + 0.1 * np.array([0.0, 1.0, 3.0]) ** 2))
    assert task.PENDULUM.cost("angle").value(x) == pytest.approx(exact)
    e = x - envs.GOAL_OBS
    assert task.PENDULUM.cost("obs").value(x) == pytest.approx(float(np.sum(e @ task.PENDULUM.Q * e)))
    Ws, qs = task.LANDER_FLIGHT.cost("obs").quadratic(np.zeros((4, 7)))
    assert Ws.shape == (4, 7, 7) and not qs.any() and Ws[0, 6, 6] == 0.0  # the constant costs nothing
    assert task.PENDULUM.cost().name == "angle" and task.LANDER_FLIGHT.cost("reward").terminal(np.zeros(7)) is not None
    with pytest.raises(ValueError, match="cost"):
        task.PENDULUM.cost("reward")  # the lander's, not the pendulum's


def test_the_tasks_sizes_and_bounds_are_the_environments_spaces():
    for t, make in ((task.PENDULUM, envs.make_pendulum), (task.LANDER, envs.make_lander),
                    (task.LANDER_FLIGHT, envs.make_lander)):
        env = make()
        assert (t.obs_size, t.input_size) == (env.observation_space.shape[0], env.action_space.shape[0]), t.name
        np.testing.assert_array_equal(t.umax, env.action_space.high)
        env.close()


def test_no_environment_is_made_when_the_tasks_are_imported():
    import subprocess
    import sys

    code = ("import gymnasium, dkrc_lib.control.task; made = []; orig = gymnasium.make\n"
            "import importlib; gymnasium.make = lambda *a, **k: made.append(a) or orig(*a, **k)\n"
            "importlib.reload(dkrc_lib.control.task); print(len(made))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "0"
