"""`fillsim serve --role hub` as a real process: SIGKILL mid-attempt and restart (the
database is intact, the finished attempt is there, the interrupted one marked), SIGTERM
ending cleanly. The first admin comes from `fillsim admin create-admin` on stdin."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time

import httpx

from fillsim.ports import free_port
from fillsim.zenoh_session import open_session

from .fake_worker import FakeWorker

LAB = "killlab"
PASSWORD = "the-admin-password"


def _env(tmp_path) -> dict[str, str]:
    env = dict(os.environ)
    env.update(FILLSIM_ENVIRONMENT="test", FILLSIM_SECRET_KEY="k" * 40,
               FILLSIM_DATA_DIR=str(tmp_path), FILLSIM_LOG_LEVEL="WARNING")
    return env


class Served:
    def __init__(self, tmp_path) -> None:
        self.tmp_path = tmp_path
        self.port, self.zport = free_port(), free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        self.endpoint = f"tcp/127.0.0.1:{self.zport}"
        self.proc: subprocess.Popen | None = None

    def start(self) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "fillsim.cli", "serve", "--role", "hub", "--port",
             str(self.port), "--listen", self.endpoint, "--lab", LAB],
            env=_env(self.tmp_path), stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 60
        while True:
            assert self.proc.poll() is None, self.proc.stdout.read().decode()
            try:
                if httpx.get(f"{self.base}/api/health", timeout=1).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            assert time.monotonic() < deadline, "serve did not come up"
            time.sleep(0.2)

    def token(self) -> str:
        r = httpx.post(f"{self.base}/api/auth/token",
                       data={"username": "admin", "password": PASSWORD})
        r.raise_for_status()
        return r.json()["access_token"]


def _worker(served: Served, wid: str):
    session = open_session("peer", connect=[served.endpoint])
    fake = FakeWorker(session, LAB, wid).start()
    return session, fake


def _start(client: httpx.Client) -> str:
    deadline = time.monotonic() + 15
    while True:  # the hub may not have seen the worker yet
        r = client.post("/api/sessions", json={"exercise": "box_practice"})
        if r.status_code != 503 or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    assert r.status_code == 201, r.text
    return r.json()["session_id"]


def _status(db_path, sid: str) -> str:
    db = sqlite3.connect(db_path)
    try:
        return db.execute("SELECT status FROM attempts WHERE session_id=?",
                          (sid,)).fetchone()[0]
    finally:
        db.close()


def test_sigkill_then_restart_then_sigterm(tmp_path):
    created = subprocess.run(
        [sys.executable, "-m", "fillsim.cli", "admin", "create-admin", "--username", "admin"],
        input=PASSWORD + "\n", text=True, capture_output=True, env=_env(tmp_path), timeout=60)
    assert created.returncode == 0, created.stderr
    assert PASSWORD not in created.stdout + created.stderr
    db_path = tmp_path / "fillsim.sqlite3"

    served = Served(tmp_path)
    served.start()
    zs, fake = _worker(served, "kill-w1")
    try:
        with httpx.Client(base_url=served.base, timeout=30,
                          headers={"Authorization": f"Bearer {served.token()}"}) as c:
            finished = _start(c)
            time.sleep(0.3)
            assert c.post(f"/api/sessions/{finished}/end").status_code == 200
            running = _start(c)
            for _ in range(5):
                c.post(f"/api/sessions/{running}/pose", json={"position": [0, 0, 0.005]})
            time.sleep(1.0)  # telemetry reaches the disk
        served.proc.send_signal(signal.SIGKILL)
        served.proc.wait(10)
    finally:
        fake.close()
        zs.close()

    db = sqlite3.connect(db_path)
    assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    db.close()

    served.start()  # the same data dir: the crashed attempt is found and marked
    assert _status(db_path, finished) == "ended"
    assert _status(db_path, running) == "interrupted"
    db = sqlite3.connect(db_path)
    n_scores, = db.execute("SELECT count(*) FROM scores s JOIN attempts a ON a.id=s.attempt_id"
                           " WHERE a.session_id=?", (finished,)).fetchone()
    n_samples, = db.execute("SELECT count(*) FROM samples s JOIN attempts a "
                            "ON a.id=s.attempt_id WHERE a.session_id=?", (running,)).fetchone()
    db.close()
    assert n_scores == 1 and n_samples > 0

    zs, fake = _worker(served, "kill-w2")
    try:
        with httpx.Client(base_url=served.base, timeout=30,
                          headers={"Authorization": f"Bearer {served.token()}"}) as c:
            third = _start(c)
        served.proc.send_signal(signal.SIGTERM)
        assert served.proc.wait(30) == 0
    finally:
        fake.close()
        zs.close()
    assert _status(db_path, third) == "interrupted"
    db = sqlite3.connect(db_path)
    assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    db.close()
