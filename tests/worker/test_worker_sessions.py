"""Sessions start, pause, reset and end without disturbing each other; idle sessions end."""

from __future__ import annotations

import time

import numpy as np
import pytest
from fillsim.schemas import wire
from fillsim.schemas.control import SessionCommand, SessionStatus
from worker_testkit import SCALE, make_worker, wait_for


def _stats(client, sid):
    return client.stats(sid)[0]


def _cmd(client, sid, action, **kw):
    return client.command(SessionCommand(session_id=sid, action=action, **kw))


def test_pause_reset_end_leave_the_other_session_alone(client, open_driver):
    a = open_driver(client)
    b = open_driver(client)
    wait_for(lambda: min(_stats(client, x.sid).sim_time for x in (a, b)) > 0.02)

    assert _cmd(client, a.sid, "pause").ok
    t_a = _stats(client, a.sid).sim_time
    t_b = _stats(client, b.sid).sim_time
    time.sleep(0.4)
    sa, sb = _stats(client, a.sid), _stats(client, b.sid)
    assert sa.status is SessionStatus.PAUSED and sa.sim_time == pytest.approx(t_a)
    assert sb.status is SessionStatus.RUNNING and sb.sim_time > t_b + 0.01
    seq, _ = a.send()
    assert a.force_for(seq).flags & wire.FORCE_PAUSED  # a paused session still answers
    seq, _ = b.send()
    assert not b.force_for(seq).flags & wire.FORCE_PAUSED

    assert _cmd(client, a.sid, "resume").ok
    wait_for(lambda: _stats(client, a.sid).sim_time > t_a + 0.01)

    t_a = _stats(client, a.sid).sim_time
    t_b = _stats(client, b.sid).sim_time
    assert _cmd(client, b.sid, "reset").ok
    wait_for(lambda: "reset" in b.ch.event_kinds())
    assert _stats(client, b.sid).sim_time < t_b  # rebuilt: simulated time starts again
    assert _stats(client, a.sid).sim_time >= t_a  # untouched

    reply = _cmd(client, a.sid, "end")
    assert reply.ok and reply.data["status"] == "ended"
    assert isinstance(reply.data["scores"], dict) and reply.data["scores"]
    wait_for(lambda: "ended" in a.ch.event_kinds())
    ended = [e for e in a.ch.events if e.kind == "ended"][0]
    assert ended.data["status"] == "ended" and ended.data["scores"] == reply.data["scores"]
    seq, _ = a.send()
    assert a.force_for(seq).flags & wire.FORCE_ENDED
    t_b = _stats(client, b.sid).sim_time
    wait_for(lambda: _stats(client, b.sid).sim_time > t_b + 0.01)
    assert _stats(client, b.sid).status is SessionStatus.RUNNING
    assert not _cmd(client, a.sid, "pause").ok  # an ended session takes no commands
    kinds = a.ch.event_kinds()
    assert kinds[:1] == ["started"] and "paused" in kinds and "resumed" in kinds


def test_dispense_survives_pause_and_shows_in_frames(client, open_driver):
    d = open_driver(client)
    reply = _cmd(client, d.sid, "dispense")
    assert reply.ok, reply.error
    increment = reply.data["increment"]
    assert increment >= 1

    def keyframe_with_filling():
        frames = [f for f in list(d.ch.frames) if f.flags & wire.FRAME_KEYFRAME and len(f.indices)]
        return frames[-1] if frames else None

    frame = wait_for(keyframe_with_filling, timeout=5.0)
    n_before = len(frame.indices)
    assert set((frame.state & wire.FRAME_STATE_INCREMENT_MASK).tolist()) == {increment}
    assert np.all(frame.positions >= frame.bounds_lo - 1e-6)
    assert np.all(frame.positions <= frame.bounds_hi + 1e-6)
    assert frame.n_slots > int(frame.indices.max())
    cure = _cmd(client, d.sid, "cure", light_position=(0.0, 0.0, 0.006),
                light_direction=(0.0, 0.0, -1.0))
    assert cure.ok, cure.error
    wait_for(lambda: "cure" in d.ch.event_kinds())
    assert _cmd(client, d.sid, "pause").ok
    assert not _cmd(client, d.sid, "dispense").ok  # paused: resume first
    assert _cmd(client, d.sid, "resume").ok
    count = len(d.ch.frames)
    wait_for(lambda: any(f.flags & wire.FRAME_KEYFRAME for f in list(d.ch.frames)[count:]))
    after = [f for f in list(d.ch.frames)[count:] if f.flags & wire.FRAME_KEYFRAME][0]
    assert len(after.indices) == n_before  # parked and restored with every particle
    deltas = [f for f in d.ch.frames if not f.flags & wire.FRAME_KEYFRAME]
    # Between keyframes only changed particles (settling ones move by more than the
    # 0.2 um quantum, so they may all be listed; still never more than there are).
    assert deltas and all(set(f.indices.tolist()) <= set(after.indices.tolist())
                          for f in deltas)


