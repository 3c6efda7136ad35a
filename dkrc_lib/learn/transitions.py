"""Transitions: the data DKRC learns from, and how it is collected (the pendulum's and the lander's)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..config import check_choice, check_int, check_seed
from ..envs import MAX_SPEED, MAX_TORQUE, explore, flight_obs, make_pendulum, model_inputs, set_state, state_to_obs

__all__ = ["STARTS", "Transitions", "collect_transitions", "LANDER_CODINGS", "lander_windows",
           "collect_lander_transitions", "lander_transitions"]

STARTS = ("uniform", "reset")
"""How data-collection episodes start (see :func:`collect_transitions`)."""
_COLLECT_SALT = 0xDA7A
"""Stream of the data collection's random starts and torques."""
_SPLIT_SALT = 0x5B117
"""Stream of the train/validation split, distinct from the collection's."""


@dataclass
class Transitions:
    """Episodes of a system: observations ``obs[e, t]`` (E, T+1, d) and inputs ``u[e, t]`` (E, T, m);
    for the pendulum d = 3 and m = 1."""

    obs: np.ndarray
    u: np.ndarray

    def __post_init__(self):
        self.obs = np.asarray(self.obs, dtype=float)
        self.u = np.asarray(self.u, dtype=float)
        if self.obs.ndim != 3 or self.u.ndim != 3 or self.u.shape[:2] != (self.obs.shape[0], self.obs.shape[1] - 1) \
                or min(self.obs.shape[2], self.u.shape[2], self.u.shape[1]) < 1:
            raise ValueError(f"obs must be (E, T+1, d) and u (E, T, m), got {self.obs.shape} and {self.u.shape}")

    @property
    def n(self) -> int:
        """Number of transitions (episodes x steps)."""
        return self.u.shape[0] * self.u.shape[1]

    def pairs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All transitions as flat arrays ``(x_t, u_t, x_{t+1})``."""
        d, m = self.obs.shape[2], self.u.shape[2]
        return self.obs[:, :-1].reshape(-1, d), self.u.reshape(-1, m), self.obs[:, 1:].reshape(-1, d)

    def split(self, val_fraction: float, seed: int) -> tuple["Transitions", "Transitions"]:
        """Split by whole episodes (no leakage between training and validation)."""
        n_ep = self.u.shape[0]
        n_val = max(1, int(round(val_fraction * n_ep)))
        order = np.random.default_rng([seed, _SPLIT_SALT]).permutation(n_ep)
        val, train = order[:n_val], order[n_val:]
        return Transitions(self.obs[train], self.u[train]), Transitions(self.obs[val], self.u[val])


def collect_transitions(n: int, episode_steps: int, seed: int, starts: str = "uniform") -> Transitions:
    """Collect ``n`` transitions of Pendulum-v1 under exploratory torques.

    Every torque is drawn independently from U[-2, 2]. Episodes of
    ``episode_steps`` steps start either uniformly over the whole state space,
    theta ~ U[-pi, pi), thetadot ~ U[-8, 8] (``starts="uniform"``, set exactly with
    :func:`~dkrc_lib.envs.set_state`), or from the environment's own random start,
    theta ~ U[-pi, pi], thetadot ~ U[-1, 1] (``starts="reset"``). The paper does
    not say how its data were excited; the authors' code used zero torque, which
    carries no information about B.
    """
    n, episode_steps = check_int("n", n), check_int("episode_steps", episode_steps)
    seed = check_seed(seed)
    if n % episode_steps:
        raise ValueError(f"n ({n}) must be a multiple of episode_steps ({episode_steps})")
    check_choice("starts", starts, STARTS)
    n_ep = n // episode_steps
    env = make_pendulum()
    rng = np.random.default_rng([seed, _COLLECT_SALT])
    obs = np.empty((n_ep, episode_steps + 1, 3))
    u = rng.uniform(-MAX_TORQUE, MAX_TORQUE, size=(n_ep, episode_steps, 1))
    for e in range(n_ep):
        env.reset(seed=int(rng.integers(2**31 - 1)))
        if starts == "uniform":
            set_state(env, rng.uniform(-np.pi, np.pi), rng.uniform(-MAX_SPEED, MAX_SPEED))
        th, thd = env.unwrapped.state
        obs[e, 0] = state_to_obs(th, thd)
        for t in range(episode_steps):
            env.step(u[e, t].astype(np.float32))
            th, thd = env.unwrapped.state
            obs[e, t + 1] = state_to_obs(th, thd)
    u = u.astype(np.float32).astype(np.float64)  # the torques as the environment applied them
    return Transitions(obs, u)


LANDER_CODINGS = ("flight", "raw")
"""How lander data are coded: ``"flight"`` (the observation :func:`~dkrc_lib.envs.flight_obs`, the
inputs :func:`~dkrc_lib.envs.model_inputs`: this book's lander models) or ``"raw"`` (Gymnasium's 8
observations and the actions as given: the paper's DKRC)."""


def lander_windows(games, window: int = 20, tail: int = 3, coding: str = "flight") -> Transitions:
    """Cut games ``[(obs (T+1, 8), actions (T, 2)), ...]`` into consecutive windows of ``window`` steps.

    The last ``tail`` transitions of every game are left out (the impact that ends an exploratory
    game: the body hitting the ground is no dynamics a model of the flight should learn), and so
    is what remains of a game after its last whole window.
    """
    window = check_int("window", window)
    tail = check_int("tail", tail, minimum=0)
    check_choice("coding", coding, LANDER_CODINGS)
    obs, u = [], []
    for x, a in games:
        xs = flight_obs(x) if coding == "flight" else np.asarray(x, float)
        us = model_inputs(a) if coding == "flight" else np.asarray(a, float)
        usable = len(a) - tail
        for s in range(0, usable - window + 1, window):
            obs.append(xs[s:s + window + 1])
            u.append(us[s:s + window])
    if len(obs) < 2:
        raise ValueError(f"the games give {len(obs)} windows of {window} steps; at least two are needed")
    return Transitions(np.array(obs), np.array(u))


def collect_lander_transitions(games: int, seed: int, window: int = 20, tail: int = 3, coding: str = "flight",
                               policy: str = "ou", sigma: float = 0.5, theta: float = 0.15) -> Transitions:
    """Transitions of the lander from ``games`` exploratory games (:func:`~dkrc_lib.envs.explore`: an
    Ornstein-Uhlenbeck process on each action, as in the DKRC paper), cut by :func:`lander_windows`."""
    return lander_windows(explore(games, seed, policy=policy, sigma=sigma, theta=theta), window, tail, coding)


@lru_cache(maxsize=8)
def lander_transitions(games: int, seed: int, coding: str) -> Transitions:
    """:func:`collect_lander_transitions` of ``games`` exploratory games, collected once per process
    (the lander's models, their configurations and the chapter read the same data): ``coding``
    ``"raw"`` for the faithful lander DKRC, ``"flight"`` for lander-dkrc-mpc's model."""
    check_choice("lander coding", coding, LANDER_CODINGS)
    return collect_lander_transitions(check_int("games", games), check_seed(seed), coding=coding)
