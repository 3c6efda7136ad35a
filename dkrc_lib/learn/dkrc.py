"""Deep Koopman Representation for Control (DKRC): the lifted model and its training.

The paper's method (section 2.1, algorithm DKRC):

1. a network :math:`\\psi_N` lifts the observation :math:`x = [\\cos\\theta, \\sin\\theta, \\dot\\theta]`
   to :math:`N` dimensions, shifted so that the goal is the origin:
   :math:`z(x) = \\psi_N(x) - \\psi_N(x^*)`;
2. :math:`L_1 = \\frac{1}{L}\\sum_t \\lVert z_{t+1} - K z_t \\rVert` with :math:`K = Z_{t+1} Z_t^\\dagger` (eq. loss1);
3. :math:`[A, B]` from the normal equations :math:`V = M G` (eq. absol) and
   :math:`L_2 = (N - \\operatorname{rank}\\,\\mathrm{ctrb}(A, B)) + \\lVert A \\rVert_1 + \\lVert B \\rVert_1`;
4. train on :math:`L = L_1 + L_2`; then :math:`C = X \\psi_N(X)^\\dagger` and control the lifted
   linear model :math:`z_{t+1} = A z_t + B u_t` with MPC or LQR on the cost :math:`z^\\top C^\\top Q C z + u^\\top R u`.

A decoder network, trained with the encoder on a reconstruction loss, maps
:math:`z` back to :math:`x` (the paper's Fig. decoder).

:class:`DKRCConfig` also holds the options of the variants this companion adds
(the state kept in the lifting, a multi-step prediction loss); ``DKRCConfig()``
with no arguments is the faithful method, with this companion's data choices
(20-step episodes from uniform starts, random torques).

The code is the same for every system: the observation's size, the goal and the scale of the
observation are arguments of :class:`Lift` and :func:`train_dkrc` (the pendulum's by default),
the number of inputs is read off the data. The lander's models (chapter 8) are trained by it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from .. import artifacts
from ..config import Config, check_choice, check_int, check_positive, check_seed
from ..envs import LANDER_GOAL, GOAL_OBS, OBS_SCALE
from ..evaluate.metrics import open_loop_errors
from .nets import mlp, use_fast_cpu
from .transitions import STARTS, Transitions, collect_transitions, lander_transitions

__all__ = [
    "DKRCConfig",
    "Lift",
    "DKRCModel",
    "train_dkrc", "train_lander_dkrc",
    "fit_lifted_model",
    "ctrb_rank",
    "dkrc_losses",
    "prediction_error",
    "PENDULUM_SCALE",
]

PENDULUM_SCALE = OBS_SCALE
"""The pendulum's observation scale: theta-dot enters the networks divided by its limit."""


@dataclass(frozen=True)
class DKRCConfig(Config):
    """Everything that defines one DKRC model. The defaults are the faithful method."""

    lift_dim: int = 8
    """N, the dimension of the lifted space (the paper: 8)."""
    hidden: tuple[int, ...] = (48, 64, 24)
    """Hidden widths of the lifting network (the authors' code: 3-48-64-24-8, tanh)."""
    decoder_hidden: tuple[int, ...] = (24, 64, 48)
    """Hidden widths of the decoder network (z -> x)."""
    epochs: int = 70
    """Passes over the training data (the paper: 70)."""
    batch_size: int = 64
    """Transitions per gradient step (the pseudo-inverses of L1 and L2 are taken per batch)."""
    lr: float = 1e-3
    """Adam learning rate (the authors' code: 1e-3)."""
    n_transitions: int = 2000
    """K, the number of transitions collected (the paper: 2000)."""
    episode_steps: int = 20
    """Length of the data-collection episodes (random starts, random torques; not in the paper)."""
    val_fraction: float = 0.2
    """Share of episodes held out for validation (the authors: 80/20)."""
    rank_weight: float = 1.0
    """Weight of N - rank(ctrb(A, B)) in L2 (it has no gradient; see Notes of :func:`train_dkrc`)."""
    norm_weight: float = 1.0
    """Weight of ||A||_1 + ||B||_1 in L2."""
    recon_weight: float = 1.0
    """Weight of the decoder's reconstruction loss ||dec(z(x)) - x||^2."""
    keep_state: bool = False
    """Variant: lift to z = [x - x*, psi(x) - psi(x*)], so the state is part of z and C is exact."""
    pred_steps: int = 1
    """Variant: steps of the prediction loss (1 is the paper's one-step L1)."""
    pred_weight: float = 0.0
    """Variant: weight of the multi-step prediction loss on the state (0: off)."""
    starts: str = "uniform"
    """How data-collection episodes start: "uniform" over [-pi, pi) x [-8, 8] or "reset" (Gymnasium's)."""

    def __post_init__(self):
        for name in ("lift_dim", "epochs", "batch_size", "n_transitions", "episode_steps", "pred_steps"):
            check_int(name, getattr(self, name))
        for name in ("hidden", "decoder_hidden"):
            for width in getattr(self, name):
                check_int(name, width)
        if not 0 < check_positive("val_fraction", self.val_fraction) < 1:
            raise ValueError(f"val_fraction must be in (0, 1), got {self.val_fraction}")
        if self.n_transitions < 2 * self.episode_steps:
            raise ValueError("n_transitions must cover at least two episodes")
        check_choice("starts", self.starts, STARTS)
        check_positive("lr", self.lr)
        for name in ("rank_weight", "norm_weight", "recon_weight", "pred_weight"):
            check_positive(name, getattr(self, name), allow_zero=True)

    @property
    def z_dim(self) -> int:
        """Dimension of the pendulum's lifted state z (N, plus 3 when the state is kept); for another
        system, :attr:`Lift.z_dim`."""
        return self.lift_dim + (3 if self.keep_state else 0)



