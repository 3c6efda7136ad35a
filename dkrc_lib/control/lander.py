"""The Lunar Lander's controllers as policies, and their evaluation (chapter 7).

Every policy here has ``reset()`` and ``act(obs)``: ``obs`` is Gymnasium's 8 observations and
``act`` returns the action, float32 of shape (2,), within [-1, 1]; an observation of another
shape is refused with a ``ValueError``. Like the pendulum's policies (:mod:`.policies`), each has
``name``, ``train_samples`` and ``train_seconds``.

==================  ===============================================================================
policy              acts by
==================  ===============================================================================
HeuristicLander     Gymnasium's own ``heuristic`` (a hand-tuned PD law), unchanged
LanderLiftedMPC     the paper's DKRC: MPC on the lifted linear model z' = A z + B u, cost on C_z z
LanderBilinearMPC   MPC on a bilinear lifted model of the flight, linearised along the previous
                    plan (LTV MPC), planned in engine powers; engines off on touchdown
==================  ===============================================================================
"""

from __future__ import annotations

import numpy as np

from ..config import check_int
from ..envs import actions_from_inputs, check_lander_obs, flight_obs, make_lander, play
from ..evaluate.metrics import mean_ci
from ..evaluate.rollouts import EVAL_SEED, random_starts
from .mpc import MPC
from .policy import Policy

__all__ = [
    "LANDER_HORIZON",
    "LANDER_Q",
    "LANDER_R",
    "HeuristicLander",
    "LanderLiftedMPC",
    "LanderBilinearMPC",
    "evaluate_lander",
    "lander_games",
    "prediction_error",
    "plan_gaps",
]

LANDER_HORIZON = 30
"""Planning steps of the lander's MPCs (0.6 s)."""
LANDER_Q = np.diag([5.0, 1.0, 1.0, 1.0, 1.0, 0.1])
"""Stage weights on the flight coordinates' distance to the goal (x, y, vx, vy, angle, angular
velocity): the pad's centre at rest. Chosen on the development games (seeds 0 and 1)."""
LANDER_R = np.array([0.1, 0.1])
"""Input weights (main, side)."""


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


class LanderLiftedMPC(Policy):
    """The paper's DKRC on the lander: MPC on a DKRC model's lifted linear model (raw observations and
    actions), cost ``(C_z z)^T Q (C_z z) + u^T R u`` towards "on the pad at rest" (legs down), |u| <= 1."""

    def __init__(self, model, horizon: int = LANDER_HORIZON):
        if model.d != 8 or model.m != 2:
            raise ValueError(f"LanderLiftedMPC needs a model of 8 observations and 2 inputs, got {model.d}, {model.m}")
        self.model = model
        Q = np.zeros((8, 8))
        Q[:6, :6] = LANDER_Q
        self.mpc = MPC(model.A, model.B, model.C_z, Q, LANDER_R, check_int("horizon", horizon), umax=1.0)
        self.train_samples, self.train_seconds = model.n_samples, model.train_seconds

    def reset(self):
        self.mpc.reset()

    def act(self, obs):
        u = self.mpc.solve(self.model.lift_obs(check_lander_obs(obs)))
        return np.clip(u, -1.0, 1.0).astype(np.float32)

    def planned_obs(self) -> np.ndarray | None:
        """The current plan in observation space through the decoder ((H+1, 6): the flight coordinates)."""
        if self.mpc.plan_z is None:
            return None
        return self.model.decode(self.mpc.plan_z)[:, :6]


