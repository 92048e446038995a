"""The hub: worker directory, session placement and control, frame relay, recorder.

Everything here talks to workers only over zenoh, so one hub serves workers in this
process and on other hosts alike.
"""

from __future__ import annotations

import logging
import secrets
import threading
import time

import zenoh
from fillsim.schemas import wire
from fillsim.schemas.control import (
    EndReason,
    PauseReason,
    Reply,
    SessionCommand,
    SessionStats,
    StartSession,
    end_reason_text,
    pause_reason_text,
)
from fillsim.schemas.keys import session_key
from fillsim.server.hub.counters import HubCounters
from fillsim.server.hub.directory import WorkerDirectory
from fillsim.server.hub.errors import HubError, NotLive, NoWorker, StudentBusy, WorkerFailed
from fillsim.server.hub.note_signals import NoteSignals
from fillsim.server.hub.recorder import Recorder
from fillsim.server.hub.relay import FrameRelay
from fillsim.server.hub.replay import ReplayRegistry, ReplaySession, build_spec, recorded_scale
from fillsim.server.hub.rpc import GONE_ERRORS, RPC_ERRORS, make_client
from fillsim.server.hub.sessions import LiveSession, SessionRegistry
from fillsim.server.store import Store
from fillsim.server.store import attempts as attempt_queries

log = logging.getLogger(__name__)

__all__ = ["Hub", "HubError", "NoWorker", "NotLive", "StudentBusy", "WorkerFailed",
           "LiveSession", "ReplaySession"]

FORGET_AFTER_S = 120.0  # a finished session's last frame stays for late viewers
SUMMARY_WAIT_S = 5.0


