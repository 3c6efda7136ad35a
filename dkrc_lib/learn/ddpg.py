"""Deep Deterministic Policy Gradient (DDPG), written out as the paper's section 2.2 states it.

Four networks -- actor mu(x), critic Q(x, u) and their target copies mu', Q' --
and a replay buffer R of transitions (x_t, u_t, r_t, x_{t+1}). Each environment
step stores one transition and makes one update on a random mini-batch of N:

* critic, eq. error_loss: ``e_t = r_t + gamma Q'(x_{t+1}, mu'(x_{t+1})) - Q(x_t, u_t)``,
  ``L = (1/N) sum_t e_t^2``;
* actor, eqs. DDPG_grad and policy: ascend
  ``(1/N) sum_t grad_u Q(x, u)|_{u = mu(x_t)} grad_theta mu(x_t)``,
  i.e. minimise ``-(1/N) sum_t Q(x_t, mu(x_t))``;
* targets, eq. target_nn: ``theta' <- tau theta + (1 - tau) theta'``.

The reward is the environment's, minus the cost of eq. reward. Pendulum-v1 never
terminates; its 200-step time limit is a truncation, so the target bootstraps
through it.

The same code trains on the Lunar Lander (chapter 8) with a :class:`LanderDDPGConfig` (the
paper's table again; 8 observations, 2 actions in [-1, 1]); there a game can end (landing,
crash), and the target does not bootstrap through such an end.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F
from torch.optim.adam import adam

from ..config import Config, check_choice, check_int, check_positive, check_seed
from ..envs import make_lander, make_pendulum
from .actor import ENV_SPECS, ActorPolicy
from .nets import mlp, use_fast_cpu

__all__ = ["DDPGConfig", "LanderDDPGConfig", "PAPER_TABLE", "ReplayBuffer", "Actor", "Critic", "OUNoise",
           "train_ddpg"]

@dataclass(frozen=True)
class DDPGConfig(Config):
    """Everything that defines one DDPG run. The defaults are the paper's DDPG table."""

    env: ClassVar[str] = "pendulum"
    """The environment it trains on (:data:`~dkrc_lib.learn.actor.ENV_SPECS`): a property of the class, not a field."""
    algorithm: ClassVar[str] = "ddpg"
    """The artifact kind of its trained policy."""

    total_steps: int = 50_000
    """Environment steps, one update each (the paper's "5e4 training epochs", read as steps)."""
    buffer_size: int = 1_000_000
    """Replay buffer capacity (the paper: 1e6)."""
    batch_size: int = 64
    """Mini-batch size N (the paper: 64)."""
    gamma: float = 0.9
    """Discount factor (the paper: 0.9)."""
    tau: float = 0.001
    """Target update rate (the paper: 0.001)."""
    actor_lr: float = 1e-3
    """Actor learning rate (the paper: 1e-3; the authors' code: 1e-4)."""
    critic_lr: float = 1e-2
    """Critic learning rate (the paper: 1e-2; the authors' code: 1e-3)."""
    hidden: tuple[int, ...] = (400, 300)
    """Hidden widths of actor and critic (not in the paper; the authors' code: 400-300 ReLU)."""
    noise: str = "ou"
    """Exploration noise: "ou" (Ornstein-Uhlenbeck, the authors' code) or "gaussian"."""
    noise_sigma: float = 0.2
    """Noise scale, in units of the action range [-1, 1] (the authors' code: 0.2)."""
    ou_theta: float = 0.15
    """Mean reversion of the OU noise (the authors' code: 0.15)."""
    learning_starts: int = 1_000
    """Steps of uniformly random actions before the first update (not in the paper)."""
    eval_every: int = 5_000
    """Evaluate the greedy policy every so many steps (for the learning curve)."""
    eval_games: int = 5
    """Games of each evaluation (their starts are fixed and are not the book's evaluation games)."""

    def __post_init__(self):
        for name in ("total_steps", "buffer_size", "batch_size", "eval_every", "eval_games"):
            check_int(name, getattr(self, name))
        for width in self.hidden:
            check_int("hidden", width)
        check_int("learning_starts", self.learning_starts, minimum=0)
        if not 0 < check_positive("gamma", self.gamma) < 1 or not check_positive("tau", self.tau) <= 1:
            raise ValueError("gamma must be in (0, 1) and tau in (0, 1]")
        check_positive("actor_lr", self.actor_lr)
        check_positive("critic_lr", self.critic_lr)
        check_positive("noise_sigma", self.noise_sigma, allow_zero=True)
        check_positive("ou_theta", self.ou_theta, allow_zero=True)
        check_choice("noise", self.noise, ("ou", "gaussian"))

    def make_actor(self) -> "Actor":
        """The actor network of this configuration (untrained)."""
        obs_dim, act_dim, _ = ENV_SPECS[self.env]
        return Actor(self.hidden, obs_dim, act_dim)


