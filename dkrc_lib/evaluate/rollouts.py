"""Games: play either system with a controller and record everything, and summarise many games.

A *controller* is any object with ``act(obs) -> np.ndarray`` (the environment's action) and,
optionally, ``reset()`` (called at the start of each game); a plain callable ``obs -> action`` is
accepted too. One game type (:class:`Game`), one player (:func:`rollout`) and one summary
(:func:`evaluate`) serve both systems of :data:`SYSTEMS`:

``"pendulum"``
    Gymnasium's Pendulum-v1: a game is ``steps`` steps (the environment's 200 by default; it never
    ends a game itself), from the environment's random start for the seed or from an exact
    ``(theta0, thetadot0)``. Success: upright (|th| <= 0.1, |thdot| <= 0.5) at each of the last
    20 steps (:func:`~dkrc_lib.evaluate.metrics.is_success`; a shorter game is no success).
``"lander"``
    Gymnasium's LunarLander-v3 (continuous): a game runs until the environment ends it (landing at
    rest, a crash, leaving the screen) or its 1,000 steps. Success: *landed*, at rest between the
    flags (:func:`~dkrc_lib.envs.landed`, read from the simulator).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..config import check_choice, check_count, check_int
from ..envs import angle_normalize, fuel_cost, landed, make_lander, make_pendulum, set_state, state_to_obs
from .metrics import SUCCESS_STEPS, is_success, mean_ci

__all__ = ["SYSTEMS", "GAME_BYTES", "Game", "rollout", "random_starts", "curve_starts", "evaluate", "EVAL_SEED",
           "CURVE_SEED_OFFSET"]

SYSTEMS = ("pendulum", "lander")
"""The systems a game can be played on."""


@dataclass
class Game:
    """One game of either system: what the controller saw and did, what it got."""

    system: str
    """``"pendulum"`` or ``"lander"``."""
    obs: np.ndarray
    """Observation the controller saw before each step, (T, d) (noisy if the environment is)."""
    actions: np.ndarray
    """The action applied at each step, (T, m): the pendulum's torque as the environment clipped it
    (N m), the lander's action as the controller returned it (float32)."""
    rewards: np.ndarray
    """The environment's reward of each step, (T,)."""
    success: bool
    """The system's success test (the module's table): upright at the end, or landed."""
    terminated: bool
    """Ended by the environment (the lander's landing at rest, crash or leaving the screen)."""
    last_obs: np.ndarray
    """The observation after the last step, (d,)."""
    states: np.ndarray | None = None
    """The pendulum's true ``(theta, thetadot)`` before each step and after the last, (T+1, 2)
    (the angle unwrapped as the environment keeps it); None for the lander."""
    act_seconds: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Wall time of each ``act`` call."""
    plans: list | None = None
    """With ``record_plans``: the controller's plan after each step (``planned_obs()``), or None."""

    @property
    def ret(self) -> float:
        """The game's return (sum of rewards)."""
        return float(self.rewards.sum())

    @property
    def steps(self) -> int:
        return int(self.rewards.shape[0])

    @property
    def observations(self) -> np.ndarray:
        """Every observation, before each step and after the last, (T+1, d)."""
        return np.vstack([self.obs, self.last_obs[None]])

    def executed(self) -> np.ndarray:
        """The true observations before each step and after the last, (T+1, d): for the pendulum
        from its true state, for the lander as observed (its games are played without noise)."""
        if self.states is not None:
            return state_to_obs(self.states[:, 0], self.states[:, 1])
        return self.observations

    # -- the pendulum's names ------------------------------------------------------------------
    def _pendulum(self, what: str):
        if self.states is None:
            raise AttributeError(f"a {self.system} game has no {what}")
        return self.states

    @property
    def theta(self) -> np.ndarray:
        """The pendulum's angle before each step (rad, unwrapped as the environment keeps it), (T,)."""
        return self._pendulum("theta")[:-1, 0]

    @property
    def thetadot(self) -> np.ndarray:
        """The pendulum's angular velocity before each step (rad/s), (T,)."""
        return self._pendulum("thetadot")[:-1, 1]

    @property
    def theta_wrapped(self) -> np.ndarray:
        """Angle in [-pi, pi)."""
        return angle_normalize(self.theta)

    @property
    def u(self) -> np.ndarray:
        """The pendulum's torque applied at each step (clipped to [-2, 2], N m), (T,)."""
        return self.actions[:, 0]

    @property
    def cost(self) -> np.ndarray:
        """The environment's cost of each step (minus its reward), (T,)."""
        return -self.rewards

    # -- the lander's names -------------------------------------------------------------------
    @property
    def landed(self) -> bool:
        """The lander's success: terminated at rest between the flags."""
        return self.success

    @property
    def crashed(self) -> bool:
        """Terminated without success (the lander's crash, or leaving the screen)."""
        return self.terminated and not self.success

    @property
    def fuel(self) -> float:
        """The lander's engine use: the reward's fuel penalty summed over the game (0.3 per step of
        full main engine)."""
        return float(fuel_cost(self.actions).sum())


