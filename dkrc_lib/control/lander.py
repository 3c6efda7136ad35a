"""The Lunar Lander's controllers as policies, and their evaluation (chapter 7).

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
lander_dkrc_mpc         :class:`~dkrc_lib.control.policies.BilinearMPC` on a bilinear lifted model
                        of the flight, planned in engine powers; engines off on touchdown (task
                        ``LANDER_FLIGHT``)
======================  ===========================================================================
"""

from __future__ import annotations

import numpy as np

from ..config import check_int
from ..envs import check_lander_obs, make_lander, play
from ..evaluate.metrics import mean_ci
from ..evaluate.rollouts import EVAL_SEED, random_starts
from .policies import BilinearMPC, LiftedMPC
from .policy import Policy
from .task import LANDER, LANDER_FLIGHT

__all__ = [
    "HeuristicLander",
    "lander_faithful_mpc",
    "lander_dkrc_mpc",
    "evaluate_lander",
    "lander_games",
    "plan_gaps",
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


def lander_dkrc_mpc(model, horizon: int | None = None, override: bool = True) -> BilinearMPC:
    """``lander-dkrc-mpc`` (and ``lander-dkrc-linear-mpc``): MPC on a bilinear lifted model of the flight
    (:class:`~dkrc_lib.learn.bilinear.BilinearModel` on :func:`~dkrc_lib.envs.flight_obs`, inputs
    :func:`~dkrc_lib.envs.model_inputs`), one QP per step along the previous plan, engines off on
    touchdown (the task ``LANDER_FLIGHT``; ``override=False`` is the rule's ablation).

    The terminal weight is twice the stage weight: the constant coordinate of the lift makes the
    Riccati equation singular."""
    return BilinearMPC(model, horizon, task=LANDER_FLIGHT, planner="rti", override=override)


def lander_games(controller, seeds, record_plans: bool = False, progress: bool = False) -> list:
    """One game (:class:`~dkrc_lib.envs.LanderGame`) per environment seed."""
    from tqdm import tqdm

    env = make_lander()
    return [play(controller, int(s), env, record_plans=record_plans)
            for s in tqdm(list(seeds), desc="games", disable=not progress, leave=False)]


def evaluate_lander(controller, episodes: int, seed: int = EVAL_SEED, progress: bool = False) -> dict:
    """Play ``episodes`` games from the environment seeds ``random_starts(episodes, seed)`` (by default
    the book's evaluation games, never used in development) and summarise them.

    Returns ``returns``, ``landed``, ``fuel`` and ``steps`` per game, ``mean`` and ``ci95`` (half-width
    of the 95% t-interval) of the return, ``landed_rate``, ``crash_rate``, ``mean_fuel``, ``median_ms``
    and ``p95_ms`` (controller time per step).
    """
    episodes = check_int("episodes", episodes)
    games = lander_games(controller, random_starts(episodes, seed), progress=progress)
    returns = np.array([g.ret for g in games])
    mean, half = mean_ci(returns)
    ms = np.concatenate([g.act_seconds for g in games]) * 1e3
    return {
        "episodes": episodes, "seed": seed, "returns": returns,
        "landed": np.array([g.landed for g in games]), "crashed": np.array([g.crashed for g in games]),
        "fuel": np.array([g.fuel for g in games]), "steps": np.array([g.steps for g in games]),
        "mean": mean, "ci95": half, "landed_rate": float(np.mean([g.landed for g in games])),
        "crash_rate": float(np.mean([g.crashed for g in games])),
        "mean_fuel": float(np.mean([g.fuel for g in games])),
        "median_ms": float(np.median(ms)), "p95_ms": float(np.percentile(ms, 95)),
    }


def plan_gaps(game) -> np.ndarray:
    """For a game played with ``record_plans``: the distance (in x, y) between each plan's k-th point
    and the state executed k steps after the plan was made, (plans, H+1) with NaN past the game's end.

    Column 0 is the plan's start (the measured state, distance 0 up to the lift's round trip)."""
    xy = game.obs[:, :2]
    plans = [p for p in game.plans]
    H1 = max(p.shape[0] for p in plans if p is not None)
    out = np.full((len(plans), H1), np.nan)
    for t, p in enumerate(plans):
        if p is None:
            continue
        # the plan made at step t starts at obs[t] (before the step), its point k predicts obs[t + k]
        n = min(p.shape[0], xy.shape[0] - t)
        out[t, :n] = np.linalg.norm(p[:n, :2] - xy[t:t + n], axis=1)
    return out


def heuristic_lander(profile=None, seed: int = 0) -> "HeuristicLander":
    """``lander-heuristic``: Gymnasium's own heuristic (no profile, no seed)."""
    return HeuristicLander()
