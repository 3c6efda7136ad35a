"""A single global lifted model that is bilinear in the input: the model of this book's ``dkrc-mpc``.

The lift keeps the state and adds learned coordinates,

.. math::
    z(x) = \\bigl[\\, S (x - x^*),\\; \\psi(S x) - \\psi(S x^*) \\,\\bigr], \\qquad
    z_{t+1} = A z_t + \\sum_{j=1}^{m} u_{t,j} \\bigl( b_j + N_j z_t \\bigr),

where ``S`` scales the observation (for the pendulum ``[1, 1, 1/8]``) and ``psi`` is a tanh MLP.
The goal lifts to the origin, and the state is read off the first ``d`` coordinates exactly
(``x = S^{-1} z_{:d} + x^*``), so the cost of the MPC needs no learned output map.

Every control-affine system has a bilinear lifted realisation, not necessarily a linear one
(Bruder et al. 2021, arXiv:2010.09961): for the pendulum the torque changes the angular
velocity, whose effect on ``(cos th, sin th)`` depends on the angle. With ``form="linear"``
(all ``N_j = 0``) the model is DKRC's ``z' = A z + B u`` on the same lift (the ablation).

Training keeps DKRC's recipe where it can: ``[A, B, N]`` are the least-squares fit (the
normal equations of eq. absol, with the regressors ``[z, u, u z]``) on *all* training
transitions, recomputed differentiably at every gradient step, and the lift is trained so
that this fitted model predicts well over ``pred_steps`` steps (a multi-step loss, rolled out
in the lifted space from the lift of each window's first observation), keeping the lift that
predicted the held-out episodes best (early stopping). Nothing is refitted at
run time: :class:`~dkrc_lib.control.policies.BilinearRTI` plans with the final ``A, B, N``.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from .. import artifacts
from ..config import Config, check_choice, check_int, check_positive, check_seed
from ..envs import FLIGHT_GOAL, GOAL_OBS, OBS_SCALE
from .nets import mlp, use_fast_cpu
from ..evaluate.metrics import open_loop_errors
from .transitions import STARTS, Transitions, collect_transitions, lander_transitions

__all__ = ["FORMS", "BilinearConfig", "BilinearModel", "fit_bilinear", "train_bilinear", "train_lander_bilinear", "prediction_error",
           "PENDULUM_SCALE"]

FORMS = ("bilinear", "linear")
"""Model forms: bilinear in the input (``A z + sum_j u_j (b_j + N_j z)``), or linear (``A z + B u``)."""
PENDULUM_SCALE = OBS_SCALE
"""The pendulum's observation scale S: theta-dot enters divided by its limit."""


@dataclass(frozen=True)
class BilinearConfig(Config):
    """Everything that defines one bilinear lifted model (the defaults: the book's ``dkrc-mpc``)."""

    lift_dim: int = 16
    """Learned coordinates; z has d + lift_dim dimensions (d = 3 for the pendulum)."""
    hidden: tuple[int, ...] = (64, 64)
    """Hidden widths of the lifting network psi (tanh)."""
    form: str = "bilinear"
    """``"bilinear"`` or ``"linear"`` (:data:`FORMS`)."""
    pred_steps: int = 20
    """Steps of the multi-step prediction loss (at most the episodes' length)."""
    lift_weight: float = 0.1
    """Weight of the learned coordinates' prediction error against the state's (weight 1)."""
    steps: int = 1500
    """Gradient steps (each on all training episodes, one random window per episode)."""
    lr: float = 1e-3
    """Adam learning rate."""
    ridge: float = 1e-6
    """Ridge of the least-squares fit, per sample."""
    n_transitions: int = 2000
    """Transitions collected (the paper's K: 2000)."""
    episode_steps: int = 20
    """Length of the data-collection episodes (random starts, random inputs)."""
    val_fraction: float = 0.2
    """Share of episodes held out for validation."""
    starts: str = "uniform"
    """How the pendulum's data-collection episodes start (:func:`collect_transitions`)."""
    early_stopping: bool = True
    """Keep the lift whose fitted model had the smallest multi-step loss on the validation episodes
    (checked 20 times during training) instead of the last one, and stop after ``patience`` checks
    without improvement."""
    patience: int = 5
    """Validation checks without improvement before training stops (with early stopping)."""
    candidate: int = 0
    """Which of a training seed's candidate models this is (:mod:`dkrc_lib.choice`): every candidate
    learns from the seed's data with its validation split; candidate 0 starts from the seed's own
    initialisation and batch order, another from :func:`init_seed`."""

    def __post_init__(self):
        if not isinstance(self.early_stopping, bool):
            raise TypeError(f"early_stopping must be a bool, got {self.early_stopping!r}")
        for name in ("lift_dim", "pred_steps", "steps", "n_transitions", "episode_steps", "patience"):
            check_int(name, getattr(self, name))
        check_int("candidate", self.candidate, minimum=0)
        for width in self.hidden:
            check_int("hidden", width)
        check_choice("form", self.form, FORMS)
        check_choice("starts", self.starts, STARTS)
        check_positive("lr", self.lr)
        check_positive("ridge", self.ridge, allow_zero=True)
        check_positive("lift_weight", self.lift_weight, allow_zero=True)
        if not 0 < check_positive("val_fraction", self.val_fraction) < 1:
            raise ValueError(f"val_fraction must be in (0, 1), got {self.val_fraction}")
        if self.pred_steps > self.episode_steps:
            raise ValueError(f"pred_steps ({self.pred_steps}) exceeds episode_steps ({self.episode_steps})")
        if self.n_transitions < 2 * self.episode_steps:
            raise ValueError("n_transitions must cover at least two episodes")


