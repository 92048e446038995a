"""The lab's zenoh configs with real zenoh: TLS, user/password and access control.

A router opened from deploy/zenoh/router.json5 (only its file paths and port changed) on
loopback, and seat clients opened from the files make-zenoh-credentials.py writes.
"""

from __future__ import annotations

import json
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
import zenoh
from deploy_helpers import DEPLOY

from fillsim.ports import free_port

ROUTER_FILE = DEPLOY / "zenoh" / "router.json5"
CLIENT_FILE = DEPLOY / "zenoh" / "client.json5"
GENERATOR = DEPLOY / "scripts" / "make-zenoh-credentials.py"
LAB = "lab1"
SEATS = ["seat01", "seat02"]


def generate(out: Path, *args: str) -> None:
    subprocess.run([sys.executable, str(GENERATOR), "--out", str(out), *args],
                   check=True, capture_output=True, text=True, timeout=30)


def wait_for(cond, timeout: float = 3.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.02)
    return cond()


def router_from(path: Path, certs: Path, credentials: Path, port: int) -> zenoh.Config:
    conf = zenoh.Config.from_file(str(path))
    for key, value in {
        "listen/endpoints": [f"tls/127.0.0.1:{port}"],
        "transport/link/tls/root_ca_certificate": str(certs / "ca.crt"),
        "transport/link/tls/listen_certificate": str(certs / "router.crt"),
        "transport/link/tls/listen_private_key": str(certs / "router.key"),
        "transport/auth/usrpwd/dictionary_file": str(credentials),
    }.items():
        conf.insert_json5(key, json.dumps(value))
    return conf


# ------------------------------------------------------------------ the files themselves


def test_both_files_load_with_zenoh():
    router = zenoh.Config.from_file(str(ROUTER_FILE))
    client = zenoh.Config.from_file(str(CLIENT_FILE))
    assert json.loads(router.get_json("mode")) == "router"
    assert json.loads(client.get_json("mode")) == "client"
    assert json.loads(router.get_json("listen/endpoints")) == ["tls/0.0.0.0:7447"]
    assert json.loads(router.get_json("transport/link/protocols")) == ["tls"]
    acl = json.loads(router.get_json("access_control"))
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    usrpwd = json.loads(router.get_json("transport/auth/usrpwd"))
    assert usrpwd["dictionary_file"] == "/etc/fillsim/zenoh/credentials.txt"
    tls = json.loads(client.get_json("transport/link/tls"))
    assert tls["root_ca_certificate"] == "/etc/fillsim/tls/ca.crt"
    assert tls["verify_name_on_connect"] is True


def test_router_file_is_the_generators_output(tmp_path):
    """deploy/zenoh/router.json5 must not drift from make-zenoh-credentials.py."""
    generate(tmp_path, "--seat", "seat01", "--seat", "seat02",
             "--service", "worker-gpu2", "--router-only")
    assert (tmp_path / "router.json5").read_text() == ROUTER_FILE.read_text()


def test_client_template_matches_generated_seat_file(tmp_path):
    generate(tmp_path, "--seat", "seat01")
    gen = zenoh.Config.from_file(str(tmp_path / "clients" / "seat01.json5"))
    tpl = zenoh.Config.from_file(str(CLIENT_FILE))
    for key in ("mode", "connect/endpoints", "scouting", "transport/link"):
        assert json.loads(gen.get_json(key)) == json.loads(tpl.get_json(key)), key
    assert json.loads(gen.get_json("transport/auth/usrpwd/user")) == "seat01"


def test_generator_keeps_passwords_and_writes_private_files(tmp_path):
    generate(tmp_path, "--seat", "seat01")
    first = (tmp_path / "credentials.txt").read_text()
    generate(tmp_path, "--seat", "seat01", "--seat", "seat02")
    creds = dict(
        line.split(":", 1) for line in (tmp_path / "credentials.txt").read_text().splitlines()
    )
    assert f"seat01:{creds['seat01']}\n" in first  # adding a seat did not rotate seat01
    assert len(creds["seat02"]) >= 32 and creds["seat01"] != creds["seat02"]
    for path in (tmp_path / "credentials.txt", tmp_path / "clients" / "seat02.json5"):
        assert stat.S_IMODE(path.stat().st_mode) == 0o600, path
    generate(tmp_path, "--seat", "seat01", "--seat", "seat02", "--rotate", "seat01")
    rotated = dict(
        line.split(":", 1) for line in (tmp_path / "credentials.txt").read_text().splitlines()
    )
    assert rotated["seat01"] != creds["seat01"] and rotated["seat02"] == creds["seat02"]