class Lift(nn.Module):
    """Encoder psi_N (d -> N, tanh MLP with a linear output) and decoder (z -> d).

    ``goal`` is x* (d values; the pendulum's upright by default) and ``scale`` multiplies the
    observation before the networks (the pendulum's ``[1, 1, 1/8]`` by default).
    """

    def __init__(self, cfg: DKRCConfig, goal=GOAL_OBS, scale=PENDULUM_SCALE):
        super().__init__()
        goal, scale = np.asarray(goal, dtype=np.float64), np.asarray(scale, dtype=np.float64)
        if goal.ndim != 1 or scale.shape != goal.shape:
            raise ValueError(f"goal {goal.shape} and scale {scale.shape} must be vectors of one length")
        self.cfg = cfg
        self.d = d = goal.shape[0]
        self.z_dim = cfg.lift_dim + (d if cfg.keep_state else 0)
        self.psi = mlp([d, *cfg.hidden, cfg.lift_dim])
        self.decoder = mlp([self.z_dim, *cfg.decoder_hidden, d])
        self.register_buffer("x_star", torch.tensor(goal, dtype=torch.float64))
        self.register_buffer("scale", torch.tensor(scale, dtype=torch.float64))

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """psi_N(x)."""
        return self.psi(x * self.scale)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """z(x) = psi_N(x) - psi_N(x*)  (with [x - x*] in front when the state is kept)."""
        z = self.features(x) - self.features(self.x_star)
        if self.cfg.keep_state:
            z = torch.cat([x - self.x_star, z], dim=-1)
        return z

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        return self.decoder(z)


def fit_lifted_model(z0, u, z1):
    """Least squares [A, B] for z1 = A z0 + B u, by the normal equations (eq. absol).

    ``G = W W^T`` and ``V = Z1 W^T`` are (N+m)x(N+m) and N x (N+m), independent of
    the number of samples; ``M = V G^+``. Works on torch tensors (differentiably)
    and on NumPy arrays (float64). Samples are along the first axis.
    """
    is_np = isinstance(z0, np.ndarray)
    if is_np:
        z0, u, z1 = (torch.as_tensor(np.asarray(a, dtype=np.float64)) for a in (z0, u, z1))
    W = torch.cat([z0, u], dim=-1)
    G = W.T @ W
    V = z1.T @ W
    M = V @ torch.linalg.pinv(G)
    n, m = z0.shape[1], u.shape[1]
    A, B = M[:, :n], M[:, n : n + m]
    if is_np:
        A, B = A.numpy(), B.numpy()
    return A, B


def ctrb_rank(A: np.ndarray, B: np.ndarray) -> int:
    """Rank of the controllability matrix ``[B, AB, ..., A^(n-1) B]`` (python-control's ``ctrb``)."""
    import control as ct

    return int(np.linalg.matrix_rank(ct.ctrb(np.asarray(A, dtype=float), np.asarray(B, dtype=float))))