def _as_act(controller):
    act = getattr(controller, "act", None)
    if act is None:
        if not callable(controller):
            raise TypeError("a controller needs an act(obs) method or must be callable")
        act = controller
    return act


def rollout(controller, theta0=None, thetadot0=None, *, seed=None, steps=None, env=None, noise=None,
            record_plans: bool = False, system: str = "pendulum") -> Game:
    """Play one game and record it.

    Parameters
    ----------
    controller
        Has ``act(obs)`` (and optionally ``reset()``), or is a callable.
    theta0, thetadot0
        The pendulum's exact initial state; if both are None the environment's random start for
        ``seed`` is used (the lander has only that).
    seed
        Seed of the environment's reset (random start, terrain, noise).
    steps
        At most this many steps, at least 1 (default: the environment's time limit, 200 for the
        pendulum and 1,000 for the lander); the pendulum plays all of them.
    env
        An existing environment of the system to reuse; a new one is made otherwise.
    noise
        ``(low, high)`` multiplicative observation noise (only when ``env`` is None).
    record_plans
        Keep the controller's plan (its ``planned_obs()``) after every step.
    system
        ``"pendulum"`` or ``"lander"`` (:data:`SYSTEMS`).
    """
    check_choice("system", system, SYSTEMS)
    pendulum = system == "pendulum"
    if steps is not None:
        steps = check_int("steps", steps)
    if (theta0 is None) != (thetadot0 is None):
        raise ValueError("give both theta0 and thetadot0, or neither")
    if theta0 is not None and not pendulum:
        raise ValueError("only the pendulum has an exact initial state; the lander starts from its seed")
    if record_plans and not hasattr(controller, "planned_obs"):
        raise TypeError("record_plans needs a controller with planned_obs()")
    if env is None:
        env = (make_pendulum if pendulum else make_lander)(noise=noise)
    elif noise is not None:
        raise ValueError("noise applies only to an environment made here")
    steps = env.spec.max_episode_steps if steps is None else steps
    act = _as_act(controller)
    if hasattr(controller, "reset"):
        controller.reset()
    obs, _ = env.reset(seed=seed)
    if theta0 is not None:
        obs = set_state(env, theta0, thetadot0)
    base = env.unwrapped
    observations, actions, rewards, seconds, states = [], [], [], [], []
    plans = [] if record_plans else None
    terminated = False
    for t in range(steps):
        if pendulum:
            states.append(tuple(base.state))
        observations.append(np.asarray(obs, dtype=float))
        start = time.perf_counter()
        action = np.asarray(act(obs), dtype=np.float32).reshape(env.action_space.shape)
        seconds.append(time.perf_counter() - start)
        if not np.isfinite(action).all():
            raise FloatingPointError(f"controller returned {action} at step {t}")
        if plans is not None:
            plans.append(controller.planned_obs())
        obs, reward, terminated, truncated, _ = env.step(action)
        actions.append([float(base.last_u)] if pendulum else action)
        rewards.append(float(reward))
        if pendulum and terminated:
            raise RuntimeError("Pendulum-v1 does not terminate; unexpected environment")
        if not pendulum and (terminated or truncated):
            break
    if pendulum:
        states.append(tuple(base.state))
        st = np.array(states, dtype=float)
        success = len(st) > SUCCESS_STEPS and is_success(st[:-1, 0], st[:-1, 1])  # shorter: no success
        acts = np.array(actions, dtype=float)
    else:
        st, success, acts = None, landed(env, terminated), np.array(actions, dtype=np.float32)
    return Game(system, np.array(observations), acts, np.array(rewards), bool(success), bool(terminated),
                np.asarray(obs, dtype=float), st, np.array(seconds), plans)


