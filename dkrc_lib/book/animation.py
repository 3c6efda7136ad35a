"""Animations of games for the book: pendulums side by side, playing offline in the static HTML.

:func:`animate_frames` plays rendered frames instead (the Lunar Lander's ``rgb_array``
renders), games side by side on one clock.

:func:`animate_games` draws one pendulum per game (a rod from the pivot, ``theta = 0``
upright, ``theta`` counted counter-clockwise), all on the same clock, and returns
matplotlib's JavaScript animation (``FuncAnimation.to_jshtml``) as an HTML string to
show with ``IPython.display.HTML``. Every frame is embedded in the page; the player's
only remote asset (a Font Awesome style sheet for its buttons) is removed and its
icons replaced by plain characters, so the page loads nothing from the network.
"""

from __future__ import annotations

import html as _html
import re
from typing import Mapping

import numpy as np

from ..envs import angle_normalize
from ..evaluate.metrics import SUCCESS_ANGLE

__all__ = ["animate_games", "animate_frames", "MAX_BYTES"]

MAX_BYTES = 3_000_000
"""Largest animation the book embeds (bytes of HTML)."""

_ICONS = {  # Font Awesome 4 icons of matplotlib's player -> characters every font has
    "fa-minus": "&minus;", "fa-plus": "+", "fa-fast-backward": "&#x23EE;", "fa-step-backward": "&#x23F4;&#x23F4;",
    "fa-play fa-flip-horizontal": "&#x25C0;", "fa-pause": "&#x23F8;", "fa-play": "&#x25B6;",
    "fa-step-forward": "&#x23F5;&#x23F5;", "fa-fast-forward": "&#x23ED;",
}


