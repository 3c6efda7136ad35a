"""A chapter opened and run in a real Jupyter server (what `make lab` starts): the jupytext contents
manager serves `notebooks/*.md` as notebooks, and the project's kernel executes a chapter's
parameters cell and first code cells through the server's REST and websocket API."""

import asyncio
import json
import os
import signal
import subprocess
import sys
import time
import urllib.request
import uuid
from pathlib import Path

import pytest

from conftest import free_port
from dkrc_lib.book import execute
from dkrc_lib.paths import REPO_ROOT

CHAPTER = "notebooks/01_euler_lagrange.md"
RUN = (1, 2, 4, 6)
"""Cells of the chapter executed: its parameters, its set-up (imports, the line "This page ran
with ..."), Fig. env_intro's rendering and the derived Lagrangian."""


def _get(url: str, method: str = "GET", body: dict | None = None) -> dict:
    data = None if body is None else json.dumps(body).encode()
    request = urllib.request.Request(url, data=data, method=method, headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(request, timeout=30) as response:
        text = response.read()
    return json.loads(text) if text else {}


@pytest.fixture()
def server(tmp_path):
    """A Jupyter server on a free local port, rooted at the repository, with its own token and a
    data folder of its own; stopped (SIGTERM, then SIGKILL) afterwards."""
    port, token = free_port(), uuid.uuid4().hex
    env = {**os.environ, **execute.KERNEL_ENV, "DKRC_DATA_DIR": str(tmp_path / "data"),
           "JUPYTER_RUNTIME_DIR": str(tmp_path / "runtime")}
    args = [sys.executable, "-m", "jupyter", "server", "--no-browser", f"--port={port}", "--ip=127.0.0.1",
            f"--ServerApp.token={token}", f"--ServerApp.root_dir={REPO_ROOT}"]
    if os.geteuid() == 0:
        args.append("--allow-root")
    log = open(tmp_path / "server.log", "w")
    proc = subprocess.Popen(args, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 90
    while True:
        assert proc.poll() is None, (tmp_path / "server.log").read_text()[-3000:]
        try:
            _get(f"{base}/api/status?token={token}")
            break
        except OSError:
            assert time.monotonic() < deadline, "the server did not answer in 90 s"
            time.sleep(0.5)
    try:
        yield base, token
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        log.close()


async def _execute(ws_url: str, sources: list[str]) -> list[list[dict]]:
    """Each source executed in turn on the kernel's channels: the iopub messages it caused."""
    from tornado.websocket import websocket_connect

    ws = await websocket_connect(ws_url)
    session, results = uuid.uuid4().hex, []
    try:
        for code in sources:
            msg_id = uuid.uuid4().hex
            ws.write_message(json.dumps({
                "header": {"msg_id": msg_id, "username": "test", "session": session, "msg_type": "execute_request",
                           "version": "5.3"},
                "parent_header": {}, "metadata": {}, "channel": "shell", "buffers": [],
                "content": {"code": code, "silent": False, "store_history": True, "user_expressions": {},
                            "allow_stdin": False, "stop_on_error": True},
            }))
            outputs = []
            while True:
                raw = await asyncio.wait_for(ws.read_message(), timeout=180)
                assert raw is not None, "the kernel's channels closed"
                msg = json.loads(raw)
                if msg.get("parent_header", {}).get("msg_id") != msg_id or msg.get("channel") != "iopub":
                    continue
                if msg["msg_type"] == "status" and msg["content"]["execution_state"] == "idle":
                    break
                outputs.append(msg)
            results.append(outputs)
    finally:
        ws.close()
    return results


def test_a_chapter_opens_as_a_notebook_and_its_first_cells_run_on_the_projects_kernel(server):
    base, token = server
    model = _get(f"{base}/api/contents/{CHAPTER}?token={token}")
    assert model["type"] == "notebook", model.get("type")  # the .md itself, through jupytext
    cells = model["content"]["cells"]
    assert "parameters" in cells[RUN[0]]["metadata"]["tags"]
    assert "python3" in _get(f"{base}/api/kernelspecs?token={token}")["kernelspecs"]
    kernel = _get(f"{base}/api/kernels?token={token}", "POST", {"name": "python3"})
    try:
        ws_url = f"{base.replace('http', 'ws')}/api/kernels/{kernel['id']}/channels?token={token}"
        which = "import sys, dkrc_lib; print(sys.executable, dkrc_lib.__file__)"
        results = asyncio.run(_execute(ws_url, [cells[i]["source"] for i in RUN] + [which]))
    finally:
        _get(f"{base}/api/kernels/{kernel['id']}?token={token}", "DELETE")
    errors = [m["content"] for outputs in results for m in outputs if m["msg_type"] == "error"]
    assert errors == [], errors
    shown = [json.dumps(m["content"].get("data", {})) for m in results[1] if m["msg_type"] == "display_data"]
    assert any("This page ran with" in s and "profile=paper" in s for s in shown), shown  # the defaults
    images = [m for m in results[2] if m["msg_type"] in ("display_data", "execute_result")
              and "image/png" in m["content"].get("data", {})]
    assert images, "Fig. env_intro was not drawn"
    lagrangian = [json.dumps(m["content"]["data"]) for m in results[3] if m["msg_type"] == "display_data"]
    assert any("mathcal{L}" in s for s in lagrangian), lagrangian
    printed = "".join(m["content"].get("text", "") for m in results[4] if m["msg_type"] == "stream").split()
    assert printed[0] == sys.executable and Path(printed[1]).parent == REPO_ROOT / "dkrc_lib"