# ------------------------------------------------------------------ a real lab on loopback


class Lab:
    """A router (the server process) plus seat clients, all on one loopback port."""

    def __init__(self, router_file: Path, gen_dir: Path, certs: Path, port: int) -> None:
        self.gen_dir = gen_dir
        self.port = port
        self.router = zenoh.open(
            router_from(router_file, certs, gen_dir / "credentials.txt", port))
        self.received: list[tuple[str, bytes]] = []
        self._subs = [
            self.router.declare_subscriber(
                "fillsim/**", lambda s: self.received.append(
                    (str(s.key_expr), bytes(s.payload.to_bytes())))),
        ]
        self.sessions: list[zenoh.Session] = []

    def seat(self, user: str, password: str | None = None) -> zenoh.Session:
        conf = zenoh.Config.from_file(str(self.gen_dir / "clients" / f"{user}.json5"))
        if password is not None:
            conf.insert_json5("transport/auth/usrpwd/password", json.dumps(password))
        s = zenoh.open(conf)
        self.sessions.append(s)
        return s

    def got(self, key: str) -> bool:
        return any(k == key for k, _ in self.received)

    def close(self) -> None:
        for s in self.sessions:
            s.close()
        self.router.close()


@pytest.fixture(scope="module")
def lab(tmp_path_factory, certs):
    port = free_port()
    gen = tmp_path_factory.mktemp("zenoh-lab")
    generate(gen, "--seat", "seat01", "--seat", "seat02", "--service", "worker-gpu2",
             "--router", f"tls/localhost:{port}", "--tls-dir", str(certs))
    lab = Lab(ROUTER_FILE, gen, certs, port)
    yield lab
    lab.close()


def test_seat_publishes_pose_and_receives_its_force(lab):
    seat = lab.seat("seat01")
    forces: list[str] = []
    sub = seat.declare_subscriber(f"fillsim/{LAB}/session/abc123/force",
                                  lambda s: forces.append(str(s.key_expr)))
    seat.put(f"fillsim/{LAB}/session/abc123/pose", b"pose")
    assert wait_for(lambda: lab.got(f"fillsim/{LAB}/session/abc123/pose"))

    def force_arrived() -> bool:
        lab.router.put(f"fillsim/{LAB}/session/abc123/force", b"force")
        return bool(forces)

    assert wait_for(force_arrived)
    sub.undeclare()


def test_seat_is_refused_everything_but_pose(lab):
    seat = lab.seat("seat01")
    refused = [
        f"fillsim/{LAB}/session/refused/frame",
        f"fillsim/{LAB}/session/refused/event",
        f"fillsim/{LAB}/session/refused/telemetry",
        f"fillsim/{LAB}/session/refused/force",  # only the worker sends forces
        f"fillsim/{LAB}/worker/w1",
        "other/key",
    ]
    for key in refused:
        seat.put(key, b"x")
    seat.put(f"fillsim/{LAB}/session/marker/pose", b"marker")  # sent after the others
    assert wait_for(lambda: lab.got(f"fillsim/{LAB}/session/marker/pose"))
    time.sleep(0.3)
    for key in refused:
        assert not lab.got(key), f"the ACL let {key} through"


def test_seat_cannot_query_workers_or_pose_as_one(lab):
    qable = lab.router.declare_queryable(
        f"fillsim/{LAB}/worker/w1/rpc/capacity", lambda q: q.reply(q.key_expr, b"{}"))
    tokens: list[str] = []
    lsub = lab.router.liveliness().declare_subscriber(
        f"fillsim/{LAB}/worker/*", lambda s: tokens.append(str(s.key_expr)))
    seat = lab.seat("seat02")
    replies = list(seat.get(f"fillsim/{LAB}/worker/w1/rpc/capacity", timeout=1.0))
    assert not [r for r in replies if r.ok is not None], "a seat queried a worker"
    token = seat.liveliness().declare_token(f"fillsim/{LAB}/worker/fake")
    time.sleep(0.5)
    assert tokens == [], "a seat declared a worker liveliness token"
    token.undeclare()
    lsub.undeclare()
    qable.undeclare()


def test_seat_never_sees_another_seats_pose_or_frames(lab):
    """So it cannot learn another session's token, carried in every POSE."""
    spy = lab.seat("seat02")
    seen: list[str] = []
    sub = spy.declare_subscriber("fillsim/**", lambda s: seen.append(str(s.key_expr)))
    time.sleep(0.3)
    victim = lab.seat("seat01")
    victim.put(f"fillsim/{LAB}/session/victim/pose", b"token-bearing pose")
    lab.router.put(f"fillsim/{LAB}/session/victim/frame", b"frame")
    assert wait_for(lambda: lab.got(f"fillsim/{LAB}/session/victim/pose"))
    time.sleep(0.3)
    assert not [k for k in seen if k.endswith(("/pose", "/frame"))], seen
    sub.undeclare()