def _regressors(z, u, form: str):
    """``[z, u, u_1 z, ..., u_m z]`` (bilinear) or ``[z, u]`` (linear); torch or NumPy, samples first."""
    lib = torch if isinstance(z, torch.Tensor) else np
    if form == "linear":
        return lib.cat([z, u], -1) if lib is torch else np.concatenate([z, u], -1)
    prods = [u[..., j:j + 1] * z for j in range(u.shape[-1])]
    return lib.cat([z, u, *prods], -1) if lib is torch else np.concatenate([z, u, *prods], -1)


def fit_bilinear(z0, u, z1, form: str = "bilinear", ridge: float = 0.0):
    """Least squares ``A, B, N`` for ``z1 = A z0 + B u + sum_j u_j N_j z0`` (``N`` (m, n, n); zeros
    for ``form="linear"``), by the normal equations with a ridge of ``ridge`` per sample.

    Works on torch tensors (differentiably) and on NumPy arrays (float64).
    """
    check_choice("form", form, FORMS)
    is_np = not isinstance(z0, torch.Tensor)
    if is_np:
        z0, u, z1 = (torch.as_tensor(np.asarray(a, dtype=np.float64)) for a in (z0, u, z1))
    n, m = z0.shape[1], u.shape[1]
    W = _regressors(z0, u, form)
    G = W.T @ W + ridge * W.shape[0] * torch.eye(W.shape[1], dtype=W.dtype)
    M = torch.linalg.solve(G, W.T @ z1).T
    A, B = M[:, :n], M[:, n:n + m]
    if form == "bilinear":
        N = M[:, n + m:].reshape(n, m, n).permute(1, 0, 2)
    else:
        N = torch.zeros((m, n, n), dtype=M.dtype)
    if is_np:
        A, B, N = (t.numpy().copy() for t in (A, B, N))
    return A, B, N


def _step(A, B, N, z, u):
    """One step of the bilinear model for batches: z (b, n), u (b, m) (torch or NumPy)."""
    out = z @ A.T + u @ B.T
    for j in range(N.shape[0]):
        out = out + u[:, j:j + 1] * (z @ N[j].T)
    return out


class _Lift(torch.nn.Module):
    def __init__(self, cfg: BilinearConfig, goal, scale):
        super().__init__()
        self.psi = mlp([len(goal), *cfg.hidden, cfg.lift_dim])
        self.register_buffer("goal", torch.as_tensor(np.asarray(goal, dtype=np.float64)))
        self.register_buffer("scale", torch.as_tensor(np.asarray(scale, dtype=np.float64)))

    def forward(self, x):
        return torch.cat([(x - self.goal) * self.scale, self.psi(x * self.scale) - self.psi(self.goal * self.scale)], -1)


