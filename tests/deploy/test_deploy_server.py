"""The real `fillsim serve --role hub` under the deploy configuration: settings from
server.env.example, zenoh from router.json5 (TLS, passwords, ACL). A seat connects with
its generated client file, the first admin is created with `fillsim admin create-admin`
and the live database is backed up with deploy/scripts/backup.py."""

from __future__ import annotations

import json
import os
import secrets
import sqlite3
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
import zenoh
from deploy_helpers import DEPLOY, read_env

from fillsim.ports import free_port

FILLSIM = Path(sys.executable).parent / "fillsim"


@pytest.fixture
def hub(tmp_path, certs):
    pytest.importorskip("fastapi", reason="the server extra is not installed")
    if not FILLSIM.exists():
        pytest.skip("the fillsim entry point is not installed in this environment")
    zport, hport = free_port(), free_port()
    subprocess.run(
        [sys.executable, str(DEPLOY / "scripts" / "make-zenoh-credentials.py"),
         "--out", str(tmp_path / "zenoh"), "--seat", "seat01",
         "--router", f"tls/localhost:{zport}", "--tls-dir", str(certs),
         "--credentials-path", str(tmp_path / "zenoh" / "credentials.txt"),
         "--listen", f"tls/127.0.0.1:{zport}"],
        check=True, capture_output=True, timeout=30)
    env = {k: v for k, v in os.environ.items() if not k.startswith("FILLSIM_")}
    env.update(read_env("server.env.example"))
    env.update({
        "FILLSIM_SECRET_KEY": secrets.token_urlsafe(48),
        "FILLSIM_DATA_DIR": str(tmp_path / "data"),
        "FILLSIM_WEB_DIR": str(DEPLOY.parent / "web"),
        "FILLSIM_SCHEMAS_DIR": str(DEPLOY.parent / "schemas" / "generated"),
        "FILLSIM_ZENOH_CONFIG_FILE": str(tmp_path / "zenoh" / "router.json5"),
        "FILLSIM_ZENOH_LISTEN": json.dumps([f"tls/127.0.0.1:{zport}"]),
        "FILLSIM_BACKUP_DIR": str(tmp_path / "backups"),
    })
    log = open(tmp_path / "serve.log", "w")
    proc = subprocess.Popen([str(FILLSIM), "serve", "--role", "hub", "--port", str(hport)],
                            env=env, cwd=tmp_path, stdout=log, stderr=subprocess.STDOUT)
    base = f"http://127.0.0.1:{hport}"
    deadline = time.monotonic() + 60
    health = None
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            health = json.load(urllib.request.urlopen(f"{base}/api/health", timeout=2))
            break
        except OSError:
            time.sleep(0.2)
    if health is None:
        proc.kill()
        pytest.fail("the hub did not start: " + (tmp_path / "serve.log").read_text()[-3000:])
    yield {"base": base, "health": health, "env": env, "dir": tmp_path, "proc": proc}
    proc.terminate()
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
    log.close()


def test_hub_under_deploy_config(hub):
    assert hub["health"]["status"] == "ok" and hub["health"]["zenoh"] == "ok"
    metrics = urllib.request.urlopen(f"{hub['base']}/api/metrics", timeout=5).read().decode()
    assert "# TYPE" in metrics  # Prometheus text format

    # a seat reaches the hub's zenoh router over TLS with its generated file
    conf = zenoh.Config.from_file(str(hub["dir"] / "zenoh" / "clients" / "seat01.json5"))
    seat = zenoh.open(conf)
    try:
        seat.put("fillsim/lab/session/deploytest/pose", b"not a real pose")
    finally:
        seat.close()

    # the first admin, password on stdin, never an argument
    out = subprocess.run([str(FILLSIM), "admin", "create-admin", "--username", "labadmin"],
                         input="a-long-admin-password\n", env=hub["env"], cwd=hub["dir"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr

    # an online backup of the server's live database
    out = subprocess.run([sys.executable, str(DEPLOY / "scripts" / "backup.py"), "backup"],
                         env=hub["env"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    copy = next((hub["dir"] / "backups").glob("fillsim-*.sqlite3"))
    db = sqlite3.connect(copy)
    assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    assert db.execute("SELECT username FROM users WHERE role = 'admin'").fetchall() == [
        ("labadmin",)]
    assert db.execute("SELECT version_num FROM alembic_version").fetchone()
    db.close()
