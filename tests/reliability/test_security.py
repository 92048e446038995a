"""Security against the real `fillsim serve` process.

- Passwords never stored or logged in clear: a server at log level DEBUG, users created,
  logged in (also with a wrong password), a password changed, a haptic client logging in
  with FILLSIM_PASSWORD; the whole server output, the client's output and the SQLite
  file's bytes (main file, WAL and shared memory, while running and after the stop) hold
  none of the cleartext passwords.
- One student's JWT cannot read another's attempt, series, scores or session connection
  (token), nor command, end or drive (drive WebSocket) another's session. Already in
  tests/api (not repeated): unauthenticated refusals, another student's report and user
  record (test_auth_roles.py), POST /pose and frames WebSocket by another student and the
  tutor reading the connection (test_sessions.py).
- Over zenoh: a pose on another student's session key carrying the sender's own valid
  session token is refused and counted (bad_token) by the worker, answered with no FORCE
  on the victim's key, and the victim's tool does not move. (tests/worker has the same
  refusal for a made-up token, against a bare worker.)
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
import urllib.parse

import httpx
import numpy as np
import pytest
from fillsim.schemas import keys, wire
from reliability_kit import (
    Served,
    make_students,
    session_state,
    start_attempt,
    wait_for,
)
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from fillsim.zenoh_session import open_session


def _forms(secret: str) -> list[bytes]:
    """The ways a password could sit in a log or a file: UTF-8, form-encoded, UTF-16."""
    out = {secret.encode(), urllib.parse.quote_plus(secret).encode(),
           secret.encode("utf-16-le")}
    return sorted(out)


def _files(db_path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in db_path.parent.glob(db_path.name + "*")}


def test_passwords_never_stored_or_logged_in_clear(tmp_path):
    served = Served(tmp_path / "data", "seclab", log_level="DEBUG", max_sessions=2)
    secrets_used = {"admin": served.admin_password}
    served.create_admin()
    served.start()
    client_out = ""
    try:
        students = make_students(served, ["alice", "bob"], cohort="security")
        for name, st in students.items():
            secrets_used[name] = st.password
        wrong = "wrong-Pa55-" + os.urandom(6).hex()
        secrets_used["wrong"] = wrong
        r = served.client().post("/api/auth/token",
                                 data={"username": "alice", "password": wrong})
        assert r.status_code == 401
        r = served.client().post("/api/auth/token",
                                 data={"username": "nobody", "password": wrong})
        assert r.status_code == 401
        new = "new-Pa55-" + os.urandom(6).hex()
        secrets_used["new"] = new
        with served.client(students["bob"].jwt) as c:
            r = c.put("/api/users/me/password", json={
                "current_password": students["bob"].password, "new_password": new})
            assert r.status_code == 204, r.text
        served.login("bob", new)
        with pytest.raises(httpx.HTTPStatusError):
            served.login("bob", students["bob"].password)
        # and one set by the admin for a student who forgot theirs
        reset = "reset-Pa55-" + os.urandom(6).hex()
        secrets_used["reset"] = reset
        with served.client(served.admin_jwt) as c:
            r = c.put(f"/api/users/{students['bob'].user_id}/password",
                      json={"new_password": reset})
            assert r.status_code == 204, r.text
        served.login("bob", reset)
        # A lab PC's client logs in with FILLSIM_PASSWORD, starts its own attempt and
        # holds the tool for 3 s (the one-keyframe trajectory repeated: it would end at
        # once, before the server's first answer, and the client exit 4 for that).
        proc = subprocess.run(
            [sys.executable, "-m", "fillsim.cli", "client", "--device", "sim", "--hub",
             served.base, "--user", "alice", "--exercise", "box_practice", "--seconds", "3",
             "--no-realtime", "--trajectory", "hold", "--loop"],
            env={**os.environ, "FILLSIM_PASSWORD": students["alice"].password,
                 "PYTHONUNBUFFERED": "1"},
            capture_output=True, text=True, timeout=240)
        client_out = proc.stdout + proc.stderr
        assert proc.returncode == 0, client_out[-3000:]
        assert "started session" in client_out
        running = _files(served.db_path)  # WAL not yet checkpointed into the main file
    finally:
        rc = served.stop()
    stopped = _files(served.db_path)
    log = served.output().encode()
    assert rc == 0, log[-3000:].decode(errors="replace")
    # Run at DEBUG (the root logger's threshold); INFO lines show the logging is live.
    assert b" INFO fillsim." in log
    assert b"failed login for 'alice'" in log  # the failure is logged, by name only
    assert any(name.endswith("-wal") for name in running), running.keys()
    everything = {"server output": log, "client output": client_out.encode(),
                  **{f"{k} (running)": v for k, v in running.items()},
                  **{f"{k} (stopped)": v for k, v in stopped.items()}}
    db_bytes = b"".join(v for k, v in everything.items() if "output" not in k)
    assert b"$argon2id$" in db_bytes and b"alice" in db_bytes  # we read the real records
    for who, secret in secrets_used.items():
        for form in _forms(secret):
            for where, blob in everything.items():
                assert form not in blob, f"{who}'s password in clear in the {where}"
    print(f"\nchecked {len(secrets_used)} passwords against {len(log)} bytes of DEBUG "
          f"server output, the client's output and {len(db_bytes)} bytes of SQLite files "
          f"({', '.join(sorted(everything))})")


@pytest.fixture(scope="module")
def two(lab):
    """Two students of the shared lab server, each with a live attempt."""
    st = make_students(lab, ["victim", "mallory"], cohort="cross")
    attempts = {n: start_attempt(lab, st[n].jwt) for n in st}
    yield st, attempts
    for n in st:
        with lab.client(st[n].jwt) as c:
            c.post(f"/api/sessions/{attempts[n]['session_id']}/end")


def test_a_student_cannot_reach_anothers_attempt_over_http(lab, two):
    st, attempts = two
    sid = attempts["victim"]["session_id"]
    with lab.client(st["mallory"].jwt) as c:
        refused = {
            "read attempt": c.get(f"/api/sessions/{sid}"),
            "connection (token)": c.get(f"/api/sessions/{sid}/connection"),
            "scores": c.get(f"/api/sessions/{sid}/scores"),
            "series": c.get(f"/api/sessions/{sid}/series"),
            "series.csv": c.get(f"/api/sessions/{sid}/series.csv"),
            "dispense": c.post(f"/api/sessions/{sid}/dispense", json={}),
            "cure": c.post(f"/api/sessions/{sid}/cure", json={
                "light_position": [0, 0, 0.02], "light_direction": [0, 0, -1]}),
            "pause": c.post(f"/api/sessions/{sid}/pause"),
            "reset": c.post(f"/api/sessions/{sid}/reset"),
            "end": c.post(f"/api/sessions/{sid}/end"),
            "student report": c.get(f"/api/reports/students/{st['victim'].user_id}"),
        }
        listed = [a["session_id"] for a in c.get("/api/sessions").json()]
        listed_by_id = c.get("/api/sessions",
                             params={"student_id": st["victim"].user_id}).json()
    for what, r in refused.items():
        assert r.status_code == 403, f"{what}: {r.status_code} {r.text[:200]}"
        assert attempts["victim"]["token_hex"] not in r.text, what
    assert sid not in listed and listed_by_id == []
    # Nothing of the refused commands happened: still running, nothing dispensed.
    state = session_state(lab, st["victim"].jwt, sid)
    assert state["attempt"]["status"] == "running"
    with lab.client(st["victim"].jwt) as c:
        kinds = [e["kind"] for e in c.get(f"/api/sessions/{sid}/series").json()["events"]]
    assert not {"dispense", "cure", "paused", "reset", "ended"} & set(kinds), kinds
    url = lab.base.replace("http://", "ws://") + \
        f"/api/sessions/{sid}/drive?token={st['mallory'].jwt}"
    with connect(url, open_timeout=30) as ws:
        with pytest.raises(ConnectionClosed) as info:
            ws.send('{"position": [0, 0, 0.01]}')
            ws.recv(timeout=10)
        assert info.value.rcvd.code == 4403


def _moved(lab, jwt, sid, start) -> float:
    live = session_state(lab, jwt, sid).get("live") or {}
    tool = np.asarray(live.get("tool_position") or start, np.float32)
    return float(np.linalg.norm(tool - start))


def test_a_pose_with_another_sessions_token_is_refused_over_zenoh(lab, two):
    st, attempts = two
    victim, mallory = attempts["victim"], attempts["mallory"]
    sid = victim["session_id"]
    start = np.asarray(victim["scene"]["tool_position"], np.float32)
    wait_for(lambda: (session_state(lab, st["victim"].jwt, sid).get("live") or {}
                      ).get("tool_position"), 60.0, 0.5, "a frame of the victim's session")
    before = session_state(lab, st["victim"].jwt, sid)
    refused_before = before["stats"]["poses_refused"].get("bad_token", 0)
    m_before = session_state(lab, st["mallory"].jwt, mallory["session_id"])["stats"]
    answers: list[wire.Force] = []
    z = open_session("client", connect=victim["zenoh_endpoints"])
    sub = z.declare_subscriber(keys.session_key(victim["lab"], sid, "force"),
                               lambda s: answers.append(wire.decode_force(
                                   s.payload.to_bytes())))
    n = 200
    try:
        time.sleep(0.5)  # the subscription reaches the router
        token = bytes.fromhex(mallory["token_hex"])  # valid, but for mallory's session
        target = start + np.array([0.0, 0.0, -0.004], np.float32)  # 4 mm down into it
        for seq in range(1, n + 1):
            z.put(victim["pose_key"], wire.encode_pose(
                seq, time.monotonic_ns(), token, target, (0, 0, 0, 1)))
            time.sleep(0.002)
        wait_for(lambda: session_state(lab, st["victim"].jwt, sid)["stats"][
            "poses_refused"].get("bad_token", 0) >= refused_before + n // 2, 60.0, 0.5,
            "the worker counting the refused poses")
        time.sleep(1.0)  # frames after the poses reach the hub
        after = session_state(lab, st["victim"].jwt, sid)
        stranger_answers = list(answers)
        # Control: the same poses with the victim's own token do move the tool.
        own = bytes.fromhex(victim["token_hex"])
        for seq in range(n + 1, n + 101):
            z.put(victim["pose_key"], wire.encode_pose(
                seq, time.monotonic_ns(), own, target, (0, 0, 0, 1)))
            time.sleep(0.002)
        moved = wait_for(lambda: _moved(lab, st["victim"].jwt, sid, start), 60.0, 0.5,
                         "the victim's tool following the victim's own poses")
    finally:
        sub.undeclare()
        z.close()
    stats = after["stats"]
    print(f"\nzenoh: {n} poses with mallory's token on the victim's key: worker refused "
          f"{stats['poses_refused']}, received {stats['poses_received']}, "
          f"{len(stranger_answers)} FORCE on the victim's key; control with the victim's "
          f"token: tool moved {moved * 1e3:.2f} mm, {len(answers)} FORCE")
    assert stats["poses_refused"].get("bad_token", 0) - refused_before > 0
    assert stats["poses_received"] == before["stats"]["poses_received"] == 0
    assert all(f.answers_seq > n for f in answers)
    assert stranger_answers == [], "a stranger's pose was answered on the victim's force key"
    tool = np.asarray(after["live"]["tool_position"], np.float32)
    np.testing.assert_allclose(tool, start, atol=1e-6)
    assert moved > 1e-4 and answers, "the control poses did not move the tool"
    # Mallory's own session is untouched: her token on the wrong key is no pose of hers.
    m_after = session_state(lab, st["mallory"].jwt, mallory["session_id"])["stats"]
    assert m_after["poses_received"] == m_before["poses_received"]