@dataclass
class BilinearModel:
    """A trained bilinear lifted model: the lift and ``A`` (n, n), ``B`` (n, m), ``N`` (m, n, n)."""

    cfg: BilinearConfig
    lift: _Lift
    A: np.ndarray
    B: np.ndarray
    N: np.ndarray
    history: dict = field(default_factory=dict)
    train_seconds: float = 0.0
    seed: int = 0

    def __post_init__(self):
        self.lift.eval()
        layers = [mod for mod in self.lift.psi if isinstance(mod, torch.nn.Linear)]
        self._layers = [(mod.weight.detach().numpy().copy(), mod.bias.detach().numpy().copy()) for mod in layers]
        self.goal = self.lift.goal.numpy().copy()
        self.scale = self.lift.scale.numpy().copy()
        self._psi_goal = self._psi(self.goal * self.scale)

    def _psi(self, x):
        for i, (W, b) in enumerate(self._layers):
            x = x @ W.T + b
            if i < len(self._layers) - 1:
                x = np.tanh(x)
        return x

    @property
    def d(self) -> int:
        """Dimension of the observation."""
        return len(self.goal)

    @property
    def n(self) -> int:
        """Dimension of z."""
        return self.A.shape[0]

    @property
    def m(self) -> int:
        """Number of inputs."""
        return self.B.shape[1]

    @property
    def C_z(self) -> np.ndarray:
        """Output map: ``x - x* = C_z z`` exactly (``[S^-1, 0]``)."""
        return np.hstack([np.diag(1.0 / self.scale), np.zeros((self.d, self.n - self.d))])

    @property
    def n_samples(self) -> int:
        """Environment transitions used (training and validation episodes)."""
        return int(self.history.get("n_train", 0) + self.history.get("n_val", 0))

    def lift_obs(self, obs) -> np.ndarray:
        """z(x) for observation(s) x, in NumPy (float64; the same numbers as the torch lift)."""
        x = np.asarray(obs, dtype=np.float64)
        if x.shape[-1] != self.d:
            raise ValueError(f"expected observations of length {self.d}, got shape {x.shape}")
        return np.concatenate([(x - self.goal) * self.scale, self._psi(x * self.scale) - self._psi_goal], -1)

    def state_of(self, z) -> np.ndarray:
        """The observation that z encodes: ``S^-1 z_{:d} + x*``."""
        return np.asarray(z)[..., :self.d] / self.scale + self.goal

    def step(self, z, u) -> np.ndarray:
        """``A z + B u + sum_j u_j N_j z`` for one z (n,) and u (m,)."""
        u = np.asarray(u, dtype=float).reshape(self.m)
        return self.A @ z + self.B @ u + np.einsum("j,jik,k->i", u, self.N, z)

    def rollout(self, z0, us) -> np.ndarray:
        """Lifted states from z0 under inputs ``us`` (k, m): (k+1, n)."""
        zs = [np.asarray(z0, dtype=float)]
        for u in np.asarray(us, dtype=float).reshape(-1, self.m):
            zs.append(self.step(zs[-1], u))
        return np.array(zs)

    def linearise(self, z_bar, u_bar) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The affine models ``z' = A_k z + B_k u + c_k`` of the bilinear model around ``(z_bar_k, u_bar_k)``.

        ``A_k = A + sum_j u_kj N_j``, ``B_k[:, j] = b_j + N_j z_k``, ``c_k = -sum_j u_kj N_j z_k``;
        exact at the linearisation point, and exact everywhere for the linear form.
        """
        Nz = np.einsum("jik,hk->hij", self.N, z_bar)  # (h, n, m): column j is N_j z_k
        As = self.A[None] + np.einsum("hj,jik->hik", u_bar, self.N)
        Bs = self.B[None] + Nz
        cs = -np.einsum("hij,hj->hi", Nz, u_bar)
        return As, Bs, cs

    def linearise_along(self, z0, u_bar) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Roll the model out from ``z0`` under ``u_bar`` (H, m) and linearise it along that rollout:
        ``(z_bar (H, n), As, Bs, cs)``, as :meth:`rollout` and :meth:`linearise` would give, faster
        (the rollout uses ``z_{k+1} = A_k z_k + B u_k``, which the bilinear step is)."""
        u_bar = np.asarray(u_bar, dtype=float)
        H = len(u_bar)
        As = self.A[None] + np.einsum("hj,jik->hik", u_bar, self.N)
        Bu = u_bar @ self.B.T
        z_bar = np.empty((H, self.n))
        z_bar[0] = z0
        for k in range(H - 1):
            np.matmul(As[k], z_bar[k], out=z_bar[k + 1])
            z_bar[k + 1] += Bu[k]
        Nz = np.einsum("jik,hk->hij", self.N, z_bar)
        return z_bar, As, self.B[None] + Nz, -np.einsum("hij,hj->hi", Nz, u_bar)

    # -- artifacts ---------------------------------------------------------------
    def save(self, stem: str | Path) -> Path:
        """Write the model as ``stem.safetensors`` + ``stem.json`` (atomically)."""
        tensors = {f"lift.{k}": v for k, v in self.lift.state_dict().items()}
        tensors.update({k: torch.as_tensor(getattr(self, k)) for k in ("A", "B", "N")})
        meta = {"kind": "bilinear", "config": self.cfg.to_dict(), "seed": self.seed,
                "train_seconds": self.train_seconds, "history": self.history}
        return artifacts.save_tensors(stem, tensors, meta)

    @classmethod
    def load(cls, stem: str | Path, cfg: BilinearConfig | None = None, seed: int | None = None) -> "BilinearModel":
        """Load a saved model; with ``cfg``/``seed`` given, refuse one trained with others."""
        tensors, meta = artifacts.load_tensors(stem, "bilinear", expect=artifacts.expected_meta(cfg, seed))
        try:
            cfg = BilinearConfig.from_dict(meta["config"])
            lift = _Lift(cfg, tensors["lift.goal"].numpy(), tensors["lift.scale"].numpy()).double()
            lift.load_state_dict({k[len("lift."):]: v for k, v in tensors.items() if k.startswith("lift.")})
            A, B, N = (tensors[k].numpy() for k in ("A", "B", "N"))
        except (KeyError, RuntimeError, ValueError, TypeError) as err:
            raise artifacts.ArtifactError(f"{stem}: the artifact does not fit its config: {err}") from None
        n, m = A.shape[0], B.shape[1]
        if A.shape != (n, n) or n != len(lift.goal) + cfg.lift_dim or B.shape != (n, m) or N.shape != (m, n, n):
            raise artifacts.ArtifactError(f"{stem}: matrix shapes {A.shape}, {B.shape}, {N.shape} do not fit the lift")
        return cls(cfg, lift, A, B, N, meta["history"], meta["train_seconds"], meta["seed"])