def _windows(data: Transitions, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """All windows of ``steps`` transitions: obs (W, steps+1, d), u (W, steps, m)."""
    E, T = data.u.shape[:2]
    d, m = data.obs.shape[2], data.u.shape[2]
    if steps > T:
        raise ValueError(f"pred_steps ({steps}) exceeds the episode length ({T})")
    idx = np.arange(T - steps + 1)
    obs = np.stack([data.obs[:, i : i + steps + 1] for i in idx], axis=1).reshape(-1, steps + 1, d)
    u = np.stack([data.u[:, i : i + steps] for i in idx], axis=1).reshape(-1, steps, m)
    return obs, u


def dkrc_losses(lift: Lift, obs: torch.Tensor, u: torch.Tensor, cfg: DKRCConfig) -> dict[str, torch.Tensor]:
    """The training losses on a batch of windows (obs: (b, S+1, d), u: (b, S, m))."""
    b, S = u.shape[:2]
    d = lift.d
    z = lift(obs.reshape(-1, d)).reshape(b, S + 1, -1)
    z0, z1, u0 = z[:, 0], z[:, 1], u[:, 0]
    # L1 (eq. loss1): K = z1 z0^+ over the batch; the residual norm per sample
    K = z1.T @ torch.linalg.pinv(z0.T)
    l1 = (z1 - z0 @ K.T).norm(dim=1).mean()
    # L2: [A, B] by the normal equations, the rank deficit of ctrb(A, B), ||A||_1 + ||B||_1
    A, B = fit_lifted_model(z0, u0, z1)
    rank_deficit = lift.z_dim - ctrb_rank(A.detach().numpy(), B.detach().numpy())
    norms = torch.linalg.matrix_norm(A, ord=1) + torch.linalg.matrix_norm(B, ord=1)
    l2 = cfg.rank_weight * torch.as_tensor(float(rank_deficit), dtype=z.dtype) + cfg.norm_weight * norms
    recon = ((lift.decode(z.reshape(-1, z.shape[-1])) - obs.reshape(-1, d)) ** 2).sum(-1).mean()
    total = l1 + l2 + cfg.recon_weight * recon
    out = {"L1": l1, "rank_deficit": torch.tensor(float(rank_deficit)), "norm_AB": norms, "L2": l2, "recon": recon,
           "z_norm": z0.detach().norm(dim=1).mean()}
    if cfg.pred_weight > 0:
        # multi-step prediction of the state by rolling the batch's [A, B] in the lifted space
        zk, pred = z0, []
        for k in range(S):
            zk = zk @ A.T + u[:, k] @ B.T
            pred.append(zk)
        pred = torch.stack(pred, dim=1)
        if cfg.keep_state:
            err = pred[..., :d] - (obs[:, 1:] - lift.x_star)
        else:
            err = lift.decode(pred.reshape(-1, pred.shape[-1])).reshape(b, S, d) - obs[:, 1:]
        pred_loss = (err**2).sum(-1).mean()
        out["pred"] = pred_loss
        total = total + cfg.pred_weight * pred_loss
    out["total"] = total
    return out


@dataclass
class DKRCModel:
    """A trained DKRC model: the lift (encoder, decoder), the lifted linear model, its data."""

    cfg: DKRCConfig
    lift: Lift
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    """Maps psi_N(x) to x (C = X psi_N(X)^+); on z it gives x - x* up to the fit error."""
    train: Transitions
    """The training episodes (the local models of :mod:`dkrc_lib.local` are refitted on them)."""
    history: dict = field(default_factory=dict)
    train_seconds: float = 0.0
    seed: int = 0

    @torch.no_grad()
    def lift_obs(self, obs) -> np.ndarray:
        """z(x) for observation(s) x (float64)."""
        x = torch.as_tensor(np.asarray(obs, dtype=np.float64))
        return self.lift(x).numpy()

    @torch.no_grad()
    def decode(self, z) -> np.ndarray:
        """The decoder's estimate of x from z."""
        return self.lift.decode(torch.as_tensor(np.asarray(z, dtype=np.float64))).numpy()

    @property
    def C_z(self) -> np.ndarray:
        """Output map on z: x - x* ~= C_z z (exact, [I 0], when the state is kept).

        Without the state in z, ``C (psi(x) - psi(x*)) = C psi(x) - C psi(x*)``,
        approximately x - x*: the paper's C applied to the shifted lift.
        """
        if self.cfg.keep_state:
            return np.hstack([np.eye(self.d), np.zeros((self.d, self.cfg.lift_dim))])
        return self.C

    @property
    def d(self) -> int:
        """Dimension of the observation."""
        return self.lift.d

    @property
    def m(self) -> int:
        """Number of inputs."""
        return self.B.shape[1]

    @property
    def goal(self) -> np.ndarray:
        """The goal observation x*."""
        return self.lift.x_star.numpy().copy()

    @property
    def n_samples(self) -> int:
        """Environment transitions used for training (training and validation episodes)."""
        return int(self.history.get("n_train", 0) + self.history.get("n_val", 0))

    # -- artifacts ---------------------------------------------------------------
    def save(self, stem: str | Path) -> Path:
        """Write the model as ``stem.safetensors`` + ``stem.json`` (atomically)."""
        tensors = {f"lift.{k}": v for k, v in self.lift.state_dict().items()}
        tensors.update({
            "A": torch.as_tensor(self.A), "B": torch.as_tensor(self.B), "C": torch.as_tensor(self.C),
            "train_obs": torch.as_tensor(self.train.obs), "train_u": torch.as_tensor(self.train.u),
        })
        meta = {
            "kind": "dkrc",
            "config": self.cfg.to_dict(),
            "seed": self.seed,
            "train_seconds": self.train_seconds,
            "history": self.history,
        }
        return artifacts.save_tensors(stem, tensors, meta)

    @classmethod
    def load(cls, stem: str | Path, cfg: DKRCConfig | None = None, seed: int | None = None) -> "DKRCModel":
        """Load a saved model; with ``cfg``/``seed`` given, refuse one trained with others."""
        tensors, meta = artifacts.load_tensors(stem, "dkrc", expect=artifacts.expected_meta(cfg, seed))
        try:
            cfg = DKRCConfig.from_dict(meta["config"])
            lift = Lift(cfg, tensors["lift.x_star"].numpy(), tensors["lift.scale"].numpy()).double()
            lift.load_state_dict({k[len("lift."):]: v for k, v in tensors.items() if k.startswith("lift.")})
            A, B, C = (tensors[k].numpy() for k in ("A", "B", "C"))
            train = Transitions(tensors["train_obs"].numpy(), tensors["train_u"].numpy())
        except (KeyError, RuntimeError, ValueError, TypeError) as err:
            raise artifacts.ArtifactError(f"{stem}: the artifact does not fit its config: {err}") from None
        n, d = lift.z_dim, lift.d
        if A.shape != (n, n) or B.ndim != 2 or B.shape[0] != n or C.shape != (d, cfg.lift_dim) \
                or train.obs.shape[2] != d or train.u.shape[2] != B.shape[1]:
            raise artifacts.ArtifactError(f"{stem}: matrix shapes {A.shape}, {B.shape}, {C.shape} do not fit z_dim {n}")
        lift.eval()
        return cls(cfg, lift, A, B, C, train, meta["history"], meta["train_seconds"], meta["seed"])


def train_dkrc(cfg: DKRCConfig, seed: int = 0, data: Transitions | None = None, goal=GOAL_OBS,
               scale=PENDULUM_SCALE, progress: bool = False) -> DKRCModel:
    """Collect the pendulum's data (unless given), train the lift, and fit the final lifted model.

    ``goal`` and ``scale`` describe the observation (the pendulum's by default); with ``data``
    of another system (obs (E, T+1, d), u (E, T, m)) the same code learns its model.

    Notes
    -----
    The rank term of L2 is piecewise constant in the network's weights, so it
    contributes no gradient: it changes the loss value, never the update. The
    ``||A||_1 + ||B||_1`` term does have a gradient; together with L1 it is
    smallest for a lift that shrinks towards zero, which only the reconstruction
    loss of the decoder counteracts.

    After training, [A, B] are refitted on all training transitions in float64,
    and ``C = X psi_N(X)^+`` is computed on them.
    """
    from tqdm import tqdm

    seed = check_seed(seed)
    use_fast_cpu()
    torch.manual_seed(seed)
    start = time.perf_counter()
    if data is None:
        data = collect_transitions(cfg.n_transitions, cfg.episode_steps, seed, cfg.starts)
    if data.obs.shape[2] != len(np.asarray(goal)):
        raise ValueError(f"the goal has {len(np.asarray(goal))} values, the observations {data.obs.shape[2]}")
    train, val = data.split(cfg.val_fraction, seed)
    lift = Lift(cfg, goal, scale).double()
    opt = torch.optim.Adam(lift.parameters(), lr=cfg.lr)
    w_obs, w_u = (torch.as_tensor(a) for a in _windows(train, cfg.pred_steps))
    v_obs, v_u = (torch.as_tensor(a) for a in _windows(val, cfg.pred_steps))
    if w_obs.shape[0] < cfg.batch_size:
        raise ValueError(f"{w_obs.shape[0]} training windows are fewer than one batch of {cfg.batch_size}")
    gen = torch.Generator().manual_seed(seed)
    history: dict = {}
    epochs = tqdm(range(cfg.epochs), desc="DKRC epochs", disable=not progress, leave=False)
    for _ in epochs:
        lift.train()
        order = torch.randperm(w_obs.shape[0], generator=gen)
        sums: dict[str, float] = {}
        n_batches = 0
        for i in range(0, len(order) - cfg.batch_size + 1, cfg.batch_size):
            idx = order[i : i + cfg.batch_size]
            losses = dkrc_losses(lift, w_obs[idx], w_u[idx], cfg)
            opt.zero_grad()
            losses["total"].backward()
            opt.step()
            for k, v in losses.items():
                sums[k] = sums.get(k, 0.0) + float(v.detach())
            n_batches += 1
        for k, v in sums.items():
            history.setdefault(f"train_{k}", []).append(v / max(n_batches, 1))
        lift.eval()
        with torch.no_grad():
            for k, v in dkrc_losses(lift, v_obs, v_u, cfg).items():
                history.setdefault(f"val_{k}", []).append(float(v))
        epochs.set_postfix(loss=history["train_total"][-1])
    lift.eval()
    x0, u0, x1 = train.pairs()
    with torch.no_grad():
        z0 = lift(torch.as_tensor(x0)).numpy()
        z1 = lift(torch.as_tensor(x1)).numpy()
        psi = lift.features(torch.as_tensor(x0)).numpy()
    A, B = fit_lifted_model(z0, u0, z1)
    C = x0.T @ np.linalg.pinv(psi.T)
    history["ctrb_rank"] = ctrb_rank(A, B)
    history["z_scale"] = float(np.sqrt((z0**2).sum(1).mean()))
    history["n_train"] = int(x0.shape[0])
    history["n_val"] = int(val.n)
    return DKRCModel(cfg, lift, A, B, C, train, history, time.perf_counter() - start, seed)


def prediction_error(model: DKRCModel, data: Transitions, horizons, coords: int | None = None) -> dict[int, float]:
    """Mean error of the lifted model's open-loop prediction of the state, k steps ahead.

    For every episode and start t, the model is rolled k steps from z(x_t) under
    the recorded inputs and its output ``C_z z + x*`` compared with the observed
    x_{t+k}; the error is the Euclidean norm in the observation's coordinates (for the
    pendulum ``[cos th, sin th, thdot]``; the first ``coords`` of them, if given), as
    :func:`~dkrc_lib.evaluate.metrics.open_loop_errors` does for every model.
    """
    goal = getattr(model, "goal", GOAL_OBS)  # a model without one is the pendulum's
    return open_loop_errors(model.lift_obs, lambda z, u: z @ model.A.T + u @ model.B.T,
                            lambda z: z @ model.C_z.T + goal, data, horizons, coords)


def train_lander_dkrc(cfg, seed: int = 0, games: int = 200, progress: bool = False) -> DKRCModel:
    """:func:`train_dkrc` on the lander: the transitions of ``games`` exploratory games
    (:func:`~dkrc_lib.learn.transitions.lander_transitions`, coded ``"raw"``), its goal, no scaling."""
    data = lander_transitions(games, seed, "raw")
    return train_dkrc(cfg, seed, data, goal=LANDER_GOAL, scale=np.ones(8), progress=progress)