def test_telemetry_events_and_static(client, open_driver):
    d = open_driver(client)
    for _ in range(50):
        d.send()
        time.sleep(0.005)
    wait_for(lambda: len(d.ch.telemetry) >= 2, timeout=10.0)
    samples = [s for batch in d.ch.telemetry for s in batch.samples]
    ts = np.array([s.t for s in samples])
    assert np.all(np.diff(ts) >= 0.0099)  # 100 Hz of simulated time, never faster
    assert "started" in d.ch.event_kinds()
    st = wire.decode_static(client.static(d.sid))
    assert len(st.wall_positions) > 0 and len(st.vertices) > 0 and len(st.faces) > 0
    assert np.all(st.bounds_lo < st.bounds_hi)
    listed = {s.session_id for s in client.list().sessions}
    assert d.sid in listed
    cap = client.capacity()
    assert cap.live_sessions >= 1 and cap.device == "cpu" and not cap.is_gpu


def test_rpc_errors_are_clear(client, hub_z, open_driver):
    from fillsim.server.worker import WorkerClient, WorkerRpcError, WorkerUnavailable

    live_before = client.capacity().live_sessions
    reply = _cmd(client, "no-such-session", "pause")
    assert not reply.ok and "no session" in reply.error
    with pytest.raises(WorkerRpcError):
        client.stats("no-such-session")
    with pytest.raises(WorkerRpcError):
        client.static("no-such-session")
    with pytest.raises(WorkerRpcError, match="needs dt"):
        open_driver(client, scale=1.0)  # particles too fine for this worker's 250 us step
    assert client.capacity().live_sessions == live_before
    ghost = WorkerClient(hub_z, client.lab, "ghost-worker", timeout_s=0.5)
    t0 = time.monotonic()
    with pytest.raises(WorkerUnavailable):
        ghost.capacity()
    assert time.monotonic() - t0 < 2.0


def test_idle_session_is_paused_then_ended(endpoint, hub_z, open_driver):
    from fillsim.server.worker import WorkerClient

    worker, z = make_worker(endpoint, "w-idle", idle_pause_after_s=0.8, idle_end_after_s=1.6,
                            disconnect_after_s=0.3)
    try:
        client = WorkerClient(hub_z, worker.lab, worker.worker_id)
        d = open_driver(client)
        for _ in range(20):
            d.send()
            time.sleep(0.005)
        wait_for(lambda: "disconnect" in d.ch.event_kinds(), timeout=5.0)
        seq, _ = d.send()  # back within the idle time: reconnect
        d.force_for(seq)
        wait_for(lambda: "reconnect" in d.ch.event_kinds(), timeout=5.0)
        wait_for(lambda: _stats(client, d.sid).status is SessionStatus.PAUSED, timeout=5.0)
        wait_for(lambda: _stats(client, d.sid).status is SessionStatus.IDLE_ENDED, timeout=5.0)
        wait_for(lambda: "ended" in d.ch.event_kinds())
        paused = [e for e in d.ch.events if e.kind == "paused"][0]
        ended = [e for e in d.ch.events if e.kind == "ended"][0]
        assert paused.data["reason"] == "idle"
        assert ended.data["status"] == "idle_ended" and ended.data["reason"] == "idle"
    finally:
        worker.close()
        z.close()


def test_a_pose_resumes_an_idle_pause_but_not_a_requested_one(endpoint, hub_z, open_driver):
    """The worker's own pause (no input) lifts with the next pose; a tutor's pause asked
    for while it was idle-paused holds against poses until a request resumes it."""
    from fillsim.server.worker import WorkerClient

    worker, z = make_worker(endpoint, "w-hold", idle_pause_after_s=0.5, idle_end_after_s=60.0)
    try:
        client = WorkerClient(hub_z, worker.lab, worker.worker_id)
        d = open_driver(client)
        d.send()
        wait_for(lambda: _stats(client, d.sid).status is SessionStatus.PAUSED, timeout=5.0)
        d.force_for(d.send()[0])
        wait_for(lambda: _stats(client, d.sid).status is SessionStatus.RUNNING, timeout=5.0)
        resumed = [e for e in d.ch.events if e.kind == "resumed"]
        assert resumed and resumed[0].data["reason"] == "pose"

        wait_for(lambda: _stats(client, d.sid).status is SessionStatus.PAUSED, timeout=5.0)
        assert _cmd(client, d.sid, "pause", reason="paused by tutor 'kim'").ok
        wait_for(lambda: [e.data["reason"] for e in d.ch.events if e.kind == "paused"][-1:]
                 == ["paused by tutor 'kim'"])
        for _ in range(10):
            seq, _ = d.send()
            assert d.force_for(seq).flags & wire.FORCE_PAUSED
            time.sleep(0.02)
        assert _stats(client, d.sid).status is SessionStatus.PAUSED
        assert _cmd(client, d.sid, "resume", reason="resumed by tutor 'kim'").ok
        assert _stats(client, d.sid).status is SessionStatus.RUNNING
        wait_for(lambda: [e.data["reason"] for e in d.ch.events if e.kind == "resumed"][-1:]
                 == ["resumed by tutor 'kim'"])
    finally:
        worker.close()
        z.close()


