"""Every controller of the companion, by name: ``load(name, profile, seed)``.

A controller has ``reset()`` (start of a game) and ``act(obs) -> np.ndarray`` of
shape (1,), ``obs`` being Gymnasium's observation ``[cos th, sin th, thdot]``, and
the attributes ``name``, ``train_samples`` (environment transitions used to make
it) and ``train_seconds``. Learned controllers are loaded from
``data/artifacts/<profile>/`` and trained first when there is no artifact.

=====================  ==================================================================
name                   what it is
=====================  ==================================================================
``dkrc-faithful-mpc``  the paper's DKRC: lifted linear model, MPC on C^T Q C (faithful)
``dkrc-faithful-lqr``  LQR on the faithful lifted model
``dkrc-global-mpc``    variant: state kept in the lift, multi-step loss; global model MPC
``dkrc-lqr``           LQR on that variant's global lifted model
``dkrc-mpc``           the best DKRC variant: local models refitted along the plan (LTV MPC),
                       with the environment's angle cost
``el-mpc``             MPC on the Euler-Lagrange ZOH model as printed (eq. zoh_mat)
``el-lqr``             LQR on the ZOH of the Euler-Lagrange linearisation in (th, thdot)
``optimal``            the true-model optimum, dynamic programming on a grid
``ddpg``               DDPG with the paper's hyperparameters (table my-label)
``sb3-ddpg``           stable-baselines3 DDPG with the rl-zoo hyperparameters
=====================  ==================================================================
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import lru_cache
from typing import Callable

import numpy as np

from . import artifacts, models, paper
from .ddpg import DDPGConfig, DDPGPolicy, train_ddpg
from .dkrc import X_STAR, DKRCConfig, DKRCModel, collect_transitions, train_dkrc
from .envs import DT, MAX_TORQUE
from .local import LocalModel, unit_circle
from .lqr import AngleLQR, dlqr
from .mpc import MPC
from .optimal import DPController, solve_dp
from .paths import artifacts_dir
from .profiles import Profile, get_profile

__all__ = [
    "OBS_Q",
    "OBS_R",
    "MPC_HORIZON",
    "CONTROLLERS",
    "names",
    "load",
    "dkrc_config",
    "load_dkrc_model",
    "LiftedMPC",
    "LiftedLQR",
    "LocalMPC",
    "StateMPC",
    "angle_stage_cost",
    "local_dkrc_data",
    "ddpg_config",
    "load_ddpg",
    "train_missing",
]

OBS_Q = np.diag([1.0, 1.0, 0.1])
"""Weights on x - x* = [cos th - 1, sin th, thdot]: (cos-1)^2 + sin^2 = 2 - 2 cos th ~ th^2."""
OBS_R = 0.001
"""The environment's torque weight."""
MPC_HORIZON = 30
"""Planning steps of every MPC here (1.5 s)."""

DKRC_VARIANTS = {
    "faithful": {},
    "kept": {"keep_state": True, "pred_steps": 10, "pred_weight": 1.0},
}
"""Model variants: the paper's method, and the state kept in the lift with a 10-step prediction loss."""


def dkrc_config(variant: str, profile: str | Profile) -> DKRCConfig:
    """The DKRC configuration of a model variant at a profile's scale."""
    P = get_profile(profile)
    try:
        extra = DKRC_VARIANTS[variant]
    except KeyError:
        raise ValueError(f"unknown DKRC variant {variant!r}; choose from {', '.join(DKRC_VARIANTS)}") from None
    return DKRCConfig(n_transitions=P.dkrc_transitions, epochs=P.dkrc_epochs, episode_steps=20, **extra)


def load_dkrc_model(variant: str, profile: str | Profile = "paper", seed: int = 0, progress: bool = False) -> DKRCModel:
    """Load the trained DKRC model of a variant (training and saving it first if there is none).

    Raises
    ------
    ArtifactError
        If an artifact exists but is corrupt or was trained with another configuration.
    """
    P = get_profile(profile)
    cfg = dkrc_config(variant, P)
    _check_seed(seed)
    stem = artifacts_dir(P.name) / f"dkrc-{variant}-seed{seed}"
    if stem.with_suffix(".json").exists():
        try:
            return DKRCModel.load(stem, cfg=cfg, seed=seed)
        except artifacts.ArtifactError as err:
            raise artifacts.ArtifactError(f"{err}\n(delete {stem}.* to retrain it)") from None
    model = train_dkrc(cfg, seed=seed, progress=progress)
    model.save(stem)
    return model