@dataclass(frozen=True)
class LanderDDPGConfig(DDPGConfig):
    """The paper's DDPG table on the Lunar Lander (chapter 8): the same fields and defaults."""

    env: ClassVar[str] = "lander"


PAPER_TABLE = {"total_steps": "ddpg_epochs", "buffer_size": "ddpg_buffer_size", "batch_size": "ddpg_batch_size",
               "gamma": "ddpg_gamma", "tau": "ddpg_tau", "actor_lr": "ddpg_actor_lr", "critic_lr": "ddpg_critic_lr"}
"""Which :class:`DDPGConfig` field is which value of the paper's table (names in ``data/paper/values.json``)."""


class ReplayBuffer:
    """A ring buffer of transitions (x, u, r, x')."""

    def __init__(self, capacity: int, obs_dim: int = 3, act_dim: int = 1):
        self.capacity, self.size, self._next = capacity, 0, 0
        self.x = np.zeros((capacity, obs_dim), np.float32)
        self.u = np.zeros((capacity, act_dim), np.float32)
        self.r = np.zeros((capacity, 1), np.float32)
        self.x1 = np.zeros((capacity, obs_dim), np.float32)
        self.done = np.zeros((capacity, 1), np.float32)

    def add(self, x, u, r, x1, done: bool = False) -> None:
        i = self._next
        self.x[i], self.u[i], self.r[i], self.x1[i], self.done[i] = x, u, r, x1, float(done)
        self._next = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, n: int, rng: np.random.Generator, with_done: bool = False):
        idx = rng.integers(0, self.size, size=n)
        arrays = (self.x, self.u, self.r, self.x1, self.done) if with_done else (self.x, self.u, self.r, self.x1)
        return tuple(torch.as_tensor(a[idx]) for a in arrays)


class Actor(nn.Module):
    """mu(x): observation -> action in [-1, 1] (tanh); the pendulum's torque is 2 * action."""

    def __init__(self, hidden=(400, 300), obs_dim: int = 3, act_dim: int = 1):
        super().__init__()
        self.net = mlp([obs_dim, *hidden, act_dim], nn.ReLU, nn.Tanh())

    def forward(self, x):
        return self.net(x)


class Critic(nn.Module):
    """Q(x, u): observation and action -> value."""

    def __init__(self, hidden=(400, 300), obs_dim: int = 3, act_dim: int = 1):
        super().__init__()
        self.net = mlp([obs_dim + act_dim, *hidden, 1], nn.ReLU)

    def forward(self, x, u):
        return self.net(torch.cat([x, u], dim=-1))


class OUNoise:
    """Ornstein-Uhlenbeck noise ``n' = n - theta n + sigma N(0, 1)`` (reset at each game)."""

    def __init__(self, sigma: float, theta: float, rng: np.random.Generator):
        self.sigma, self.theta, self.rng, self.state = sigma, theta, rng, 0.0

    def reset(self):
        self.state = 0.0

    def __call__(self) -> float:
        self.state += -self.theta * self.state + self.sigma * self.rng.normal()
        return self.state


def _soft_update(target: list, source: list, tau: float) -> None:
    # eq. target_nn: theta' <- tau theta + (1 - tau) theta' = theta' + tau (theta - theta')
    with torch.no_grad():
        torch._foreach_lerp_(target, source, tau)


