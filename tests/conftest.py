"""Shared fixtures: fixed seeds for every test, and a private data folder."""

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