def ddpg_config(profile: str | Profile) -> DDPGConfig:
    """The paper's DDPG settings at a profile's scale (``learning_starts`` at most half the steps)."""
    P = get_profile(profile)
    return DDPGConfig(total_steps=P.ddpg_steps, learning_starts=min(1_000, P.ddpg_steps // 2),
                      eval_every=max(P.ddpg_steps // 10, 1))


def load_ddpg(variant: str, profile: str | Profile = "paper", seed: int = 0, progress: bool = False) -> DDPGPolicy:
    """Load (training and saving it first if there is none) a DDPG policy: ``"paper"`` or ``"sb3"``."""
    P = get_profile(profile)
    _check_seed(seed)
    if variant not in ("paper", "sb3"):
        raise ValueError(f"unknown DDPG variant {variant!r}; choose 'paper' or 'sb3'")
    stem = artifacts_dir(P.name) / f"ddpg-{variant}-seed{seed}"
    cfg = ddpg_config(P) if variant == "paper" else None
    if stem.with_suffix(".json").exists():
        try:
            policy = DDPGPolicy.load(stem, cfg=cfg, seed=seed)
        except artifacts.ArtifactError as err:
            raise artifacts.ArtifactError(f"{err}\n(delete {stem}.* to retrain it)") from None
        if variant == "sb3" and policy.cfg.total_steps != P.sb3_steps:
            raise artifacts.ArtifactError(f"{stem}: trained for {policy.cfg.total_steps} steps, the profile asks "
                                          f"for {P.sb3_steps}\n(delete {stem}.* to retrain it)")
        return policy
    if variant == "paper":
        policy = train_ddpg(cfg, seed=seed, progress=progress)
    else:
        from .sb3 import train_sb3_ddpg

        policy = train_sb3_ddpg(P.sb3_steps, seed=seed, eval_every=max(P.sb3_steps // 10, 1), progress=progress)
    policy.save(stem)
    return policy


def _train_one(args):
    kind, variant, profile, seed = args
    if kind == "dkrc":
        load_dkrc_model(variant, profile, seed)
    else:
        load_ddpg(variant, profile, seed)
    return seed


def train_missing(kind: str, variant: str, profile: str | Profile, seeds, workers: int = 2) -> None:
    """Train (in ``workers`` processes) the artifacts of these seeds that do not exist yet.

    Each seed's training is independent and deterministic, so running them side by
    side gives the same artifacts as running them one after the other.
    """
    import concurrent.futures as cf
    import multiprocessing as mp

    P = get_profile(profile)
    if kind not in ("dkrc", "ddpg"):
        raise ValueError(f"kind must be 'dkrc' or 'ddpg', got {kind!r}")
    prefix = "dkrc" if kind == "dkrc" else "ddpg"
    todo = [s for s in seeds if not (artifacts_dir(P.name) / f"{prefix}-{variant}-seed{s}.json").exists()]
    if not todo:
        return
    if workers <= 1 or len(todo) == 1:
        for s in todo:
            _train_one((kind, variant, P.name, s))
        return
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("fork")) as pool:
        list(pool.map(_train_one, [(kind, variant, P.name, s) for s in todo]))


def _check_seed(seed):
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")


class _Base:
    name = "controller"
    train_samples = 0
    train_seconds = 0.0

    def reset(self):
        pass


class LiftedMPC(_Base):
    """MPC on a DKRC model's global lifted model: z = z(x), plan with (A, B), cost on C_z z."""

    def __init__(self, model: DKRCModel, horizon: int = MPC_HORIZON):
        self.model = model
        self.mpc = MPC(model.A, model.B, model.C_z, OBS_Q, OBS_R, horizon)
        self.train_samples, self.train_seconds = model.n_samples, model.train_seconds

    def reset(self):
        self.mpc.reset()

    def act(self, obs):
        return np.array([self.mpc.solve(self.model.lift_obs(obs))], dtype=np.float32)

    def planned_obs(self) -> np.ndarray | None:
        """The current plan in observation space, through the decoder ((H+1, 3))."""
        if self.mpc.plan_z is None:
            return None
        return self.model.decode(self.mpc.plan_z)


class LiftedLQR(_Base):
    """``u = clip(-K z(x))`` with K the discrete LQR of (A, B, C_z^T Q C_z, R).

    Raises ``ValueError`` at construction when the Riccati equation has no
    stabilising solution for the learned model.
    """

    def __init__(self, model: DKRCModel):
        self.model = model
        Qz = model.C_z.T @ OBS_Q @ model.C_z + 1e-8 * np.eye(model.A.shape[0])
        try:
            self.K, _, self.eigenvalues = dlqr(model.A, model.B, Qz, [[OBS_R]])
        except Exception as err:
            raise ValueError(f"no LQR for this lifted model: {err}") from None
        self.train_samples, self.train_seconds = model.n_samples, model.train_seconds

    def act(self, obs):
        u = -self.K @ self.model.lift_obs(obs)
        return np.clip(u, -MAX_TORQUE, MAX_TORQUE).astype(np.float32)


class LocalMPC(_Base):
    """MPC with local models refitted at every point of the plan (a time-varying affine model).

    At each step the previous plan, shifted by one step and started from the
    measured state, is the linearisation trajectory; the first step (no plan yet)
    rolls the local model out under zero torque. One convex QP per step
    (a real-time iteration of sequential convex programming).
    """

    def __init__(self, local: LocalModel, horizon: int = MPC_HORIZON, cost: str = "obs",
                 train_samples: int = 0, train_seconds: float = 0.0):
        if cost not in ("obs", "angle"):
            raise ValueError(f"cost must be 'obs' or 'angle', got {cost!r}")
        self.cost = cost
        self.local = local
        A0, B0, _ = local.fit(X_STAR[None])
        self.mpc = MPC(A0[0], B0[0], np.eye(3), OBS_Q, OBS_R, horizon)
        self.horizon = horizon
        self.train_samples, self.train_seconds = train_samples, train_seconds

    def reset(self):
        self.mpc.reset()

    def act(self, obs):
        x0 = unit_circle(np.asarray(obs, dtype=float))
        if self.mpc.plan_z is None:
            points = self.local.rollout(x0, np.zeros(self.horizon))[:-1]
        else:
            points = np.vstack([x0[None], self.mpc.plan_z[2:] + X_STAR])
        As, Bs, cs = self.local.fit(points)
        stage = angle_stage_cost(points) if self.cost == "angle" else None
        return np.array([self.mpc.solve_ltv(x0 - X_STAR, As, Bs, cs, stage)], dtype=np.float32)

    def planned_obs(self) -> np.ndarray | None:
        """The current plan in observation space ((H+1, 3))."""
        return None if self.mpc.plan_z is None else unit_circle(self.mpc.plan_z + X_STAR)


def angle_stage_cost(points) -> tuple[np.ndarray, np.ndarray]:
    """The environment's cost th^2 + 0.1 thdot^2, made quadratic in e = x - x* around each point.

    With th ~= th_k + g_k^T (x - x_k) (g_k = [-sin th_k, cos th_k, 0], the gradient of
    atan2 on the unit circle), th^2 ~= (g_k^T e + h_k)^2 with h_k = th_k - g_k^T (x_k - x*):
    W_k = g_k g_k^T + diag(0, 0, 0.1) and q_k = 2 h_k g_k (a Gauss-Newton model of the cost).
    """
    points = unit_circle(points)
    th = np.arctan2(points[:, 1], points[:, 0])
    g = np.stack([-points[:, 1], points[:, 0], np.zeros(len(th))], axis=1)
    h = th - np.einsum("hi,hi->h", g, points - X_STAR)
    Ws = g[:, :, None] * g[:, None, :] + np.diag([0.0, 0.0, 0.1])[None]
    return Ws, 2 * h[:, None] * g


class StateMPC(_Base):
    """MPC on a fixed linear model of e = x - x* in observation coordinates."""

    def __init__(self, A, B, horizon: int = MPC_HORIZON):
        self.mpc = MPC(A, B, np.eye(3), OBS_Q, OBS_R, horizon)

    def reset(self):
        self.mpc.reset()

    def act(self, obs):
        return np.array([self.mpc.solve(np.asarray(obs, dtype=float) - X_STAR)], dtype=np.float32)


@lru_cache(maxsize=4)
def _value_grid(shape: tuple[int, int]):
    return solve_dp(*shape, n_actions=41, steps=200)


def _el_theta_model():
    """ZOH of the Euler-Lagrange linearisation at the upright: d/dt [th, thdot] = [[0, 1], [a, 0]] x + [0, b] u."""
    Ac = np.array([[0.0, 1.0], [15.0, 0.0]])
    Bc = np.array([[0.0], [3.0]])
    return models.zoh(Ac, Bc, DT)


def local_dkrc_data(profile: str | Profile, seed: int):
    """The transitions of the DKRC models of this profile and seed (all of them, K = n_transitions)."""
    cfg = dkrc_config("kept", profile)
    return collect_transitions(cfg.n_transitions, cfg.episode_steps, seed, cfg.starts)


def _build_dkrc_mpc(P, seed):
    start = time.perf_counter()
    data = local_dkrc_data(P, seed)
    local = LocalModel(data)
    return LocalMPC(local, cost="angle", train_samples=data.n, train_seconds=time.perf_counter() - start)


def _build_el_lqr(P, seed):
    K, _, _ = dlqr(*_el_theta_model(), np.diag([1.0, 0.1]), [[OBS_R]])
    return AngleLQR(K)


@dataclass(frozen=True)
class Spec:
    """How to make one named controller."""

    description: str
    build: Callable[[Profile, int], object]
    learned: bool


CONTROLLERS: dict[str, Spec] = {
    "dkrc-faithful-mpc": Spec("DKRC as the paper states it, MPC on the lifted model",
                              lambda P, s: LiftedMPC(load_dkrc_model("faithful", P, s)), True),
    "dkrc-faithful-lqr": Spec("DKRC as the paper states it, LQR on the lifted model",
                              lambda P, s: LiftedLQR(load_dkrc_model("faithful", P, s)), True),
    "dkrc-global-mpc": Spec("DKRC, state kept in the lift, 10-step loss; MPC on the global model",
                            lambda P, s: LiftedMPC(load_dkrc_model("kept", P, s)), True),
    "dkrc-lqr": Spec("DKRC, state kept in the lift, 10-step loss; LQR on the global model",
                     lambda P, s: LiftedLQR(load_dkrc_model("kept", P, s)), True),
    "dkrc-mpc": Spec("DKRC-local: local least-squares models refitted along the plan, angle cost (best variant)",
                     _build_dkrc_mpc, True),
    "el-mpc": Spec("MPC on the Euler-Lagrange ZOH model as the paper prints it (eq. zoh_mat)",
                   lambda P, s: StateMPC(paper.matrix("A_d"), paper.matrix("B_d")), False),
    "el-lqr": Spec("LQR on the ZOH of the Euler-Lagrange linearisation in (th, thdot)", _build_el_lqr, False),
    "optimal": Spec("true-model optimum: dynamic programming on a (th, thdot) grid",
                    lambda P, s: DPController(_value_grid(tuple(P.dp_grid))), False),
    "ddpg": Spec("DDPG with the paper's hyperparameters (table my-label)", lambda P, s: load_ddpg("paper", P, s), True),
    "sb3-ddpg": Spec("stable-baselines3 DDPG with the rl-zoo hyperparameters", lambda P, s: load_ddpg("sb3", P, s), True),
}


def names() -> list[str]:
    """The controllers' names."""
    return list(CONTROLLERS)


def load(name: str, profile: str = "paper", seed: int = 0):
    """The controller called ``name``, for a profile and a training seed.

    Raises
    ------
    ValueError
        For an unknown name, profile or a bad seed (before any training).
    ArtifactError
        For a corrupt or mismatched artifact.
    """
    try:
        spec = CONTROLLERS[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; choose from {', '.join(CONTROLLERS)}") from None
    P = get_profile(profile)
    _check_seed(seed)
    controller = spec.build(P, int(seed))
    controller.name = name
    return controller
