"""A whole attempt through the real hub: start, drive over zenoh with the token, forces,
frames over WebSocket, commands, end, and its scores and time series in the database."""

from __future__ import annotations

import sqlite3
import threading
import time

import pytest
from fillsim.schemas import wire
from fillsim.schemas.api import FRAME_ACK_WINDOW, FrameAck
from fillsim.server.api.routes.live import RECEIPT_WAIT_S
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from fillsim.zenoh_session import open_session


def ws_url(hub, path: str) -> str:
    return hub.base_url.replace("http://", "ws://") + path


@pytest.fixture(scope="module")
def attempt(hub, worker):
    with hub.client("alice") as c:
        r = c.post("/api/sessions", json={"exercise": "box_practice"})
        assert r.status_code == 201, r.text
        return r.json()


def test_start_returns_connection(hub, attempt):
    assert len(bytes.fromhex(attempt["token_hex"])) == 16
    assert attempt["key_prefix"] == f"fillsim/testlab/session/{attempt['session_id']}"
    assert attempt["zenoh_endpoints"] == [hub.zenoh_endpoint]
    assert attempt["worker_id"] == "fake-1"
    with hub.client("alice") as c:
        again = c.get(f"/api/sessions/{attempt['session_id']}/connection").json()
        assert again["token_hex"] == attempt["token_hex"]
    with hub.client("tutor") as c:  # the token is the student's alone
        assert c.get(f"/api/sessions/{attempt['session_id']}/connection").status_code == 403


def test_drive_over_zenoh_with_token(hub, attempt):
    token = bytes.fromhex(attempt["token_hex"])
    session = open_session("client", connect=attempt["zenoh_endpoints"])
    got: list[wire.Force] = []
    done = threading.Event()

    def on_force(sample):
        got.append(wire.decode_force(sample.payload.to_bytes()))
        done.set()

    sub = session.declare_subscriber(attempt["force_key"], on_force)
    try:
        time.sleep(0.3)  # let the subscription reach the router
        for seq in range(1, 20):
            session.put(attempt["pose_key"], wire.encode_pose(
                seq, time.monotonic_ns(), token, (0.0, 0.0, 0.005), (0, 0, 0, 1)))
            if done.wait(0.1):
                break
        assert got, "no FORCE came back"
        assert got[-1].force[2] == pytest.approx(1.0, rel=1e-3)  # 200 N/m * 5 mm
        n = len(got)
        session.put(attempt["pose_key"], wire.encode_pose(
            99, time.monotonic_ns(), b"\0" * 16, (0.0, 0.0, 0.0), (0, 0, 0, 1)))
        time.sleep(0.3)
        assert all(f.answers_seq != 99 for f in got[n:]), "a pose with a wrong token was served"
    finally:
        sub.undeclare()
        session.close()


def test_browser_drive(hub, attempt):
    sid = attempt["session_id"]
    with hub.client("alice") as c:
        r = c.post(f"/api/sessions/{sid}/pose",
                   json={"position": [0, 0, 0.008], "quaternion": [0, 0, 0, 1]})
        assert r.status_code == 200, r.text
        body = r.json()
        assert body["force"] is not None and body["force"]["answers_seq"] == body["seq"]
        assert body["force"]["force"][2] == pytest.approx(0.4, rel=1e-3)
    for who in ("bob", "tutor"):  # nobody else drives alice's session
        with hub.client(who) as c:
            r = c.post(f"/api/sessions/{sid}/pose", json={"position": [0, 0, 0]})
            assert r.status_code == 403, who
    with connect(ws_url(hub, f"/api/sessions/{sid}/drive?token={hub.tokens['alice']}")) as ws:
        ws.send('{"position": [0, 0, 0.009]}')
        assert '"seq"' in ws.recv(timeout=5)


def test_frames_over_websocket(hub, attempt):
    sid = attempt["session_id"]
    url = ws_url(hub, f"/api/sessions/{sid}/frames?token={hub.tokens['alice']}")
    with connect(url, open_timeout=10) as ws:
        static = wire.decode_static(ws.recv(timeout=10))
        assert len(static.wall_positions) == 25 and len(static.faces) == 1
        first = wire.decode_frame(ws.recv(timeout=10))
        assert first.flags & wire.FRAME_KEYFRAME and len(first.indices) == 200
        later = [wire.decode_frame(ws.recv(timeout=10)) for _ in range(5)]
        assert all(not f.flags & wire.FRAME_KEYFRAME for f in later)
        assert all(0 < len(f.indices) <= 200 for f in later)
        assert later[-1].sim_time >= first.sim_time


def test_slow_viewer_gets_latest_not_a_queue(hub, attempt):
    sid = attempt["session_id"]
    url = ws_url(hub, f"/api/sessions/{sid}/frames?token={hub.tokens['tutor']}&rate=2")
    with connect(url, open_timeout=10) as ws:
        wire.decode_static(ws.recv(timeout=10))
        t0 = time.monotonic()
        frames = [wire.decode_frame(ws.recv(timeout=10)) for _ in range(3)]
        elapsed = time.monotonic() - t0
        assert elapsed >= 0.9  # 2 frames/s
        # Each thumbnail frame folds everything since the last one: all moved particles.
        assert len(frames[-1].indices) == 200


