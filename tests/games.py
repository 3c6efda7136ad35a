"""Made-up pendulum games for tests (dkrc_lib.evaluate.rollouts.Game)."""

import numpy as np

from dkrc_lib import envs
from dkrc_lib.evaluate.metrics import SUCCESS_STEPS, is_success
from dkrc_lib.evaluate.rollouts import Game


def pendulum_game(theta, thetadot, u=0.0, plans=None, last=None) -> Game:
    """A pendulum game through the states ``(theta, thetadot)`` before each step, then ``last`` (the
    state after the last step; the last given state again if None), spending a constant torque."""
    theta, thetadot = np.asarray(theta, float), np.asarray(thetadot, float)
    states = np.column_stack([theta, thetadot])
    states = np.vstack([states, states[-1:] if last is None else np.asarray(last, float)[None]])
    n = theta.size
    obs = envs.state_to_obs(theta, thetadot)
    return Game("pendulum", obs, np.full((n, 1), float(u)), np.zeros(n), n >= SUCCESS_STEPS and bool(is_success(theta, thetadot)), False,
                envs.state_to_obs(*states[-1]), states, plans=plans)
