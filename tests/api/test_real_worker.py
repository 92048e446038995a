"""`fillsim serve --role both` with the real simulation worker (Warp on the CPU): the whole
path a lab uses, from login to scores, with no fake in between."""

from __future__ import annotations

import importlib.util
import os
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import pytest
from fillsim.schemas import wire
from websockets.sync.client import connect

from fillsim.ports import free_port
from fillsim.zenoh_session import open_session

pytestmark = pytest.mark.skipif(importlib.util.find_spec("warp") is None,
                                reason="warp is not installed")
PASSWORD = "real-admin-password"
REPO = Path(__file__).resolve().parents[2]
WORKER_WAIT_S = 420  # a first start compiles the solver's kernels


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("real")
    env = dict(os.environ, FILLSIM_ENVIRONMENT="test", FILLSIM_SECRET_KEY="r" * 40,
               FILLSIM_DATA_DIR=str(tmp), FILLSIM_LOG_LEVEL="WARNING")
    env.setdefault("WARP_CACHE_PATH", str(REPO / ".cache" / "warp"))
    subprocess.run([sys.executable, "-m", "fillsim.cli", "admin", "create-admin",
                    "--username", "admin"], input=PASSWORD + "\n", text=True, env=env,
                   check=True, capture_output=True, timeout=120)
    port, zport = free_port(), free_port()
    endpoint = f"tcp/127.0.0.1:{zport}"
    proc = subprocess.Popen(
        [sys.executable, "-m", "fillsim.cli", "serve", "--role", "both", "--device", "cpu",
         "--port", str(port), "--listen", endpoint, "--lab", "reallab",
         "--worker-id", "real-w", "--max-sessions", "2"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    base = f"http://127.0.0.1:{port}"
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True).start()
    deadline = time.monotonic() + WORKER_WAIT_S
    token = None
    while True:
        assert proc.poll() is None, "".join(lines)
        assert time.monotonic() < deadline, "no worker came up:\n" + "".join(lines[-40:])
        try:
            if token is None:
                r = httpx.post(f"{base}/api/auth/token",
                               data={"username": "admin", "password": PASSWORD}, timeout=5)
                token = r.json()["access_token"] if r.status_code == 200 else None
            if token and httpx.get(f"{base}/api/workers", timeout=5,
                                   headers={"Authorization": f"Bearer {token}"}).json():
                break
        except httpx.HTTPError:
            pass
        time.sleep(0.5)
    yield {"base": base, "token": token, "endpoint": endpoint, "proc": proc,
           "db": tmp / "fillsim.sqlite3", "lines": lines}
    if proc.poll() is None:
        proc.kill()
        proc.wait(10)


def test_whole_attempt_on_the_real_worker(served):
    base, token = served["base"], served["token"]
    headers = {"Authorization": f"Bearer {token}"}
    with httpx.Client(base_url=base, headers=headers, timeout=120) as c:
        r = c.post("/api/sessions", json={"exercise": "box_practice"})
        assert r.status_code == 201, r.text
        start = r.json()
        sid = start["session_id"]
        assert start["worker_id"] == "real-w"

        # A haptic client: poses with the token over zenoh, forces back.
        z = open_session("client", connect=start["zenoh_endpoints"])
        forces: list[wire.Force] = []
        sub = z.declare_subscriber(start["force_key"],
                                   lambda s: forces.append(wire.decode_force(
                                       s.payload.to_bytes())))
        try:
            time.sleep(0.3)
            tok = bytes.fromhex(start["token_hex"])
            for seq in range(1, 101):
                z.put(start["pose_key"], wire.encode_pose(
                    seq, time.monotonic_ns(), tok, (0.0, 0.0, 0.01), (0, 0, 0, 1)))
                time.sleep(0.01)
            time.sleep(1.0)
        finally:
            sub.undeclare()
            z.close()
        served_forces = [f for f in forces if not f.flags & wire.FORCE_REFUSED]
        assert served_forces, "the worker answered no pose"
        assert all(1 <= f.answers_seq <= 100 for f in served_forces)

        url = base.replace("http://", "ws://") + f"/api/sessions/{sid}/frames?token={token}"
        with connect(url, open_timeout=30) as ws:
            static = wire.decode_static(ws.recv(timeout=30))
            assert len(static.wall_positions) > 0
            frame = wire.decode_frame(ws.recv(timeout=30))
            assert frame.flags & wire.FRAME_KEYFRAME

        assert c.post(f"/api/sessions/{sid}/dispense", json={}).status_code == 200
        time.sleep(0.5)
        r = c.post(f"/api/sessions/{sid}/end")
        assert r.status_code == 200, r.text
        assert r.json()["data"]["scores"]["overall"] in ("pass", "repair", "fail")
        scores = c.get(f"/api/sessions/{sid}/scores").json()
        assert scores["band"] in ("pass", "repair", "fail") and scores["fill"] is not None
        time.sleep(0.5)
        series = c.get(f"/api/sessions/{sid}/series").json()
        kinds = [e["kind"] for e in series["events"]]
        assert "started" in kinds and "dispense" in kinds and "ended" in kinds
        assert len(series["samples"]["t"]) > 0
        metrics = c.get("/api/metrics").text
        assert 'fillsim_worker_tick_hz{worker="real-w"}' in metrics

        running = c.post("/api/sessions", json={"exercise": "box_practice"}).json()["session_id"]
    proc = served["proc"]
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(60) == 0, "".join(served["lines"][-40:])
    db = sqlite3.connect(served["db"])
    try:
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        status = dict(db.execute("SELECT session_id, status FROM attempts").fetchall())
    finally:
        db.close()
    assert status == {sid: "ended", running: "interrupted"}


def test_worker_role_joins_a_hub(tmp_path):
    """`fillsim serve --role worker --connect <hub>`: a worker process of its own."""
    from .conftest import start_hub

    hub, server, thread = start_hub(tmp_path, "joinlab")
    env = dict(os.environ, FILLSIM_LOG_LEVEL="WARNING")
    env.setdefault("WARP_CACHE_PATH", str(REPO / ".cache" / "warp"))
    proc = subprocess.Popen(
        [sys.executable, "-m", "fillsim.cli", "serve", "--role", "worker", "--device", "cpu",
         "--connect", hub.zenoh_endpoint, "--lab", "joinlab", "--worker-id", "remote-w"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        directory = hub.app.state.hub.directory
        assert directory.wait_for_workers(1, timeout_s=WORKER_WAIT_S), "worker did not join"
        with hub.client("admin") as c:
            r = c.post("/api/sessions", json={"exercise": "box_practice"})
            assert r.status_code == 201, r.text
            assert r.json()["worker_id"] == "remote-w"
            assert c.post(f"/api/sessions/{r.json()['session_id']}/end").status_code == 200
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(60) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
        server.should_exit = True
        thread.join(15)