def test_acknowledging_viewer_has_at_most_the_window_in_flight(hub, attempt):
    """A viewer that sends receipts gets no more than FRAME_ACK_WINDOW frames past its last
    one, however long it takes (a busy browser); its next receipt brings one frame with
    the latest state, everything it missed folded in."""
    sid = attempt["session_id"]
    url = ws_url(hub, f"/api/sessions/{sid}/frames?token={hub.tokens['alice']}")
    with connect(url, open_timeout=10) as ws:
        wire.decode_static(ws.recv(timeout=10))
        first = wire.decode_frame(ws.recv(timeout=10))
        ws.send(FrameAck(ack=first.seq).model_dump_json())
        held: list[wire.Frame] = []
        deadline = time.monotonic() + 1.0  # ~60 frames published meanwhile at 60 Hz
        while time.monotonic() < deadline:
            try:
                data = ws.recv(timeout=max(0.01, deadline - time.monotonic()))
            except TimeoutError:
                break
            held.append(wire.decode_frame(data))
        # up to the window past the receipt (one more may have left before it arrived)
        assert 1 <= len(held) <= FRAME_ACK_WINDOW + 1, [f.seq for f in held]
        with pytest.raises(TimeoutError):  # and then nothing while no receipt comes
            ws.recv(timeout=0.5)
        ws.send(FrameAck(ack=held[-1].seq).model_dump_json())
        caught_up = wire.decode_frame(ws.recv(timeout=5))
        assert caught_up.seq == held[-1].seq + 1
        # every particle moved while it waited (each frame moves a tenth of them)
        assert len(caught_up.indices) == 200
        assert caught_up.sim_time >= held[-1].sim_time + 1.0
        # receipts that stop for good: once the window is full again, the latest state
        # still comes every RECEIPT_WAIT_S (a stuck page is a slow thumbnail, not frozen)
        late, arrived = [], []
        for _ in range(3):
            late.append(wire.decode_frame(ws.recv(timeout=3 * RECEIPT_WAIT_S)))
            arrived.append(time.monotonic())
        gap = arrived[2] - arrived[1]
        assert RECEIPT_WAIT_S * 0.8 <= gap <= RECEIPT_WAIT_S * 1.5, gap
        assert late[2].seq == late[1].seq + 1 and len(late[2].indices) == 200


def test_bad_receipt_is_answered_and_the_stream_goes_on(hub, attempt):
    sid = attempt["session_id"]
    url = ws_url(hub, f"/api/sessions/{sid}/frames?token={hub.tokens['alice']}")
    with connect(url, open_timeout=10) as ws:
        wire.decode_static(ws.recv(timeout=10))
        for bad in ('{"ack": -1}', "hello", '{"ack": 1, "more": 2}'):
            ws.send(bad)
        answers, frames = [], 0
        deadline = time.monotonic() + 5
        while (len(answers) < 3 or frames < 5) and time.monotonic() < deadline:
            data = ws.recv(timeout=5)
            if isinstance(data, str):
                answers.append(data)
            else:
                wire.decode_frame(data)
                frames += 1
        assert len(answers) == 3 and all("FrameAck" in a for a in answers)
        assert frames >= 5  # a viewer without valid receipts streams as before


def test_frames_refused_for_others(hub, attempt):
    sid = attempt["session_id"]
    for token, code in ((hub.tokens["bob"], 4403), (hub.tokens["tutor2"], 4403),
                        ("bad", 4401)):
        with connect(ws_url(hub, f"/api/sessions/{sid}/frames?token={token}")) as ws:
            with pytest.raises(ConnectionClosed) as info:
                ws.recv(timeout=5)
            assert info.value.rcvd.code == code


def test_state_commands_and_live_list(hub, attempt):
    sid = attempt["session_id"]
    with hub.client("alice") as c:
        r = c.post(f"/api/sessions/{sid}/dispense", json={})
        assert r.status_code == 200 and r.json()["data"] == {"increment": 1}
        r = c.post(f"/api/sessions/{sid}/cure", json={"light_position": [0, 0, 0.02],
                                                      "light_direction": [0, 0, -2]})
        assert r.status_code == 200, r.text
        state = c.get(f"/api/sessions/{sid}").json()
        assert state["attempt"]["status"] == "running"
        assert state["live"]["frames_received"] > 0 and state["live"]["fill"] == 0.5
        assert state["stats"]["step_time_p99_us"] == 90.0
        assert state["scene"] and state["scene"] == attempt["scene"]  # the worker's facts
    with hub.client("tutor") as c:
        assert c.post(f"/api/sessions/{sid}/pause").status_code == 200
        live = c.get("/api/sessions?live=true").json()
        assert sid in [a["session_id"] for a in live]
        assert c.post(f"/api/sessions/{sid}/dispense", json={}).status_code == 403
        assert c.post(f"/api/sessions/{sid}/resume").status_code == 200
    with hub.client("tutor2") as c:
        assert c.post(f"/api/sessions/{sid}/pause").status_code == 403
        assert sid not in [a["session_id"] for a in c.get("/api/sessions").json()]


