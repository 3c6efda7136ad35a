"""Plots shared by the chapters: trajectories of the pendulum and training curves."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from ..envs import DT

__all__ = ["angle_0_2pi", "trajectory_panels", "training_curves"]


def angle_0_2pi(theta) -> np.ndarray:
    """Angles mapped to [0, 2 pi), as the paper plots them (the goal stays at 0)."""
    return np.mod(theta, 2 * np.pi)


def trajectory_panels(trajs: dict, title: str = "", axes=None):
    """Three panels for a set of games: thetadot against theta, theta against time, u against time.

    ``trajs`` maps a label to a :class:`~dkrc_lib.rollouts.Trajectory`.
    """
    if axes is None:
        fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    else:
        fig = axes[0].figure
    for label, tr in trajs.items():
        t = np.arange(tr.theta.size) * DT
        th = angle_0_2pi(tr.theta)
        axes[0].plot(th, tr.thetadot, ".", ms=2, label=label)
        axes[1].plot(t, th, lw=1.2, label=label)
        axes[2].plot(t, tr.u, lw=1.0, label=label)
    axes[0].set(xlabel=r"$\theta$ (rad, mapped to $[0, 2\pi)$)", ylabel=r"$\dot\theta$ (rad/s)", xlim=(0, 2 * np.pi))
    axes[1].set(xlabel="time (s)", ylabel=r"$\theta$ (rad, $[0, 2\pi)$)", ylim=(0, 2 * np.pi))
    axes[2].set(xlabel="time (s)", ylabel="torque u (N m)", ylim=(-2.2, 2.2))
    if title:
        axes[1].set_title(title)
    axes[2].legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return fig, axes


def training_curves(histories: dict, keys: list[tuple[str, str]], log: set[str] = frozenset()):
    """One panel per (key, label): train (solid) and validation (dashed) curves of each model."""
    fig, axes = plt.subplots(1, len(keys), figsize=(3.3 * len(keys), 3.1))
    for ax, (key, label) in zip(np.atleast_1d(axes), keys):
        for i, (name, h) in enumerate(histories.items()):
            if f"train_{key}" in h:
                ax.plot(np.arange(1, len(h[f"train_{key}"]) + 1), h[f"train_{key}"], c=f"C{i}", label=f"{name} (train)")
            if f"val_{key}" in h:
                ax.plot(np.arange(1, len(h[f"val_{key}"]) + 1), h[f"val_{key}"], c=f"C{i}", ls="--", label=f"{name} (validation)")
        ax.set(xlabel="epoch", title=label)
        if key in log:
            ax.set_yscale("log")
    np.atleast_1d(axes)[0].legend(fontsize=7)
    fig.tight_layout()
    return fig, axes