def _lifted(lift, obs):
    """The lift of every observation of the episodes ``obs`` (E, T+1, d): (E, T+1, n)."""
    return lift(obs.reshape(-1, obs.shape[-1])).reshape(obs.shape[0], obs.shape[1], -1)


def _fit_lifted(z, u, cfg):
    """:func:`fit_bilinear` on every transition of the lifted episodes ``z`` (E, T+1, n), ``u`` (E, T, m)."""
    n = z.shape[-1]
    return fit_bilinear(z[:, :-1].reshape(-1, n), u.reshape(-1, u.shape[-1]), z[:, 1:].reshape(-1, n),
                        cfg.form, cfg.ridge)


def _multi_step_loss(z, data_u, M_fit, steps, cfg, starts, d):
    """Mean over windows and steps of the weighted squared prediction error in the lifted space:
    ``z`` (E, T+1, n) the lifted episodes, each window rolled ``steps`` steps from ``starts``;
    the first ``d`` coordinates (the state) weigh 1, the learned ones ``cfg.lift_weight``."""
    E = z.shape[0]
    rows = torch.arange(E)
    A, B, N = M_fit
    window = starts[:, None] + torch.arange(steps + 1)  # (E, steps + 1): each window's time steps
    z_win, u_win = z[rows[:, None], window], data_u[rows[:, None], window[:, :-1]]
    predicted = [z_win[:, 0]]
    for k in range(steps):
        predicted.append(_step(A, B, N, predicted[-1], u_win[:, k]))
    err = (torch.stack(predicted[1:], 1) - z_win[:, 1:]) ** 2  # (E, steps, n)
    return err[..., :d].sum(-1).mean() + cfg.lift_weight * err[..., d:].sum(-1).mean()


def init_seed(seed: int, candidate: int) -> int:
    """The seed of a candidate model's initialisation and batch order: the training seed itself
    for candidate 0, else one drawn from (seed, candidate)."""
    if candidate == 0:
        return seed
    return int(np.random.SeedSequence([seed, candidate]).generate_state(1)[0] % 2**31)


