"""Fixed models and observations for the test that the control stack acts bit for bit as it did
(``tests/test_control_stack.py``); ``python tests/golden_controllers.py`` records the actions.

The models are made without training (networks from a fixed torch seed, matrices from a fixed NumPy
generator), so the golden actions depend only on the controllers' arithmetic, on the pinned numeric paths
(:mod:`dkrc_lib.numerics`).
"""

from __future__ import annotations

import dkrc_lib  # noqa: F401  (first: it pins the numeric paths before NumPy and torch load)

import json
from pathlib import Path

import numpy as np
import torch

from dkrc_lib import envs
from dkrc_lib.learn import bilinear, dkrc
from dkrc_lib.learn.transitions import Transitions

GOLDEN = Path(__file__).with_name("data") / "golden_actions.json"
STEPS = 25


def _dkrc_model(d, m, goal, scale, seed):
    torch.manual_seed(seed)
    cfg = dkrc.DKRCConfig(lift_dim=6, hidden=(16,), decoder_hidden=(16,))
    lift = dkrc.Lift(cfg, goal, scale).double().eval()
    rng = np.random.default_rng(seed)
    n = lift.z_dim
    A = np.eye(n) + 0.05 * rng.standard_normal((n, n))
    B = 2.0 * rng.standard_normal((n, m))
    C = 0.2 * rng.standard_normal((d, cfg.lift_dim))
    train = Transitions(np.zeros((1, 2, d)), np.zeros((1, 1, m)))
    return dkrc.DKRCModel(cfg, lift, A, B, C, train)


def _bilinear_model(d, m, goal, scale, seed):
    torch.manual_seed(seed)
    cfg = bilinear.BilinearConfig(lift_dim=5, hidden=(16,))
    lift = bilinear._Lift(cfg, goal, scale).double()
    rng = np.random.default_rng(seed)
    n = d + cfg.lift_dim
    A = np.eye(n) + 0.03 * rng.standard_normal((n, n))
    B = 0.1 * rng.standard_normal((n, m))
    N = 0.02 * rng.standard_normal((m, n, n))
    return bilinear.BilinearModel(cfg, lift, A, B, N)


def models() -> dict:
    """The four models: the pendulum's DKRC and bilinear model, the lander's raw DKRC and flight model."""
    return {
        "pendulum-dkrc": _dkrc_model(3, 1, envs.GOAL_OBS, [1.0, 1.0, 0.125], 1),
        "pendulum-bilinear": _bilinear_model(3, 1, envs.GOAL_OBS, [1.0, 1.0, 0.125], 2),
        "lander-dkrc": _dkrc_model(8, 2, envs.LANDER_GOAL, np.ones(8), 3),
        "lander-flight": _bilinear_model(7, 2, envs.FLIGHT_GOAL, np.ones(7), 4),
    }


def observations(system: str) -> np.ndarray:
    """STEPS observations: the pendulum's at random angles, some scaled off the circle (the paper's
    noise); the lander's at random, the last few with both legs down (its touchdown rule)."""
    rng = np.random.default_rng(7)
    if system == "pendulum":
        th, thd = rng.uniform(-np.pi, np.pi, STEPS), rng.uniform(-8, 8, STEPS)
        obs = envs.state_to_obs(th, thd)
        obs[::3] *= rng.uniform(0.6, 1.0, (len(obs[::3]), 1))
        return obs.astype(np.float32).astype(float)
    obs = np.concatenate([0.5 * rng.standard_normal((STEPS, 6)), np.zeros((STEPS, 2))], axis=1)
    obs[-4:, 6:] = 1.0
    return obs.astype(np.float32).astype(float)


def play(controller, system: str) -> list[list[float]]:
    controller.reset()
    return [np.asarray(controller.act(o), dtype=np.float32).astype(float).tolist() for o in observations(system)]


def controllers(m: dict) -> dict:
    """The controllers whose actions are recorded, made with the control stack of the day."""
    from dkrc_lib.control import task
    from dkrc_lib.control.policies import BilinearRTI, LiftedMPC, dkrc_mpc

    return {
        "pendulum LiftedMPC": (LiftedMPC(m["pendulum-dkrc"]), "pendulum"),
        "pendulum LiftedMPC raw": (_raw(LiftedMPC(m["pendulum-dkrc"])), "pendulum"),
        "pendulum BilinearRTI rti angle": (BilinearRTI(m["pendulum-bilinear"]), "pendulum"),
        "pendulum BilinearRTI rti obs": (BilinearRTI(m["pendulum-bilinear"], cost="obs"), "pendulum"),
        "pendulum dkrc_mpc": (dkrc_mpc(m["pendulum-bilinear"]), "pendulum"),
        "lander LiftedMPC": (LiftedMPC(m["lander-dkrc"], task=task.LANDER), "lander"),
        "lander BilinearRTI": (BilinearRTI(m["lander-flight"], task=task.LANDER_FLIGHT), "lander"),
    }


def _raw(c):
    c.reading = "raw"
    return c


def record(path: Path = GOLDEN) -> dict:
    m = models()
    out = {name: play(c, system) for name, (c, system) in controllers(m).items()}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1) + "\n")
    return out


if __name__ == "__main__":
    record()