def test_metrics(hub, attempt):
    import httpx

    text = httpx.get(f"{hub.base_url}/api/metrics").text
    assert "fillsim_live_sessions 1.0" in text
    assert 'fillsim_worker_tick_hz{worker="fake-1"} 1000.0' in text
    assert "fillsim_zenoh_messages_total" in text and "fillsim_websocket_viewers" in text


def test_end_records_scores_and_series(hub, attempt):
    sid = attempt["session_id"]
    time.sleep(0.5)  # some telemetry
    with hub.client("alice") as c:
        r = c.post(f"/api/sessions/{sid}/end")
        assert r.status_code == 200, r.text
        assert r.json()["data"]["scores"]["fill_fraction"] == 0.9
        assert c.post(f"/api/sessions/{sid}/pose", json={"position": [0, 0, 0]}
                      ).status_code == 409
        scores = c.get(f"/api/sessions/{sid}/scores").json()
        assert scores["fill"] == 0.9 and scores["voids"] == 0.02
        assert scores["band"] == "repair" and scores["max_force"] >= 1.0
        assert scores["data"]["items"][0]["name"] == "fill_fraction"
        # the worker's 'ended' event comes over zenoh, unordered with the end's reply
        deadline = time.monotonic() + 5.0
        while True:
            hub.app.state.store.writer.flush()
            series = c.get(f"/api/sessions/{sid}/series").json()
            kinds = [e["kind"] for e in series["events"]]
            if "ended" in kinds or time.monotonic() > deadline:
                break
            time.sleep(0.1)
        assert len(series["samples"]["t"]) > 10
        assert max(series["samples"]["force_magnitude"]) > 0
        assert kinds[0] == "started" and "dispense" in kinds and "ended" in kinds
        csv = c.get(f"/api/sessions/{sid}/series.csv")
        assert csv.headers["content-type"].startswith("text/csv")
        assert csv.text.splitlines()[0] == "t,px,py,pz,qx,qy,qz,qw,fx,fy,fz"
        progress = c.get(f"/api/reports/students/{hub.ids['alice']}").json()
        assert progress["attempts"][-1]["scores"]["fill_fraction"] == 0.9
    with hub.client("tutor") as c:
        report = c.get(f"/api/reports/cohorts/{hub.ids['cohort-A']}").json()
        dist = {d["name"]: d for d in report["scores"]}
        assert set(dist) == {"fill_fraction", "void_fraction"}  # the graded items only
        assert dist["fill_fraction"]["count"] == 1
        assert dist["void_fraction"]["max"] == 0.02
        alice = next(s for s in report["students"] if s["student"]["username"] == "alice")
        assert alice["last_band"] == "repair" and alice["bands"] == {"repair": 1}
        assert alice["common_band"] == "repair"
        assert report["students"][0]["student"]["username"] == "alice"  # needs attention
        assert "alice" in c.get(f"/api/reports/cohorts/{hub.ids['cohort-A']}/csv").text
    db = sqlite3.connect(hub.settings.db_path)
    try:
        status, = db.execute("SELECT status FROM attempts WHERE session_id=?",
                             (sid,)).fetchone()
        assert status == "ended"
        n, = db.execute("SELECT count(*) FROM samples s JOIN attempts a ON a.id=s.attempt_id "
                        "WHERE a.session_id=?", (sid,)).fetchone()
        assert n > 10
    finally:
        db.close()


def test_the_workers_late_end_messages_are_still_recorded(hub, worker):
    """The hub finishes an attempt from the end command's reply; the worker's last
    telemetry and its 'ended' event come over zenoh and may arrive after it: they belong
    to the record and are written, not refused as an unknown session's."""
    worker.late_end_s = 0.5
    try:
        with hub.client("alice") as c:
            r = c.post("/api/sessions", json={"exercise": "box_practice"})
            assert r.status_code == 201, r.text
            sid = r.json()["session_id"]
            time.sleep(0.4)
            assert c.post(f"/api/sessions/{sid}/dispense", json={}).status_code == 200
            time.sleep(0.3)
            assert c.post(f"/api/sessions/{sid}/end").status_code == 200
        time.sleep(1.5)  # the late messages arrive 0.5 s after the reply
        hub.app.state.store.writer.flush()
    finally:
        worker.late_end_s = 0.0
    published = worker.sessions[sid].samples_published
    db = sqlite3.connect(hub.settings.db_path)
    try:
        aid, status = db.execute("SELECT id, status FROM attempts WHERE session_id=?",
                                 (sid,)).fetchone()
        kinds = [k for k, in db.execute("SELECT kind FROM events WHERE attempt_id=? "
                                        "ORDER BY t, id", (aid,))]
        n, = db.execute("SELECT count(*) FROM samples WHERE attempt_id=?", (aid,)).fetchone()
    finally:
        db.close()
    assert status == "ended"
    refused = hub.app.state.hub.counters.snapshot()[1]
    assert kinds[0] == "started" and kinds[-1] == "ended", (kinds, refused)
    assert published > 10 and n == published, (n, published)