def test_wrong_or_missing_password_is_refused(lab):
    with pytest.raises(zenoh.ZError):
        lab.seat("seat01", password="not-the-password")
    conf = zenoh.Config.from_file(str(lab.gen_dir / "clients" / "seat01.json5"))
    conf.insert_json5("transport/auth/usrpwd", json.dumps({"user": None, "password": None}))
    with pytest.raises(zenoh.ZError):
        zenoh.open(conf)


def test_untrusted_certificate_is_refused(lab, tmp_path):
    """A client that does not trust the router's CA (a man in the middle) does not connect."""
    subprocess.run(["bash", str(DEPLOY / "scripts" / "make-certs.sh"), "-o", str(tmp_path),
                    "-n", "localhost"], check=True, capture_output=True, timeout=60)
    conf = zenoh.Config.from_file(str(lab.gen_dir / "clients" / "seat01.json5"))
    conf.insert_json5("transport/link/tls/root_ca_certificate",
                      json.dumps(str(tmp_path / "ca.crt")))
    with pytest.raises(zenoh.ZError):
        zenoh.open(conf)


def test_service_user_may_act_as_a_worker(lab):
    """The positive control of the refusals above: same calls, a service user."""
    worker = lab.seat("worker-gpu2")
    worker.put(f"fillsim/{LAB}/session/byworker/frame", b"frame")
    assert wait_for(lambda: lab.got(f"fillsim/{LAB}/session/byworker/frame"))
    qable = lab.router.declare_queryable(
        f"fillsim/{LAB}/worker/w2/rpc/capacity", lambda q: q.reply(q.key_expr, b"{}"))
    replies = list(worker.get(f"fillsim/{LAB}/worker/w2/rpc/capacity", timeout=2.0))
    assert [r for r in replies if r.ok is not None]
    tokens: list[str] = []
    lsub = lab.router.liveliness().declare_subscriber(
        f"fillsim/{LAB}/worker/*", lambda s: tokens.append(str(s.key_expr)))
    token = worker.liveliness().declare_token(f"fillsim/{LAB}/worker/gpu2")
    assert wait_for(lambda: f"fillsim/{LAB}/worker/gpu2" in tokens)
    token.undeclare()
    lsub.undeclare()
    qable.undeclare()


def test_template_client_file_connects_with_a_seats_password(lab, certs):
    creds = dict(line.split(":", 1) for line in
                 (lab.gen_dir / "credentials.txt").read_text().splitlines())
    conf = zenoh.Config.from_file(str(CLIENT_FILE))
    conf.insert_json5("connect/endpoints", json.dumps([f"tls/localhost:{lab.port}"]))
    conf.insert_json5("transport/link/tls/root_ca_certificate",
                      json.dumps(str(certs / "ca.crt")))
    conf.insert_json5("transport/auth/usrpwd/password", json.dumps(creds["seat01"]))
    s = zenoh.open(conf)
    try:
        s.put(f"fillsim/{LAB}/session/template/pose", b"p")
        assert wait_for(lambda: lab.got(f"fillsim/{LAB}/session/template/pose"))
    finally:
        s.close()


def test_seat_scope_refuses_another_seats_session(tmp_path, certs):
    """With --scope seat each seat may only use sessions named `<seat>-...`."""
    port = free_port()
    generate(tmp_path, "--lab", LAB, "--scope", "seat", "--seat", "seat01", "--seat",
             "seat02", "--router", f"tls/localhost:{port}", "--tls-dir", str(certs),
             "--credentials-path", str(tmp_path / "credentials.txt"),
             "--listen", f"tls/127.0.0.1:{port}")
    lab = Lab(tmp_path / "router.json5", tmp_path, certs, port)
    try:
        seat = lab.seat("seat01")
        seat.put(f"fillsim/{LAB}/session/seat02-xyz/pose", b"other seat")
        seat.put("fillsim/other-lab/session/seat01-xyz/pose", b"other lab")
        seat.put(f"fillsim/{LAB}/session/seat01-xyz/pose", b"own")
        assert wait_for(lambda: lab.got(f"fillsim/{LAB}/session/seat01-xyz/pose"))
        time.sleep(0.3)
        assert not lab.got(f"fillsim/{LAB}/session/seat02-xyz/pose")
        assert not lab.got("fillsim/other-lab/session/seat01-xyz/pose")
    finally:
        lab.close()