def _check(trajectories: Mapping, dt: float, ncols: int | None) -> tuple[list[str], np.ndarray]:
    if not isinstance(trajectories, Mapping) or not trajectories:
        raise ValueError("trajectories must be a non-empty dict {label: angles over time}")
    labels, series = [], []
    for label, theta in trajectories.items():
        arr = np.asarray(theta, dtype=float)
        if arr.ndim != 1 or arr.size < 2:
            raise ValueError(f"the angles of {label!r} must be a 1-D array of at least 2 steps, "
                             f"got shape {arr.shape}")
        if not np.isfinite(arr).all():
            raise ValueError(f"the angles of {label!r} are not all finite")
        labels.append(str(label))
        series.append(arr)
    lengths = {label: s.size for label, s in zip(labels, series)}
    if len(set(lengths.values())) != 1:
        raise ValueError(f"every game must have the same number of steps, got {lengths}")
    if not (isinstance(dt, (int, float)) and np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
    if ncols is not None and (not isinstance(ncols, int) or ncols < 1):
        raise ValueError(f"ncols must be a positive integer or None, got {ncols!r}")
    return labels, np.vstack(series)


def animate_games(
    trajectories: Mapping[str, np.ndarray],
    dt: float,
    title: str = "",
    *,
    ncols: int | None = None,
    max_frames: int = 100,
    fps: float | None = None,
    panel_inches: float = 1.9,
    dpi: int = 60,
    alt: str | None = None,
    upright: float = SUCCESS_ANGLE,
) -> str:
    """One pendulum per game, side by side, with a clock; returns the HTML of the player.

    Parameters
    ----------
    trajectories
        ``{label: theta}``: the angle (rad, 0 upright) before each step of each game; every
        game must have the same number of steps.
    dt
        Seconds per step.
    title
        Shown above the pendulums, beside the clock.
    ncols
        Pendulums per row (default: all in one row).
    max_frames
        At most this many frames; every k-th step is drawn, k as small as allows it.
    fps
        Frames per second of the player (default: real time).
    panel_inches, dpi
        Size of one pendulum's panel, and the resolution: together they set the file size.
    alt
        Text alternative of the player's image (default: the title and the labels).
    upright
        A rod within this angle (rad) of the top is drawn green.

    Raises
    ------
    ValueError
        For an empty dict, games of different lengths, angles that are not finite,
        a non-positive ``dt``, or a bad ``ncols`` or ``max_frames``.
    """
    import matplotlib

    labels, theta = _check(trajectories, dt, ncols)
    if not isinstance(max_frames, int) or max_frames < 2:
        raise ValueError(f"max_frames must be an integer >= 2, got {max_frames!r}")
    import matplotlib.pyplot as plt

    n_games, n_steps = theta.shape
    stride = int(np.ceil(n_steps / max_frames))
    frames = np.arange(0, n_steps, stride)
    fps = 1.0 / (dt * stride) if fps is None else fps
    cols = n_games if ncols is None else min(ncols, n_games)
    rows = int(np.ceil(n_games / cols))
    with matplotlib.rc_context({"animation.frame_format": "png", "animation.embed_limit": 50.0}):
        height = panel_inches * rows + 0.3  # room for the clock
        fig, axes = plt.subplots(rows, cols, figsize=(panel_inches * cols, height), dpi=dpi, squeeze=False)
        rods, bobs = [], []
        for ax, label in zip(axes.flat, labels):
            ax.set(xlim=(-1.25, 1.25), ylim=(-1.25, 1.25), aspect="equal", xticks=[], yticks=[])
            ax.add_patch(plt.Circle((0, 0), 1.0, fill=False, color="0.85", lw=0.8))
            ax.plot([0, 0], [1.0, 1.18], c="0.6", lw=0.8)  # the goal, at the top
            ax.set_title(label, fontsize=8)
            (rod,) = ax.plot([], [], c="C0", lw=3, solid_capstyle="round")
            (bob,) = ax.plot([0], [0], "o", c="k", ms=3)
            rods.append(rod)
            bobs.append(bob)
        for ax in list(axes.flat)[n_games:]:
            ax.set_axis_off()
        clock = fig.suptitle("", fontsize=9)
        fig.tight_layout(pad=0.3, rect=(0, 0, 1, 1 - 0.3 / height))

        def draw(i):
            th = theta[:, i]
            near = np.abs(angle_normalize(th)) <= upright
            for rod, t, ok in zip(rods, th, near):
                rod.set_data([0, -np.sin(t)], [0, np.cos(t)])
                rod.set_color("C2" if ok else "C0")
            clock.set_text(f"{title + '   ' if title else ''}t = {i * dt:5.2f} s")
            return [*rods, clock]

        page = _play(fig, draw, frames, fps)
    text = alt if alt is not None else (f"{title}: " if title else "") + "animation of " + ", ".join(labels)
    return _offline(page, text)


def _play(fig, draw, frames, fps: float) -> str:
    """matplotlib's JavaScript player of ``draw`` over ``frames`` (the figure is closed after)."""
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    anim = FuncAnimation(fig, draw, frames=frames, interval=1000.0 / fps, blit=False)
    try:
        return anim.to_jshtml(fps=fps, default_mode="once")
    finally:
        plt.close(fig)


def _offline(page: str, text: str) -> str:
    """The player without its remote style sheet, with plain-character icons and an alt text;
    refused when larger than :data:`MAX_BYTES`."""
    page = re.sub(r'<link rel="stylesheet"[^>]*font-awesome[^>]*>', "", page)
    for icon, char in _ICONS.items():
        page = page.replace(f'<i class="fa {icon}"></i>', f'<span aria-hidden="true">{char}</span>')
    page = re.sub(r'<img id="(_anim_img[0-9a-f]+)">', lambda m: f'<img id="{m.group(1)}" alt="{_html.escape(text)}">',
                  page)
    if len(page.encode()) > MAX_BYTES:
        raise ValueError(f"the animation is {len(page.encode()) / 1e6:.1f} MB, more than {MAX_BYTES / 1e6:.0f} MB: "
                         "lower max_frames, dpi or panel_inches")
    return page


def animate_frames(
    games: Mapping[str, "list[np.ndarray]"],
    dt: float,
    title: str = "",
    *,
    max_frames: int = 100,
    panel_inches: float = 3.0,
    dpi: int = 60,
    alt: str | None = None,
) -> str:
    """Rendered frames of games side by side on one clock; returns the HTML of the player.

    ``games`` is ``{label: frames}``, each frame an image (h, w, 3) of the same size; a game
    that ends sooner shows its last frame until the longest ends. Every k-th step is drawn,
    k as small as keeps at most ``max_frames`` frames.

    Raises
    ------
    ValueError
        For no games, a game without frames, frames of different shapes, a non-positive
        ``dt``, a bad ``max_frames``, or an animation larger than :data:`MAX_BYTES`.
    """
    import matplotlib

    if not isinstance(games, Mapping) or not games:
        raise ValueError("games must be a non-empty dict {label: frames}")
    if not (isinstance(dt, (int, float)) and np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
    if not isinstance(max_frames, int) or max_frames < 2:
        raise ValueError(f"max_frames must be an integer >= 2, got {max_frames!r}")
    labels, stacks = list(games), []
    for label in labels:
        frames = [np.asarray(f) for f in games[label]]
        if not frames:
            raise ValueError(f"the game {label!r} has no frames")
        if any(f.ndim != 3 or f.shape != frames[0].shape for f in frames):
            raise ValueError(f"the frames of {label!r} must be images of one shape (h, w, 3)")
        stacks.append(frames)
    if len({s[0].shape for s in stacks}) != 1:
        raise ValueError("every game's frames must have the same shape")
    import matplotlib.pyplot as plt

    n_steps = max(len(s) for s in stacks)
    stride = int(np.ceil(n_steps / max_frames))
    steps = np.arange(0, n_steps, stride)
    h, w = stacks[0][0].shape[:2]
    with matplotlib.rc_context({"animation.frame_format": "png", "animation.embed_limit": 50.0}):
        fig, axes = plt.subplots(1, len(labels), figsize=(panel_inches * len(labels), panel_inches * h / w + 0.4),
                                 dpi=dpi, squeeze=False)
        images = []
        for ax, label, frames in zip(axes.flat, labels, stacks):
            images.append(ax.imshow(frames[0]))
            ax.set_axis_off()
            ax.set_title(label, fontsize=8)
        clock = fig.suptitle("", fontsize=9)
        fig.tight_layout(pad=0.3)

        def draw(i):
            for image, frames in zip(images, stacks):
                image.set_data(frames[min(i, len(frames) - 1)])
            clock.set_text(f"{title + '   ' if title else ''}t = {i * dt:5.2f} s")
            return [*images, clock]

        page = _play(fig, draw, steps, 1.0 / (dt * stride))
    text = alt if alt is not None else (f"{title}: " if title else "") + "animation of " + ", ".join(labels)
    return _offline(page, text)
