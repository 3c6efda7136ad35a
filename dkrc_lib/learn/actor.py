"""A trained actor network as a controller: the greedy policy of DDPG (the paper's or SB3's) and of PPO.

``act(obs) = scale * mu(obs)``, with the action scale of the environment (the pendulum: 2 N m
per unit of mu). The configuration it was trained with builds its network
(``cfg.make_actor()``) and names its artifact kind (``cfg.algorithm``: ``"ddpg"`` or ``"ppo"``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import nn

from .. import artifacts
from ..envs import LANDER_ACT, LANDER_OBS, MAX_TORQUE

__all__ = ["ENV_SPECS", "ActorPolicy"]

ENV_SPECS = {"pendulum": (3, 1, MAX_TORQUE), "lander": (LANDER_OBS, LANDER_ACT, 1.0)}
"""Per environment: observation size, action size, and the action's scale (action = scale * mu(x))."""


class ActorPolicy:
    """The trained actor as a controller: ``act(obs) = scale * mu(obs)`` (the pendulum: 2 * mu(obs)).

    ``cfg`` is the configuration it was trained with (a DDPG, SB3 DDPG or SB3 PPO configuration
    of :mod:`dkrc_lib.learn`), which has ``env``, ``algorithm``, ``total_steps`` and ``make_actor()``.
    """

    def __init__(self, actor: nn.Module, cfg, history: dict, train_seconds: float, seed: int):
        self.actor, self.cfg, self.history, self.train_seconds, self.seed = actor.eval(), cfg, history, train_seconds, seed
        self.train_samples = cfg.total_steps
        self.obs_dim, self.act_dim, self.scale = ENV_SPECS[cfg.env]

    def reset(self):
        pass

    @torch.no_grad()
    def act(self, obs) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32)
        if obs.shape != (self.obs_dim,):
            raise ValueError(f"expected an observation of shape ({self.obs_dim},), got {obs.shape}")
        a = self.actor(torch.as_tensor(obs))
        if self.cfg.env == "pendulum":
            return (MAX_TORQUE * a.numpy()).astype(np.float32).reshape(1)
        return np.clip(self.scale * a.numpy(), -1.0, 1.0).astype(np.float32).reshape(self.act_dim)

    def save(self, stem: str | Path) -> Path:
        tensors = {f"actor.{k}": v for k, v in self.actor.state_dict().items()}
        meta = {"kind": self.cfg.algorithm, "config_class": type(self.cfg).__name__, "config": self.cfg.to_dict(),
                "seed": self.seed, "train_seconds": self.train_seconds, "history": self.history}
        return artifacts.save_tensors(stem, tensors, meta)

    @classmethod
    def load(cls, stem: str | Path, cfg, seed: int | None = None) -> "ActorPolicy":
        """Load a saved policy trained with ``cfg`` (and ``seed``, if given); refuse one trained with others.

        Raises
        ------
        ArtifactError
            If the files are missing or corrupt, or were trained with another configuration.
        """
        expect = artifacts.expected_meta(cfg, seed, config_class=type(cfg).__name__)
        tensors, meta = artifacts.load_tensors(stem, cfg.algorithm, expect=expect)
        try:
            actor = cfg.make_actor()
            actor.load_state_dict({k[len("actor."):]: v for k, v in tensors.items()})
        except (KeyError, RuntimeError, ValueError, TypeError) as err:
            raise artifacts.ArtifactError(f"{stem}: the artifact does not fit its config: {err}") from None
        return cls(actor, cfg, meta["history"], meta["train_seconds"], meta["seed"])