class Hub:
    def __init__(self, session: zenoh.Session, lab: str, store: Store,
                 rpc_timeout_s: float = 5.0) -> None:
        self.session = session
        self.lab = lab
        self.store = store
        self.rpc_timeout_s = rpc_timeout_s
        self.counters = HubCounters()
        self.registry = SessionRegistry()
        self.replays = ReplayRegistry()
        self.directory = WorkerDirectory(session, lab, rpc_timeout_s)
        self.relay = FrameRelay(session, lab, self.counters)
        self.note_signals = NoteSignals()
        self.recorder = Recorder(session, lab, self.registry, store.writer, self.counters,
                                 self._on_final)

    def start(self) -> None:
        self.relay.start()
        self.recorder.start()
        self.directory.start()

    def close(self) -> None:
        self.directory.close()
        self.recorder.close()
        self.relay.close()
        for live in self.registry.all():
            self._drop_force_subscriber(live)

    # ------------------------------------------------------------ sessions

    def start_session(self, student_id: int, student_name: str, exercise_id: int,
                      exercise: str, *, one_per_student: bool = True
                      ) -> tuple[LiveSession, Reply]:
        """Place a new live session. With one_per_student (student accounts), StudentBusy
        when the student already holds one: a lab's slots are shared by its students."""
        if not one_per_student:
            return self._start_session(student_id, student_name, exercise_id, exercise)
        self.registry.claim_student(student_id)
        try:
            return self._start_session(student_id, student_name, exercise_id, exercise)
        finally:
            self.registry.release_student(student_id)

    def _start_session(self, student_id: int, student_name: str, exercise_id: int,
                       exercise: str) -> tuple[LiveSession, Reply]:
        entry = self.directory.place()
        if entry is None:
            raise NoWorker("no simulation worker with a free slot is online; try again later")
        # A letter first: an id starting with "-" would read as an option on a command line.
        session_id = "s" + secrets.token_urlsafe(12)
        token = secrets.token_bytes(16)
        with self.store.engine.begin() as conn:
            attempt_id = attempt_queries.create(conn, session_id, student_id, exercise_id,
                                                entry.worker_id)
        live = LiveSession(session_id, attempt_id, student_id, entry.worker_id, token, exercise)
        # Known before the worker answers: its first frames and events may come first.
        self.registry.add(live)
        self.relay.frames(session_id)
        request = StartSession(session_id=session_id, lab=self.lab, exercise=exercise,
                               student=student_name, token_hex=token.hex())
        try:
            reply = entry.client.start(request)
            error = None if reply.ok else (reply.error or "the worker refused the session")
        except RPC_ERRORS as exc:
            reply, error = None, str(exc)
        if error is not None:
            self.registry.pop(session_id)
            self.relay.forget(session_id)
            self.store.writer.finish_attempt(attempt_id, "failed", error[:200]).result(
                SUMMARY_WAIT_S)
            raise WorkerFailed(f"could not start the session: {error}")
        live.scene = dict(reply.data)
        live.started = True
        log.info("session %s (%s) placed on %s", session_id, exercise, entry.worker_id)
        return live, reply

    # ------------------------------------------------------------ replays

    def start_replay(self, attempt_row, *, start_at: float = 0.0,
                     paused: bool = False) -> ReplaySession:
        """Place a re-simulation of a recorded attempt on a worker (nothing is recorded)."""
        from fillsim.server.store import reports

        with self.store.engine.connect() as conn:
            samples, events = reports.recording(conn, attempt_row.id)
        try:
            spec = build_spec(attempt_row.session_id, samples, events, start_at=start_at,
                              start_paused=paused)
        except ValueError as exc:
            raise HubError(f"nothing to replay: {exc}") from exc
        entry = self.directory.place()
        if entry is None:
            raise NoWorker("no simulation worker with a free slot is online; try again later")
        session_id = "r" + secrets.token_urlsafe(12)
        replay = ReplaySession(session_id, attempt_row.session_id, attempt_row.id,
                               attempt_row.student_id, entry.worker_id,
                               attempt_row.exercise_name, secrets.token_bytes(16))
        for old in self.replays.add(replay):
            self.relay.forget(old)
        self.relay.frames(session_id)
        request = StartSession(session_id=session_id, lab=self.lab,
                               exercise=attempt_row.exercise_name,
                               student=f"replay of {attempt_row.session_id}",
                               token_hex=replay.token.hex(), scale=recorded_scale(events),
                               replay=spec)
        try:
            reply = entry.client.start(request)
            error = None if reply.ok else (reply.error or "the worker refused the replay")
        except RPC_ERRORS as exc:
            reply, error = None, str(exc)
        if error is not None:
            self.replays.pop(session_id)
            self.relay.forget(session_id)
            raise WorkerFailed(f"could not start the replay: {error}")
        replay.scene = dict(reply.data)
        log.info("replay %s of %s placed on %s", session_id, attempt_row.session_id,
                 entry.worker_id)
        return replay

    def replay(self, session_id: str) -> ReplaySession:
        replay = self.replays.get(session_id)
        if replay is None:
            raise NotLive(f"no replay {session_id}")
        return replay

    def replay_command(self, session_id: str, action: str, **fields) -> Reply:
        replay = self.replay(session_id)
        request = SessionCommand(session_id=session_id, action=action, **fields)
        try:
            return self._client(replay).command(request)
        except RPC_ERRORS as exc:
            raise WorkerFailed(str(exc)) from exc

    def live(self, session_id: str) -> LiveSession:
        live = self.registry.get(session_id)
        if live is None:
            raise NotLive(f"session {session_id} is not running")
        return live

    def _client(self, live: LiveSession | ReplaySession):
        entry = self.directory.get(live.worker_id)
        if entry is not None:
            return entry.client
        return make_client(self.session, self.lab, live.worker_id, self.rpc_timeout_s)

    def command(self, session_id: str, action: str, *, user_id: int | None = None,
                **fields) -> Reply:
        """One request to the session's worker; user_id: who asked (kept with a pause)."""
        live = self.live(session_id)
        request = SessionCommand(session_id=session_id, action=action, **fields)
        try:
            reply = self._client(live).command(request)
        except GONE_ERRORS as exc:
            if action == "end":  # nobody left to end it: record what we know
                self._finish(live, "interrupted", "worker did not answer the end", None)
            raise WorkerFailed(str(exc)) from exc
        except RPC_ERRORS as exc:
            raise WorkerFailed(str(exc)) from exc
        if reply.ok and action == "pause" and user_id is not None:
            live.paused_by_request(pause_reason_text(request.reason or PauseReason.COMMAND),
                                   user_id)
        elif reply.ok and action in ("resume", "reset"):
            live.resumed(by_request=True)
        if action == "end" and reply.ok:
            scores = reply.data.get("scores")
            status = str(reply.data.get("status", "ended"))
            self._finish(live, status if status in ("ended", "idle_ended") else "ended",
                         end_reason_text(request.reason or EndReason.COMMAND),
                         scores if isinstance(scores, dict) else None)
        return reply

    def _finish(self, live: LiveSession, status: str, reason: str, scores) -> None:
        self.store.writer.finish_attempt(live.attempt_id, status, reason, scores).result(
            SUMMARY_WAIT_S)
        self._on_final(live.session_id)

    def _on_final(self, session_id: str) -> None:
        live = self.registry.pop(session_id)
        if live is None:
            return
        # Not from inside a zenoh callback: undeclaring there can wait on that callback.
        threading.Thread(target=self._drop_force_subscriber, args=(live,), daemon=True).start()
        timer = threading.Timer(FORGET_AFTER_S, self.relay.forget, args=(session_id,))
        timer.daemon = True
        timer.start()

    def stats(self, live: LiveSession) -> SessionStats | None:
        entry = self.directory.get(live.worker_id)
        if entry is not None:
            for s in entry.stats:
                if s.session_id == live.session_id:
                    return s
        try:
            found = self._client(live).stats(live.session_id)
        except (*RPC_ERRORS, ValueError):
            return None
        return next((s for s in found if s.session_id == live.session_id), None)

    def static(self, session_id: str) -> bytes:
        view = self.relay.frames(session_id)
        if view.static is None:
            live = self.replays.get(session_id) or self.live(session_id)
            try:
                raw = self._client(live).static(session_id)
                wire.decode_static(raw)  # a viewer never gets bytes we could not read
            except (*RPC_ERRORS, wire.WireError) as exc:
                raise WorkerFailed(f"no static scene for {session_id}: {exc}") from exc
            view.static = raw
        return view.static

    # ------------------------------------------------------------ browser drive

    def drive(self, session_id: str, position, quaternion, buttons: int = 0,
              wait_s: float = 0.1) -> tuple[int, wire.Force | None]:
        """Publish one pose with the session's token; wait briefly for its force."""
        live = self.live(session_id)
        self._ensure_force_subscriber(live)
        with live.force_cond:
            seq = live.next_seq()
        payload = wire.encode_pose(seq, time.monotonic_ns(), live.token, position, quaternion,
                                   buttons)
        self.session.put(
            session_key(self.lab, session_id, "pose"), payload,
            priority=zenoh.Priority.REAL_TIME, express=True,
            congestion_control=zenoh.CongestionControl.DROP,
        )
        self.counters.poses_sent += 1
        deadline = time.monotonic() + wait_s
        with live.force_cond:
            while True:
                force = live.last_force
                if force is not None and force.answers_seq == seq:
                    return seq, force
                left = deadline - time.monotonic()
                if left <= 0:
                    return seq, None
                live.force_cond.wait(left)

    def _ensure_force_subscriber(self, live: LiveSession) -> None:
        with live.force_cond:
            if live.force_subscriber is not None:
                return

            def on_force(sample: zenoh.Sample) -> None:
                self.counters.message("force")
                try:
                    force = wire.decode_force(sample.payload.to_bytes())
                except wire.WireError as exc:
                    self.counters.refuse(f"force_{exc.reason}")
                    return
                with live.force_cond:
                    live.last_force = force
                    live.force_cond.notify_all()

            live.force_subscriber = self.session.declare_subscriber(
                session_key(self.lab, live.session_id, "force"), on_force
            )

    def _drop_force_subscriber(self, live: LiveSession) -> None:
        sub, live.force_subscriber = live.force_subscriber, None
        if sub is not None:
            try:
                sub.undeclare()
            except Exception:  # already closed with the session
                pass