def train_bilinear(cfg: BilinearConfig, seed: int = 0, data: Transitions | None = None, goal=GOAL_OBS,
                   scale=PENDULUM_SCALE, progress: bool = False) -> BilinearModel:
    """Collect the pendulum's data (unless given), train the lift and fit the final ``A, B, N``.

    ``goal`` and ``scale`` describe the observation (the pendulum's by default); with ``data``
    of another system (obs (E, T+1, d), u (E, T, m)) the same code learns its model.
    """
    from tqdm import tqdm

    seed = check_seed(seed)
    use_fast_cpu()
    init = init_seed(seed, cfg.candidate)
    torch.manual_seed(init)
    start = time.perf_counter()
    if data is None:
        data = collect_transitions(cfg.n_transitions, cfg.episode_steps, seed, cfg.starts)
    goal, scale = np.asarray(goal, dtype=float), np.asarray(scale, dtype=float)
    if data.obs.shape[2] != len(goal) or scale.shape != goal.shape:
        raise ValueError(f"goal {goal.shape} and scale {scale.shape} must fit the observations {data.obs.shape[2]}")
    T = data.u.shape[1]
    if cfg.pred_steps > T:
        raise ValueError(f"pred_steps ({cfg.pred_steps}) exceeds the episodes' length ({T})")
    train, val = data.split(cfg.val_fraction, seed)
    lift = _Lift(cfg, goal, scale).double()
    opt = torch.optim.Adam(lift.psi.parameters(), lr=cfg.lr)
    obs, u = torch.as_tensor(train.obs), torch.as_tensor(train.u)
    v_obs, v_u = torch.as_tensor(val.obs), torch.as_tensor(val.u)
    E, d = obs.shape[0], len(goal)
    gen = torch.Generator().manual_seed(init)

    history: dict = {"train_loss": [], "val_loss": [], "val_step": []}
    every = max(cfg.steps // 20, 1)
    best = (float("inf"), -1, None)
    bar = tqdm(range(cfg.steps), desc="bilinear lift", disable=not progress, leave=False)
    for it in bar:
        z = _lifted(lift, obs)  # once: the fit and the loss share it (and its gradient)
        M_fit = _fit_lifted(z, u, cfg)
        starts = torch.randint(0, T - cfg.pred_steps + 1, (E,), generator=gen)
        loss = _multi_step_loss(z, u, M_fit, cfg.pred_steps, cfg, starts, d)
        if it % every == 0 or it == cfg.steps - 1:
            # this lift and the model fitted with it, on the held-out episodes (before the step)
            with torch.no_grad():
                v_starts = torch.zeros(v_obs.shape[0], dtype=torch.long)
                v_loss = float(_multi_step_loss(_lifted(lift, v_obs), v_u, M_fit, cfg.pred_steps, cfg, v_starts, d))
            history["train_loss"].append(float(loss.detach()))
            history["val_loss"].append(v_loss)
            history["val_step"].append(it)
            bar.set_postfix(loss=float(loss.detach()), val=v_loss)
            if cfg.early_stopping and v_loss < best[0]:
                best = (v_loss, it, copy.deepcopy(lift.psi.state_dict()))
            elif cfg.early_stopping and len(history["val_step"]) - 1 - history["val_step"].index(best[1]) >= cfg.patience:
                break
        opt.zero_grad()
        loss.backward()
        opt.step()
    if cfg.early_stopping:
        lift.psi.load_state_dict(best[2])
        history["kept_step"] = best[1]
        history["last_step"] = history["val_step"][-1]
    lift.eval()
    with torch.no_grad():
        A, B, N = (t.numpy().copy() for t in _fit_lifted(_lifted(lift, obs), u, cfg))
    history["n_train"] = int(train.n)
    history["n_val"] = int(val.n)
    return BilinearModel(cfg, lift, A, B, N, history, time.perf_counter() - start, seed)


def prediction_error(model: BilinearModel, data: Transitions, horizons, coords: int | None = None) -> dict[int, float]:
    """Mean error of the model's open-loop prediction of the observation, k steps ahead.

    For every episode and start t, the model is rolled k steps in the lifted space from
    z(x_t) under the recorded inputs (never re-lifted) and the observation it encodes
    compared with x_{t+k} (Euclidean norm, over the first ``coords`` coordinates if given); the
    protocol of :func:`~dkrc_lib.evaluate.metrics.open_loop_errors`.
    """
    return open_loop_errors(model.lift_obs, lambda z, u: _step(model.A, model.B, model.N, z, u), model.state_of,
                            data, horizons, coords)


def train_lander_bilinear(cfg, seed: int = 0, games: int = 200, progress: bool = False) -> BilinearModel:
    """:func:`train_bilinear` on the lander: the transitions of ``games`` exploratory games
    (:func:`~dkrc_lib.learn.transitions.lander_transitions`, coded ``"flight"``), its goal, no scaling."""
    data = lander_transitions(games, seed, "flight")
    return train_bilinear(cfg, seed, data, goal=FLIGHT_GOAL, scale=np.ones(7), progress=progress)
