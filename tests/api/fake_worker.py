"""A stand-in simulation worker that speaks the hub-worker contract over real zenoh.

Liveliness token, the rpc queryables (capacity, start, command, stats, list, static),
FORCE answers to POSEs that carry the session's token, FRAMEs at 60 Hz (keyframe every
second), telemetry batches and events. No physics: the hub is what these tests test.
"""

from __future__ import annotations

import json
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import zenoh
from fillsim.schemas import wire
from fillsim.schemas.control import (
    Reply,
    SessionCommand,
    SessionEvent,
    SessionStats,
    StartSession,
    StatsReply,
    TelemetryBatch,
    TelemetrySample,
    WorkerCapacity,
)
from fillsim.schemas.keys import session_key, worker_rpc_key, worker_token_key

N_PARTICLES = 200
LO = np.array([-0.01, -0.01, 0.0], np.float32)
HI = np.array([0.01, 0.01, 0.02], np.float32)
SURFACE_Z = 0.01  # m; below it the "material" pushes the tool up
STIFFNESS = 200.0  # N/m


@dataclass
class FakeSession:
    request: StartSession
    token: bytes
    status: str = "running"
    sim_time: float = 0.0
    position: np.ndarray = field(default_factory=lambda: np.zeros(3, np.float32))
    poses: int = 0
    refused: int = 0
    frame_seq: int = 0
    force_seq: int = 0
    last_key: float = 0.0
    samples: list = field(default_factory=list)
    samples_published: int = 0
    max_force: float = 0.0