def _layers(net: nn.Sequential) -> list:
    """An :func:`~dkrc_lib.learn.nets.mlp`'s layers as ``(weight, bias)`` pairs and activation
    functions, for :func:`_forward`."""
    out = []
    for layer in net:
        if isinstance(layer, nn.Linear):
            out.append((layer.weight, layer.bias))
        elif isinstance(layer, (nn.ReLU, nn.Tanh)):
            out.append(torch.relu if isinstance(layer, nn.ReLU) else torch.tanh)
        else:
            raise TypeError(f"no plain forward for {type(layer).__name__}")
    return out


def _forward(layers: list, x: torch.Tensor) -> torch.Tensor:
    """The network's forward pass on its own tensors: the kernels ``nn.Sequential`` calls, in
    its order (the same numbers), without the cost of a module call per layer."""
    for layer in layers:
        x = F.linear(x, *layer) if isinstance(layer, tuple) else layer(x)
    return x


def _critic(layers: list, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """Q(x, u) by :func:`_forward`, as :meth:`Critic.forward` computes it."""
    return _forward(layers, torch.cat([x, u], dim=-1))


class _Adam:
    """Adam (fused, as ``torch.optim.Adam(fused=True)``) on given gradients, through torch's
    functional :func:`torch.optim.adam.adam`: the same kernels and state as the optimizer class
    without its per-step bookkeeping (hooks, state lookup, profiling): the same numbers
    (``tests/test_ddpg.py``), an update about 15% faster with :func:`_forward`
    (``benchmarks/bench_ddpg.py``)."""

    def __init__(self, params: list, lr: float):
        self.params, self.lr = params, lr
        self.exp_avgs = [torch.zeros_like(p, memory_format=torch.preserve_format) for p in params]
        self.exp_avg_sqs = [torch.zeros_like(p, memory_format=torch.preserve_format) for p in params]
        self.steps = [torch.zeros((), dtype=torch.float32) for _ in params]

    def step(self, grads) -> None:
        with torch.no_grad():
            adam(self.params, list(grads), self.exp_avgs, self.exp_avg_sqs, [], self.steps, fused=True,
                 amsgrad=False, beta1=0.9, beta2=0.999, lr=self.lr, weight_decay=0.0, eps=1e-8,
                 maximize=False)


def _greedy_return(actor: Actor, starts: list[int], cfg=None) -> float:
    from ..evaluate.rollouts import rollout

    cfg = DDPGConfig() if cfg is None else cfg
    policy = ActorPolicy(actor, cfg, {}, 0.0, 0)
    system = "pendulum" if cfg.env == "pendulum" else "lander"
    env = make_pendulum() if system == "pendulum" else make_lander()
    out = float(np.mean([rollout(policy, seed=s, env=env, system=system).ret for s in starts]))
    actor.train()
    return out


def train_ddpg(cfg: DDPGConfig, seed: int = 0, progress: bool = False) -> ActorPolicy:
    """Train DDPG on Pendulum-v1 (on the lander with a :class:`LanderDDPGConfig`); returns the greedy
    policy and its history.

    ``history`` holds ``episode_steps``/``episode_returns`` (the training games,
    noise included) and ``eval_steps``/``eval_returns`` (the greedy policy on fixed
    starts every ``eval_every`` steps).
    """
    from tqdm import tqdm

    from ..evaluate.rollouts import curve_starts

    seed = check_seed(seed)
    use_fast_cpu()
    torch.manual_seed(seed)
    rng = np.random.default_rng([seed, 0xDD96])
    start = time.perf_counter()
    lander = cfg.env == "lander"
    obs_dim, act_dim, scale = ENV_SPECS[cfg.env]
    env = make_lander(seed=seed) if lander else make_pendulum(seed=seed)
    actor, critic = Actor(cfg.hidden, obs_dim, act_dim), Critic(cfg.hidden, obs_dim, act_dim)
    actor_t, critic_t = Actor(cfg.hidden, obs_dim, act_dim), Critic(cfg.hidden, obs_dim, act_dim)
    actor_t.load_state_dict(actor.state_dict())
    critic_t.load_state_dict(critic.state_dict())
    actor_p, critic_p = list(actor.parameters()), list(critic.parameters())
    actor_tp, critic_tp = list(actor_t.parameters()), list(critic_t.parameters())
    mu, q, mu_t, q_t = (_layers(net.net) for net in (actor, critic, actor_t, critic_t))
    opt_a, opt_c = _Adam(actor_p, cfg.actor_lr), _Adam(critic_p, cfg.critic_lr)
    buffer = ReplayBuffer(min(cfg.buffer_size, cfg.total_steps), obs_dim, act_dim)
    noise = OUNoise(cfg.noise_sigma, cfg.ou_theta, rng) if not lander else \
        [OUNoise(cfg.noise_sigma, cfg.ou_theta, rng) for _ in range(act_dim)]
    eval_starts = curve_starts(cfg.eval_games, seed)
    history = {"episode_steps": [], "episode_returns": [], "eval_steps": [], "eval_returns": [], "critic_loss": []}
    obs, _ = env.reset(seed=seed)
    ep_return, losses = 0.0, []
    for step in tqdm(range(1, cfg.total_steps + 1), desc="DDPG steps", disable=not progress, leave=False):
        # act: the actor plus exploration noise (uniform actions before learning starts)
        if step <= cfg.learning_starts:
            a = rng.uniform(-1, 1, size=act_dim)
        else:
            with torch.no_grad():
                a = _forward(mu, torch.as_tensor(obs)).numpy()
            if not lander:
                n = noise() if cfg.noise == "ou" else cfg.noise_sigma * rng.normal()
            else:
                n = np.array([k() for k in noise]) if cfg.noise == "ou" else cfg.noise_sigma * rng.normal(size=act_dim)
            a = np.clip(a + n, -1, 1)
        obs1, r, terminated, truncated, _ = env.step((scale * a).astype(np.float32))
        # Pendulum-v1 never terminates: every target bootstraps; a lander's game can end
        buffer.add(obs, a, r, obs1, terminated)
        ep_return += r
        obs = obs1
        if terminated or truncated:
            history["episode_steps"].append(step)
            history["episode_returns"].append(float(ep_return))
            obs, _ = env.reset()
            for k in (noise if lander else [noise]):
                k.reset()
            ep_return = 0.0
        if step > cfg.learning_starts and buffer.size >= cfg.batch_size:
            if lander:
                x, u, rr, x1, done = buffer.sample(cfg.batch_size, rng, with_done=True)
            else:
                x, u, rr, x1 = buffer.sample(cfg.batch_size, rng)
            # critic: e_t = r_t + gamma Q'(x_{t+1}, mu'(x_{t+1})) - Q(x_t, u_t)   (eq. error_loss)
            with torch.no_grad():
                q1 = _critic(q_t, x1, _forward(mu_t, x1))
                if lander:  # no bootstrap through the end of a game
                    target = rr + cfg.gamma * (1.0 - done) * q1
                else:
                    target = rr + cfg.gamma * q1
            critic_loss = ((target - _critic(q, x, u)) ** 2).mean()
            opt_c.step(torch.autograd.grad(critic_loss, critic_p))
            # actor: ascend Q(x, mu(x)), the deterministic policy gradient   (eqs. DDPG_grad, policy);
            # only the actor's gradients are asked for: the critic's are not computed
            actor_loss = -_critic(q, x, _forward(mu, x)).mean()
            opt_a.step(torch.autograd.grad(actor_loss, actor_p))
            # targets: theta' <- tau theta + (1 - tau) theta'   (eq. target_nn)
            _soft_update(critic_tp, critic_p, cfg.tau)
            _soft_update(actor_tp, actor_p, cfg.tau)
            losses.append(critic_loss.item())
        if step % cfg.eval_every == 0 or step == cfg.total_steps:
            history["eval_steps"].append(step)
            history["eval_returns"].append(_greedy_return(actor, eval_starts, cfg))
            history["critic_loss"].append(float(np.mean(losses)) if losses else float("nan"))
            losses = []
    history["critic_loss"] = [x if np.isfinite(x) else None for x in history["critic_loss"]]
    return ActorPolicy(actor, cfg, history, time.perf_counter() - start, seed)
