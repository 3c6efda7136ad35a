"""Shared fixtures: fixed seeds for every test, a private data folder, a tiny run profile, a Ray head."""

import os
import random
import secrets
import socket
import subprocess
import sys
from pathlib import Path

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


RAY = Path(sys.executable).with_name("ray")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="session")
def ray_head(tmp_path_factory):
    """A local Ray head (``ray start --head``) on a free port with an authentication token of its own,
    for the whole session (its start costs seconds); stopped afterwards, also when a test fails.
    Yields its address and the environment that reaches it."""
    token = tmp_path_factory.mktemp("ray") / "ray_token"
    token.write_text(secrets.token_hex(32))
    env = {**os.environ, "RAY_AUTH_TOKEN_PATH": str(token)}
    port = free_port()
    start = subprocess.run([str(RAY), "start", "--head", f"--port={port}", "--num-cpus=2",
                            "--include-dashboard=false", "--disable-usage-stats"],
                           capture_output=True, text=True, env=env, timeout=300)
    try:
        assert start.returncode == 0, start.stdout + start.stderr
        yield f"127.0.0.1:{port}", env
    finally:
        subprocess.run([str(RAY), "stop", "--force"], capture_output=True, env=env, timeout=300)


def head_nodes(address: str, env: dict) -> list[str]:
    """The ids of the live nodes of the Ray cluster at ``address``."""
    nodes = subprocess.run(
        [sys.executable, "-c", f"import ray; ray.init(address={address!r}, log_to_driver=False); "
                               "print(' '.join(n['NodeID'] for n in ray.nodes() if n['Alive']))"],
        capture_output=True, text=True, env=env, timeout=300)
    assert nodes.returncode == 0, nodes.stderr
    return nodes.stdout.split()
