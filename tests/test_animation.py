"""Animations of games for the book (dkrc_lib.book.animation)."""

import re

import numpy as np
import pytest

from dkrc_lib.book import animation


def _games(n_steps=40):
    theta = np.linspace(np.pi, 0.0, n_steps)
    return {"DKRC-local": theta, "DDPG": 0.9 * theta, "optimum": 1.1 * theta}


def test_the_player_holds_every_frame_and_loads_nothing_from_the_network():
    page = animation.animate_games(_games(), 0.05, title="a swing-up", max_frames=20, dpi=30)
    assert page.count("data:image/png;base64,") == 20  # 40 steps, every second one drawn
    assert "font-awesome" not in page and "https://" not in page and 'class="fa ' not in page
    img = re.search(r"<img [^>]*>", page).group(0)
    assert 'alt="a swing-up: animation of DKRC-local, DDPG, optimum"' in img
    assert len(page.encode()) < animation.MAX_BYTES


def test_short_games_are_drawn_step_by_step_and_laid_out_in_rows():
    page = animation.animate_games({f"game {i}": np.zeros(5) for i in range(4)}, 0.1, ncols=2, dpi=30,
                                   alt="four games")
    assert page.count("data:image/png;base64,") == 5
    assert 'alt="four games"' in page


@pytest.mark.parametrize("games, dt, match", [
    ({}, 0.05, "non-empty dict"),
    ([np.zeros(3)], 0.05, "non-empty dict"),
    ({"a": np.zeros(10), "b": np.zeros(9)}, 0.05, "same number of steps"),
    ({"a": np.zeros((2, 5))}, 0.05, "1-D array"),
    ({"a": np.zeros(1)}, 0.05, "at least 2 steps"),
    ({"a": np.array([0.0, np.nan, 1.0])}, 0.05, "not all finite"),
    ({"a": np.zeros(5)}, 0.0, "dt must be a positive"),
    ({"a": np.zeros(5)}, "0.05", "dt must be a positive"),
])
def test_bad_games_are_refused_before_anything_is_drawn(games, dt, match):
    with pytest.raises(ValueError, match=match):
        animation.animate_games(games, dt)


def test_bad_layouts_and_oversized_animations_are_refused(monkeypatch):
    with pytest.raises(ValueError, match="ncols must be a positive integer"):
        animation.animate_games(_games(), 0.05, ncols=0)
    with pytest.raises(ValueError, match="max_frames must be an integer >= 2"):
        animation.animate_games(_games(), 0.05, max_frames=1)
    monkeypatch.setattr(animation, "MAX_BYTES", 10_000)
    with pytest.raises(ValueError, match="MB, more than .* lower max_frames"):
        animation.animate_games(_games(), 0.05, max_frames=10, dpi=30)


def test_rendered_frames_play_side_by_side_and_a_short_game_holds_its_last_frame():
    long = [np.full((20, 30, 3), i, np.uint8) for i in range(12)]
    short = [np.zeros((20, 30, 3), np.uint8)] * 3
    page = animation.animate_frames({"long": long, "short": short}, 0.02, "landing", max_frames=6)
    assert page.count("data:image/png") == 6  # every 2nd of 12 steps
    assert "font-awesome" not in page and 'alt="landing: animation of long, short"' in page
    with pytest.raises(ValueError, match="has no frames"):
        animation.animate_frames({"a": []}, 0.02)
    with pytest.raises(ValueError, match="same shape"):
        animation.animate_frames({"a": long, "b": [np.zeros((10, 30, 3), np.uint8)]}, 0.02)
    with pytest.raises(ValueError, match="dt must be a positive"):
        animation.animate_frames({"a": long}, 0.0)
