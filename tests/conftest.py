"""Shared fixtures: fixed seeds for every test, a private data folder, a tiny run profile."""

import random

import numpy as np
import pytest


@pytest.fixture(autouse=True)
def _fixed_seeds():
    random.seed(0)
    np.random.seed(0)
    try:
        import torch
    except ImportError:  # pragma: no cover
        pass
    else:
        torch.manual_seed(0)
    yield


@pytest.fixture
def data_dir(tmp_path, monkeypatch):
    """Send generated artifacts and results to a fresh temporary folder."""
    monkeypatch.setenv("DKRC_DATA_DIR", str(tmp_path / "data"))
    return tmp_path / "data"


@pytest.fixture
def tiny_profile(monkeypatch, data_dir):
    """A profile smaller than "quick", registered as "tiny" for this test only (CleanRL-sized budgets).

    Artifacts go to the test's private data folder.
    """
    from dkrc_lib import profiles

    tiny = profiles.get_profile("quick").replace(
        name="tiny", description="unit tests", dkrc_transitions=200, dkrc_epochs=1,
        ddpg_steps=100, sb3_steps=64, n_eval_episodes=1, dp_grid=(21, 11), dp_actions=5,
        dp_policy_actions=9, episode_steps=20,
    )
    monkeypatch.setitem(profiles.PROFILES, "tiny", tiny)
    return tiny
