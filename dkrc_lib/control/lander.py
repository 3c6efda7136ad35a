"""The Lunar Lander's controllers as policies (chapter 8); their games are played by
:func:`dkrc_lib.evaluate.rollouts.rollout` and :func:`~dkrc_lib.evaluate.rollouts.evaluate` with ``system="lander"``.

Every policy here has ``reset()`` and ``act(obs)``: ``obs`` is Gymnasium's 8 observations and
``act`` returns the action, float32 of shape (2,), within [-1, 1]; an observation of another
shape is refused with a ``ValueError``. Like the pendulum's policies (:mod:`.policies`), each has
``name``, ``train_samples`` and ``train_seconds``.

======================  ===========================================================================
controller              acts by
======================  ===========================================================================
HeuristicLander         Gymnasium's own ``heuristic`` (a hand-tuned PD law), unchanged
lander_faithful_mpc     the paper's DKRC: :class:`~dkrc_lib.control.policies.LiftedMPC` on the
                        lifted linear model z' = A z + B u in the paper's coding (task ``LANDER``)
lander_dkrc_mpc         :class:`~dkrc_lib.control.policies.BilinearRTI` on a bilinear lifted model
                        of the flight, planned in engine powers; engines off on touchdown (task
                        ``LANDER_FLIGHT``)
======================  ===========================================================================
"""

from __future__ import annotations

import numpy as np

from ..envs import check_lander_obs
from .policies import BilinearRTI, LiftedMPC
from .policy import Policy
from .task import LANDER, LANDER_FLIGHT

__all__ = [
    "HeuristicLander",
    "lander_faithful_mpc",
    "lander_dkrc_mpc",
    "heuristic_lander",
]

class _Continuous:
    """What Gymnasium's ``heuristic(env, s)`` reads of its environment: ``env.unwrapped.continuous``."""

    class unwrapped:  # noqa: N801 - mirrors gym.Env.unwrapped
        continuous = True


class HeuristicLander(Policy):
    """Gymnasium's ``gymnasium.envs.box2d.lunar_lander.heuristic``, exactly: no learning, a reference
    anyone can check. Its action is returned as float32."""

    def act(self, obs):
        from gymnasium.envs.box2d.lunar_lander import heuristic

        check_lander_obs(obs)
        return np.asarray(heuristic(_Continuous, np.asarray(obs)), dtype=np.float32)  # in the obs's own dtype


def lander_faithful_mpc(model, horizon: int | None = None) -> LiftedMPC:
    """``lander-dkrc-faithful-mpc``: the paper's DKRC on the lander, MPC on a DKRC model's lifted linear
    model in the paper's coding (raw observations and actions), cost towards "on the pad at rest"."""
    return LiftedMPC(model, horizon, task=LANDER)


def lander_dkrc_mpc(model, horizon: int | None = None, override: bool = True, cost: str = "obs") -> BilinearRTI:
    """``lander-dkrc-mpc`` (and ``lander-dkrc-linear-mpc``): MPC on a bilinear lifted model of the flight
    (:class:`~dkrc_lib.learn.bilinear.BilinearModel` on :func:`~dkrc_lib.envs.flight_obs`, inputs
    :func:`~dkrc_lib.envs.model_inputs`), one QP per step along the previous plan, engines off on
    touchdown (the task ``LANDER_FLIGHT``; ``override=False`` is the rule's ablation; ``cost="reward"``
    plans with the reward's own cost instead of the quadratic one, another ablation).

    The terminal weight is twice the stage weight: the constant coordinate of the lift makes the
    Riccati equation singular."""
    return BilinearRTI(model, horizon, cost, task=LANDER_FLIGHT, override=override)


def heuristic_lander(profile=None, seed: int = 0) -> "HeuristicLander":
    """``lander-heuristic``: Gymnasium's own heuristic (no profile, no seed)."""
    return HeuristicLander()
