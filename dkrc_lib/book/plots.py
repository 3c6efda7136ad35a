"""Plots shared by the chapters: trajectories of the pendulum, training curves, and the spread over training seeds."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from ..envs import DT
from ..evaluate import rliable_stats

__all__ = ["angle_0_2pi", "trajectory_panels", "training_curves", "seed_spread", "performance_profiles"]


def angle_0_2pi(theta) -> np.ndarray:
    """Angles mapped to [0, 2 pi), as the paper plots them (the goal stays at 0)."""
    return np.mod(theta, 2 * np.pi)


def trajectory_panels(trajs: dict, title: str = "", axes=None):
    """Three panels for a set of games: thetadot against theta, theta against time, u against time.

    ``trajs`` maps a label to a :class:`~dkrc_lib.evaluate.rollouts.Game`.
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


def seed_spread(per_seed, by: str, panels: list[tuple[str, str, float]], order: list[str] | None = None):
    """A strip plot of a result per training seed: one row per controller, one dot per seed.

    ``per_seed`` is a table with one row per (controller, seed) whose column ``by`` names the
    controller; each panel ``(column, x label, factor)`` plots ``factor * column`` (e.g. 100
    for a share in %). ``order`` fixes the rows (default: first appearance).
    """
    names = list(dict.fromkeys(per_seed[by])) if order is None else list(order)
    missing = [c for c, _, _ in panels if c not in per_seed.columns]
    if missing or by not in per_seed.columns:
        raise KeyError(f"no columns {missing or [by]} in the table; its columns are {list(per_seed.columns)}")
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 0.5 * len(names) + 1.6), sharey=True)
    axes = np.atleast_1d(axes)
    for i, name in enumerate(names):
        rows = per_seed[per_seed[by] == name]
        jitter = np.linspace(-0.15, 0.15, len(rows)) if len(rows) > 1 else np.zeros(len(rows))
        for ax, (column, _, factor) in zip(axes, panels):
            ax.plot(factor * rows[column].to_numpy(dtype=float), i + jitter, "o", c=f"C{i}", alpha=0.8)
    for ax, (_, label, _) in zip(axes, panels):
        ax.set(xlabel=label)
        ax.grid(axis="x", alpha=0.3)
    axes[0].set(yticks=range(len(names)), yticklabels=names, ylim=(len(names) - 0.5, -0.5))
    fig.tight_layout()
    return fig, axes


def performance_profiles(raw, names: list[str], labels: dict | None = None, optimum: float | None = None,
                         reps: int = rliable_stats.REPS):
    """rliable's performance profiles of each controller's training seeds, one panel per score (left:
    the share of seeds whose success rate exceeds each threshold; right: whose mean return does), with
    their 95% bootstrap bands of ``reps`` resamples; the optimum's return, if given, as a dotted line."""
    labels = labels or {}
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    for ax, key in zip(axes, ("successes", "returns")):
        score = rliable_stats.SCORES[key]
        scores = rliable_stats.run_scores(raw, names, key)
        if key == "successes":
            taus = np.linspace(0.0, 1.0, 41)
        else:
            values = np.concatenate([s.ravel() for s in scores.values()])
            lo, hi = values.min(), max(values.max(), optimum if optimum is not None else values.max())
            pad = 0.05 * (hi - lo) + 1e-9
            taus = np.linspace(lo - pad, hi + pad, 81)
        for i, (name, prof) in enumerate(rliable_stats.performance_profiles(scores, taus, reps).items()):
            label = f"{labels.get(name, name)} ({len(scores[name])} seeds)"
            ax.step(prof.index, prof["share"], where="post", c=f"C{i}", label=label)
            ax.fill_between(prof.index, prof["low"], prof["high"], step="post", color=f"C{i}", alpha=0.15)
        if key == "returns" and optimum is not None:
            ax.axvline(optimum, c="k", ls=":", lw=1, label="optimum's mean return")
        ax.set(xlabel=f"threshold tau on a seed's {score}", ylabel=f"share of seeds with {score} > tau",
               ylim=(-0.02, 1.02))
    axes[0].xaxis.set_major_formatter(plt.FuncFormatter(lambda v, _: f"{v:.0%}"))
    axes[1].legend(fontsize=7, loc="lower left")
    axes[1].set_xlabel(f"threshold tau on a seed's {rliable_stats.SCORES['returns']} (a return is minus a cost)")
    fig.tight_layout()
    return fig, axes