class LanderBilinearMPC(Policy):
    """MPC on one bilinear lifted model of the flight (:class:`~dkrc_lib.learn.bilinear.BilinearModel`
    on :func:`~dkrc_lib.envs.flight_obs`, inputs :func:`~dkrc_lib.envs.model_inputs`).

    At each step the previous plan's inputs, shifted by one step, are rolled out with the model from
    z(x); the model linearised along that rollout is the time-varying affine model of one convex QP
    (as the pendulum's :class:`~dkrc_lib.control.policies.BilinearMPC`). The cost is quadratic in the
    distance to the pad's centre at rest (:data:`LANDER_Q`, :data:`LANDER_R`); the terminal weight is
    twice the stage weight (the constant coordinate of the lift makes the Riccati equation singular).
    The planned engine powers are realised by :func:`~dkrc_lib.envs.actions_from_inputs`.

    Parameters
    ----------
    touchdown
        With both legs on the ground, cut the engines (``[-1, 0]``): the model knows only the flight
        (its data leave out ground contact), so on the ground it would keep hovering and the lander
        would never come to rest. The one hand-written rule; ``False`` is its ablation. (Cutting
        them on the first leg's contact, or cutting only the side engines, landed fewer of the
        development games.)
    """

    def __init__(self, model, horizon: int = LANDER_HORIZON, touchdown: bool = True, Q=LANDER_Q, R=LANDER_R):
        if model.d != 7 or model.m != 2:
            raise ValueError(f"LanderBilinearMPC needs a flight model of 7 coordinates and 2 inputs, got {model.d}, {model.m}")
        self.model = model
        self.horizon = check_int("horizon", horizon)
        self.touchdown = bool(touchdown)
        Qf = np.zeros((7, 7))
        Qf[:6, :6] = Q
        self.mpc = MPC(model.A, model.B, model.C_z, Qf, R, self.horizon, umax=1.0, terminal="double")
        self.train_samples, self.train_seconds = model.n_samples, model.train_seconds

    def reset(self):
        self.mpc.reset()
        self._z0 = None

    def nominal_inputs(self) -> np.ndarray:
        """The inputs (H, 2) the next QP linearises along: the previous plan shifted, or zeros (half
        main power, no side engine) at a game's start."""
        shifted = self.mpc.shifted_plan()
        return np.zeros((self.horizon, 2)) if shifted is None else shifted

    def act(self, obs):
        obs = check_lander_obs(obs)
        z0 = self._z0 = self.model.lift_obs(flight_obs(obs))
        u_bar = self.nominal_inputs()
        z_bar = self.model.rollout(z0, u_bar[:-1])
        As, Bs, cs = self.model.linearise(z_bar, u_bar)
        u = self.mpc.solve_ltv(z0, As, Bs, cs)
        if self.touchdown and obs[6] > 0.5 and obs[7] > 0.5:
            return np.array([-1.0, 0.0], dtype=np.float32)
        return actions_from_inputs(u)

    def planned_obs(self) -> np.ndarray | None:
        """The bilinear model's prediction under the planned inputs, in the flight coordinates ((H+1, 6))."""
        if self.mpc.plan_z is None or self._z0 is None:
            return None
        return self.model.state_of(self.model.rollout(self._z0, self.mpc.plan_u))[:, :6]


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


def prediction_error(model, data, horizons, coords: int = 6) -> dict[int, float]:
    """Mean error of a lifted model's open-loop prediction of the first ``coords`` observation
    coordinates (the lander's flight coordinates), k steps ahead, on ``data`` (its own coding).

    For every window and start t, the model is rolled k steps from z(x_t) under the recorded inputs:
    a bilinear model (``N``) with its own step, a DKRC model through ``C_z``. The error is the
    Euclidean norm over the coordinates.
    """
    horizons = sorted({check_int("horizon", h) for h in horizons})
    E, T = data.u.shape[:2]
    kmax = horizons[-1]
    if kmax > T:
        raise ValueError(f"horizon {kmax} exceeds the windows' length {T}")
    d, m = data.obs.shape[2], data.u.shape[2]
    starts = np.arange(0, T - kmax + 1)
    x0 = data.obs[:, starts].reshape(-1, d)
    u = np.stack([data.u[:, s:s + kmax] for s in starts], axis=1).reshape(-1, kmax, m)
    truth = np.stack([data.obs[:, s + 1:s + kmax + 1] for s in starts], axis=1).reshape(-1, kmax, d)
    z = model.lift_obs(x0)
    N = getattr(model, "N", np.zeros((m, z.shape[1], z.shape[1])))
    out = {}
    for k in range(1, kmax + 1):
        uk = u[:, k - 1]
        z = z @ model.A.T + uk @ model.B.T + sum(uk[:, j:j + 1] * (z @ N[j].T) for j in range(m))
        if k in horizons:
            pred = model.state_of(z) if hasattr(model, "state_of") else z @ model.C_z.T + model.goal
            out[k] = float(np.linalg.norm(pred[:, :coords] - truth[:, k - 1, :coords], axis=1).mean())
    return out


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