def random_starts(n: int, seed: int) -> list[int]:
    """``n`` reset seeds derived from ``seed``: the same games for every controller."""
    n = check_count("n", n)
    rng = np.random.default_rng([seed, 0x5EED])
    return [int(s) for s in rng.integers(0, 2**31 - 1, size=n)]


GAME_BYTES = {"pendulum": 200 * 16 * 8, "lander": 1000 * 24 * 8}
"""About what one recorded :class:`Game` of each system holds in memory (its steps' observations,
actions, rewards, states and times as float64): :func:`evaluate` keeps every game it plays, so a
count of games that would not fit in memory is refused before the first is played."""

CURVE_SEED_OFFSET = 1000
"""A learner of training seed s scores its learning curve on the random starts of seed 1000 + s."""


def curve_starts(n: int, train_seed: int) -> list[int]:
    """The ``n`` fixed starts on which a learner's greedy policy is scored while it trains (its learning
    curve): the random starts of ``CURVE_SEED_OFFSET + train_seed``, never the book's evaluation games."""
    return random_starts(n, seed=CURVE_SEED_OFFSET + train_seed)


EVAL_SEED = 2026
"""Seed of the evaluation games' random starts. The controllers were developed on the
starts of seeds 0 and 1 (``random_starts(n, 0)``, ``random_starts(n, 1)``), never on these."""


def evaluate(controller, episodes: int, seed: int = EVAL_SEED, noise=None, progress: bool = False,
             system: str = "pendulum") -> dict:
    """Play ``episodes`` games from the random starts of ``seed`` (by default the book's evaluation
    games, never used in development) and summarise them, for either system.

    Returns
    -------
    dict
        ``returns`` and ``successes`` (per game), ``steps`` (per game), ``mean``, ``std``, ``ci95``
        (half-width of the 95% t-interval of the mean), ``success_rate``, ``median_ms`` and ``p95_ms``
        (controller time per step) and ``games``; for the lander also ``crashed`` and ``fuel`` per
        game, ``crash_rate`` and ``mean_fuel``.
    """
    from tqdm import tqdm

    check_choice("system", system, SYSTEMS)
    episodes = check_count("episodes", episodes, item_bytes=GAME_BYTES[system])
    starts = random_starts(episodes, seed)
    env = (make_pendulum if system == "pendulum" else make_lander)(noise=noise)
    games = [rollout(controller, seed=s, env=env, system=system)
             for s in tqdm(starts, desc="games", disable=not progress, leave=False)]
    returns = np.array([g.ret for g in games])
    succ = np.array([g.success for g in games])
    ms = np.concatenate([g.act_seconds for g in games]) * 1e3
    mean, half = mean_ci(returns)
    out = {
        "episodes": episodes,
        "seed": seed,
        "returns": returns,
        "successes": succ,
        "steps": np.array([g.steps for g in games]),
        "mean": mean,
        "std": float(returns.std(ddof=1)) if returns.size > 1 else 0.0,
        "ci95": half,
        "success_rate": float(succ.mean()),
        "median_ms": float(np.median(ms)),
        "p95_ms": float(np.percentile(ms, 95)),
        "games": games,
    }
    if system == "lander":
        crashed, fuel = np.array([g.crashed for g in games]), np.array([g.fuel for g in games])
        out.update(crashed=crashed, fuel=fuel, crash_rate=float(crashed.mean()), mean_fuel=float(fuel.mean()))
    return out