def test_a_requested_pause_outlasts_the_idle_limit_until_its_own(endpoint, hub_z, open_driver):
    """A tutor's pause with no poses coming (a browser-driven student) is not idleness: it
    holds past idle_end_after_s and ends only held_pause_end_after_s after the last pause
    request, as held_pause."""
    from fillsim.server.worker import WorkerClient

    worker, z = make_worker(endpoint, "w-held", idle_pause_after_s=0.3, idle_end_after_s=0.6,
                            held_pause_end_after_s=2.5)
    try:
        client = WorkerClient(hub_z, worker.lab, worker.worker_id)
        d = open_driver(client)
        d.force_for(d.send()[0])
        assert _cmd(client, d.sid, "pause", reason="paused by tutor 'kim'").ok
        time.sleep(1.2)  # twice the idle end, no poses
        assert _cmd(client, d.sid, "pause", reason="paused by tutor 'kim'").ok  # asked again
        asked = time.monotonic()
        time.sleep(1.2)
        assert _stats(client, d.sid).status is SessionStatus.PAUSED
        wait_for(lambda: _stats(client, d.sid).status is SessionStatus.IDLE_ENDED, timeout=5.0)
        assert time.monotonic() - asked >= 2.5
        wait_for(lambda: "ended" in d.ch.event_kinds())
        ended = [e for e in d.ch.events if e.kind == "ended"][0]
        assert ended.data["status"] == "idle_ended" and ended.data["reason"] == "held_pause"
    finally:
        worker.close()
        z.close()


def test_time_limit_ends_the_attempt_and_a_full_worker_refuses(endpoint, hub_z, open_driver):
    from fillsim.server.worker import WorkerClient, WorkerRpcError
    from fillsim.server.worker.exercise_backend import ExerciseLayerBackend

    class ShortAttempts(ExerciseLayerBackend):
        """The real exercise with a 1.5 s time limit."""

        def build(self, exercise, scale):
            bp = super().build(exercise, scale)
            bp.time_limit_s = 1.5
            return bp

    worker, z = make_worker(endpoint, "w-short", backend=ShortAttempts(), max_sessions=1)
    try:
        client = WorkerClient(hub_z, worker.lab, worker.worker_id)
        d = open_driver(client)
        with pytest.raises(WorkerRpcError, match="full"):
            open_driver(client)
        assert client.capacity().live_sessions == 1
        wait_for(lambda: "ended" in d.ch.event_kinds(), timeout=10.0)
        ended = [e for e in d.ch.events if e.kind == "ended"][0]
        assert ended.data["status"] == "ended" and ended.data["reason"] == "time_limit"
        assert ended.data["scores"]["time_limit_s"] > 0
        # the student had the whole limit in simulated time, however slow the worker ran
        assert ended.data["sim_time"] >= 1.5 - 0.011
        print(f"\nsim {ended.data['sim_time']:.3f} s in {ended.data['wall_time']:.3f} s of wall")
        assert _stats(client, d.sid).status is SessionStatus.ENDED
        frames = [f for f in d.ch.frames if f.flags & wire.FRAME_ENDED]
        assert frames and frames[-1].time_left == 0.0
        open_driver(client)  # the slot is free again
    finally:
        worker.close()
        z.close()


def test_a_worker_in_the_scene_blocks_shape_steps_sessions_and_refuses_too_large_scenes(
        endpoint, hub_z, open_driver):
    """A lab admin's FILLSIM_SOLVER_SHAPE=blocks: sessions run with whole steps in one
    launch; where the admin's default scale makes scenes larger than scene blocks step
    (box_practice at 3x: 8 777 slots), a start is refused with that reason and the running
    session goes on."""
    from fillsim.server.worker import WorkerClient, WorkerRpcError

    worker, z = make_worker(endpoint, "w-blocks", solver_shape="blocks", max_sessions=2,
                            scale=3.0)
    try:
        client = WorkerClient(hub_z, worker.lab, worker.worker_id)
        d = open_driver(client, scale=SCALE)
        assert worker.loop.solver.scene_blocks is True
        with pytest.raises(WorkerRpcError, match="scenes of up to 8192 slots"):
            open_driver(client)  # the worker's default scale
        assert client.capacity().live_sessions == 1
        for _ in range(3):
            seq, t_ns = d.send()
            f = d.force_for(seq, timeout=10.0)
            assert f.t_client_ns == t_ns and np.all(np.isfinite(f.force))
    finally:
        worker.close()
        z.close()
