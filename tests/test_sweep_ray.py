"""Sweeps: settings refused before any work, and a Ray cluster giving the serial engine's numbers.

The Ray test runs a tiny sweep by ``--address`` on the real local head of ``conftest.ray_head``.
"""

import json
import os
import subprocess
import sys

import pytest

from conftest import free_port, head_nodes
from dkrc_lib import cli, sweep, trained


def _cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "dkrc_lib", *args], capture_output=True, text=True, env=env,
                          timeout=300)


@pytest.mark.parametrize("args, message", [
    (["nope", "--seeds", "0"], "unknown controller 'nope'"),
    (["dkrc-local-mpc", "--seeds", "0", "--set", "lift_dim=4"], "takes no setting 'lift_dim'"),
    (["dkrc-local-mpc", "--seeds", "0", "--set", "bogus=1"], "unknown setting 'bogus'"),
    (["dkrc-local-mpc", "--seeds", "0", "--set", "transitions=410"], "multiple of the 20-step episodes"),
    (["ddpg", "--seeds", "0", "--set", "steps=0"], "steps must be an integer >= 1"),
    (["ddpg", "--seeds", "0", "--set", "steps=a"], "must be integers"),
    (["ddpg", "--seeds", "-1"], "expected a non-negative integer"),
    (["el-mpc", "--seeds", "0", "--address", "127.0.0.1:1"], "--address needs --engine ray"),
])
def test_sweep_refuses_bad_input_before_any_work(tmp_path, monkeypatch, capsys, args, message):
    """``python -m dkrc_lib sweep ARGS``, run in this process (``tests/test_cli.py`` runs the
    command itself): exit code 2, the reason in one line, nothing written."""
    monkeypatch.setenv("DKRC_DATA_DIR", str(tmp_path))
    try:
        code = cli.main(["sweep", *args, "--profile", "quick"])
    except SystemExit as exc:  # argparse
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert message in err
    assert "Traceback" not in err
    assert not any(tmp_path.iterdir())  # nothing trained, nothing saved


def test_grid_is_every_combination_checked():
    combos = sweep.grid("dkrc-faithful-mpc", {"lift_dim": [4, 8], "horizon": [10, 20, 30]}, "quick")
    assert len(combos) == 6 and combos[0] == {"lift_dim": 4, "horizon": 10}
    assert sweep.grid("el-lqr", {}, "quick") == [{}]
    with pytest.raises(ValueError, match="non-empty list"):
        sweep.grid("el-mpc", {"horizon": []}, "quick")


def test_ray_sweep_equals_serial_sweep(ray_head, tmp_path):
    address, env = ray_head
    nodes = head_nodes(address, env)
    assert len(nodes) == 1

    args = ["sweep", "dkrc-faithful-mpc", "--profile", "quick", "--seeds", "0", "1",
            "--set", "lift_dim=4", "--episodes", "1", "--json"]
    on_ray = _cli(*args, "--engine", "ray", "--address", address,
                  env={**env, "DKRC_DATA_DIR": str(tmp_path / "ray")})
    assert on_ray.returncode == 0, on_ray.stderr
    serial = _cli(*args, env={**env, "DKRC_DATA_DIR": str(tmp_path / "serial")})
    assert serial.returncode == 0, serial.stderr
    ray_rows, serial_rows = json.loads(on_ray.stdout), json.loads(serial.stdout)  # stdout is JSON only

    assert len(ray_rows) == len(serial_rows) == 2
    assert {r["node_id"] for r in ray_rows} == {nodes[0]}
    assert {r["node_id"] for r in serial_rows} == {"local"}
    for a, b in zip(ray_rows, serial_rows):
        assert (a["seed"], a["settings"]) == (b["seed"], b["settings"])
        assert a["mean_return"] == b["mean_return"] and a["success_rate"] == b["success_rate"]
        assert a["train_samples"] == b["train_samples"]
    # the tasks sent their artifacts back: the driver wrote the same model files as the serial run
    made = sorted(p.name for p in (tmp_path / "ray" / "artifacts" / "quick").glob("*.safetensors"))
    expected = sorted(trained.model_stem("dkrc-faithful", "quick", s, {"lift_dim": 4}).name + ".safetensors"
                      for s in (0, 1))
    assert made == expected and len(set(made)) == 2
    for name in made:
        assert (tmp_path / "ray" / "artifacts" / "quick" / name).read_bytes() == \
            (tmp_path / "serial" / "artifacts" / "quick" / name).read_bytes()
    assert list((tmp_path / "ray" / "results" / "quick" / "sweeps").glob("dkrc-faithful-mpc-*.json"))

    # a second sweep on the cluster loads the driver's artifacts instead of retraining
    again = _cli(*args, "--engine", "ray", "--address", address, env={**env, "DKRC_DATA_DIR": str(tmp_path / "ray")})
    assert again.returncode == 0, again.stderr
    assert [r["mean_return"] for r in json.loads(again.stdout)] == [r["mean_return"] for r in ray_rows]


def test_unreachable_cluster_is_a_clear_error(tmp_path):
    res = _cli("sweep", "el-mpc", "--profile", "quick", "--seeds", "0", "--episodes", "1", "--engine", "ray",
               "--address", f"127.0.0.1:{free_port()}",
               env={**os.environ, "DKRC_DATA_DIR": str(tmp_path), "RAY_AUTH_MODE": "disabled"})
    assert res.returncode == 2
    assert "could not reach the Ray cluster" in res.stderr and "Traceback" not in res.stderr