class FakeWorker:
    def __init__(self, session: zenoh.Session, lab: str, worker_id: str,
                 max_sessions: int = 4) -> None:
        self.z = session
        self.lab = lab
        self.worker_id = worker_id
        self.max_sessions = max_sessions
        # > 0: an end's last telemetry and its 'ended' event go out this long after the
        # reply (zenoh gives no order between a query's reply and a put).
        self.late_end_s = 0.0
        self.sessions: dict[str, FakeSession] = {}
        self.lock = threading.Lock()
        self._decls: list = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def start(self) -> FakeWorker:
        for verb in ("capacity", "start", "command", "stats", "list", "static"):
            handler = getattr(self, f"_rpc_{verb}")
            self._decls.append(self.z.declare_queryable(
                worker_rpc_key(self.lab, self.worker_id, verb), self._wrap(handler)))
        self._decls.append(self.z.declare_subscriber(
            f"fillsim/{self.lab}/session/*/pose", self._on_pose))
        self._thread.start()
        self._decls.append(self.z.liveliness().declare_token(
            worker_token_key(self.lab, self.worker_id)))
        return self

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        for d in reversed(self._decls):
            try:
                d.undeclare()
            except Exception:
                pass

    # ------------------------------------------------------------ rpc

    def _wrap(self, handler):
        def on_query(query: zenoh.Query) -> None:
            body = query.payload.to_bytes() if query.payload is not None else b""
            try:
                out = handler(json.loads(body) if body else None)
            except Exception as exc:  # a refusal, as the contract's reply_err
                query.reply_err(Reply(ok=False, error=str(exc)).model_dump_json())
                return
            query.reply(query.key_expr, out if isinstance(out, bytes) else out.encode())
        return on_query

    def _rpc_capacity(self, _body) -> str:
        with self.lock:
            live = sum(1 for s in self.sessions.values() if s.status == "running")
        return WorkerCapacity(worker_id=self.worker_id, device="cpu", is_gpu=False,
                              max_sessions=self.max_sessions, live_sessions=live,
                              tick_hz=1000.0, load=0.1 * live).model_dump_json()

    def _rpc_start(self, body) -> str:
        req = StartSession.model_validate(body)
        with self.lock:
            if sum(1 for s in self.sessions.values() if s.status == "running") \
                    >= self.max_sessions:
                return Reply(ok=False, error="worker full").model_dump_json()
            self.sessions[req.session_id] = FakeSession(req, bytes.fromhex(req.token_hex))
        self._event(req.session_id, "started", 0.0, {"exercise": req.exercise})
        return Reply(ok=True, data={"n_particles": N_PARTICLES}).model_dump_json()

    def _scores(self, s: FakeSession) -> dict:
        # The shape of fillsim.schemas.scores.Scores, trimmed to what the hub reads.
        return {"fill_fraction": 0.9, "voids": {"count": 1, "total_volume_m3": 1e-10},
                "overfill_volume_m3": 1e-9,
                "condensation": {"peak_force_n": s.max_force, "excessive_events": 0},
                "items": [{"name": "fill_fraction", "value": 0.9, "band": "repair"},
                          {"name": "void_fraction", "value": 0.02, "band": "repair"}],
                "overall": "repair"}

    def _rpc_command(self, body) -> str:
        cmd = SessionCommand.model_validate(body)
        s = self.sessions.get(cmd.session_id)
        if s is None or s.status not in ("running", "paused"):
            raise ValueError(f"unknown session {cmd.session_id}")
        data: dict = {}
        if cmd.action == "pause":
            s.status = "paused"
            self._event(cmd.session_id, "paused", s.sim_time, {"reason": cmd.reason or "command"})
        elif cmd.action == "resume":
            s.status = "running"
            self._event(cmd.session_id, "resumed", s.sim_time, {"reason": cmd.reason or "command"})
        elif cmd.action == "reset":  # a fresh scene, running
            s.status = "running"
            self._event(cmd.session_id, "reset", s.sim_time, {})
        elif cmd.action == "dispense":
            self._event(cmd.session_id, "dispense", s.sim_time, {"increment": 1})
            data = {"increment": 1}
        elif cmd.action == "cure":
            self._event(cmd.session_id, "cure", s.sim_time, {})
        elif cmd.action == "end":
            s.status = "ended"
            scores = self._scores(s)
            ended = {"status": "ended", "reason": cmd.reason or "command", "scores": scores}

            def last_words(t=s.sim_time) -> None:
                self._flush_telemetry(s)
                self._event(cmd.session_id, "ended", t, ended)

            if self.late_end_s > 0:
                threading.Timer(self.late_end_s, last_words).start()
            else:
                last_words()
            data = {"status": "ended", "scores": scores}
        return Reply(ok=True, data=data).model_dump_json()

    def _rpc_stats(self, body) -> str:
        with self.lock:
            stats = [SessionStats(session_id=sid, status=s.status, sim_time=s.sim_time,
                                  ticks=s.poses, missed_ticks=0, step_time_p50_us=50.0,
                                  step_time_p99_us=90.0, poses_received=s.poses,
                                  poses_refused={"bad_token": s.refused} if s.refused else {})
                     for sid, s in self.sessions.items()
                     if not body or not body.get("session_id") or sid == body["session_id"]]
        return StatsReply(worker_id=self.worker_id, sessions=stats).model_dump_json()

    def _rpc_list(self, _body) -> str:
        return json.dumps({"worker_id": self.worker_id, "sessions": []})

    def _rpc_static(self, body) -> bytes:
        if body["session_id"] not in self.sessions:
            raise ValueError("unknown session")
        wall = np.stack(np.meshgrid(np.linspace(-0.01, 0.01, 5), np.linspace(-0.01, 0.01, 5),
                                    [0.0]), -1).reshape(-1, 3)
        verts = np.array([[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0]], np.float32)
        return wire.encode_static(1, bounds_lo=LO, bounds_hi=HI, wall_positions=wall,
                                  vertices=verts, faces=np.array([[0, 1, 2]]))

    # ------------------------------------------------------------ poses and streams

    def _on_pose(self, sample: zenoh.Sample) -> None:
        sid = str(sample.key_expr).split("/")[3]
        s = self.sessions.get(sid)
        if s is None:
            return
        try:
            pose = wire.decode_pose(sample.payload.to_bytes())
        except wire.WireError:
            s.refused += 1
            return
        if pose.token != s.token:
            s.refused += 1
            return
        s.poses += 1
        s.position = pose.position
        depth = max(0.0, SURFACE_Z - float(pose.position[2]))
        force = (0.0, 0.0, STIFFNESS * depth)
        s.max_force = max(s.max_force, force[2])
        s.force_seq += 1
        flags = wire.FORCE_ENDED if s.status == "ended" else 0
        self.z.put(session_key(self.lab, sid, "force"), wire.encode_force(
            s.force_seq, pose.seq, pose.t_ns, force, flags=flags, stiffness=STIFFNESS,
            penetration=depth, contact_normal=(0, 0, 1), proxy_position=pose.position))

    def pause_by_itself(self, sid: str) -> None:
        """What a real worker does when no pose came for its idle time: pause, and say so."""
        with self.lock:
            s = self.sessions[sid]
            s.status = "paused"
        self._event(sid, "paused", s.sim_time, {"reason": "idle"})

    def resume_by_pose(self, sid: str) -> None:
        """A real worker's answer to a pose after an idle pause: it runs again."""
        with self.lock:
            s = self.sessions[sid]
            s.status = "running"
        self._event(sid, "resumed", s.sim_time, {"reason": "pose"})

    def end_by_itself(self, sid: str, reason: str) -> None:
        """What a real worker does at a time limit or the idle limit: end the session and
        say so in its 'ended' event, with no request from the hub."""
        with self.lock:
            s = self.sessions[sid]
            s.status = "ended"
            data = {"status": "ended", "reason": reason, "scores": self._scores(s)}
            self._flush_telemetry(s)
        self._event(sid, "ended", s.sim_time, data)

    def _event(self, sid: str, kind: str, t: float, data: dict) -> None:
        self.z.put(session_key(self.lab, sid, "event"),
                   SessionEvent(session_id=sid, kind=kind, t=t, data=data).model_dump_json())

    def _flush_telemetry(self, s: FakeSession) -> None:
        if s.samples:
            batch = TelemetryBatch(session_id=s.request.session_id, samples=s.samples)
            s.samples = []
            s.samples_published += len(batch.samples)
            self.z.put(session_key(self.lab, s.request.session_id, "telemetry"),
                       batch.model_dump_json())

    def _loop(self) -> None:
        period = 1 / 60
        last_telemetry = time.monotonic()
        while not self._stop.is_set():
            t0 = time.monotonic()
            with self.lock:
                live = [s for s in self.sessions.values() if s.status in ("running", "paused")]
            for s in live:
                if s.status == "running":
                    for _ in range(2):  # 100 Hz samples of a 60 Hz loop, roughly
                        s.sim_time += 0.01
                        f = STIFFNESS * max(0.0, SURFACE_Z - float(s.position[2]))
                        s.samples.append(TelemetrySample(
                            t=s.sim_time, position=tuple(float(x) for x in s.position),
                            quaternion=(0.0, 0.0, 0.0, 1.0), force=(0.0, 0.0, f)))
                self._frame(s, t0)
            if t0 - last_telemetry >= 0.1:
                last_telemetry = t0
                for s in live:
                    self._flush_telemetry(s)
            self._stop.wait(max(0.0, period - (time.monotonic() - t0)))

    def _frame(self, s: FakeSession, now: float) -> None:
        key = now - s.last_key >= 1.0
        if key:
            s.last_key = now
            idx = np.arange(N_PARTICLES, dtype=np.uint32)
        else:  # a few particles move each frame
            idx = np.arange(s.frame_seq % 10, N_PARTICLES, 10, dtype=np.uint32)
        phase = s.sim_time
        pos = np.stack([0.005 * np.cos(idx * 0.1 + phase), 0.005 * np.sin(idx * 0.1 + phase),
                        np.full(len(idx), 0.005)], -1)
        s.frame_seq += 1
        flags = (wire.FRAME_KEYFRAME if key else 0) | (
            wire.FRAME_PAUSED if s.status == "paused" else 0)
        self.z.put(session_key(self.lab, s.request.session_id, "frame"), wire.encode_frame(
            s.frame_seq, sim_time=s.sim_time, bounds_lo=LO, bounds_hi=HI, indices=idx,
            quantised=wire.quantise(pos, LO, HI), state=np.ones(len(idx), np.uint8),
            n_slots=N_PARTICLES, tool_position=s.position, fill=0.5, time_left=100.0,
            flags=flags))
