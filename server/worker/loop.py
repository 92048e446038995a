"""The real-time loop: one thread, one solver step() per tick for every running session.

Each tick: take the latest pose of every session (the subscriber stored it), move each
running session's tool toward its pose by at most what the tool can travel in a tick,
step all scenes together, read all of them with one copy, answer each new pose with a
FORCE, then do the low-rate work whose time has come (frames, telemetry, scores,
idle/disconnect checks). Commands from the rpc thread run between ticks, so the solver
is only ever touched by this thread. When the step is slower than the tick (Warp on a
CPU), ticks run back to back and the deadlines missed are counted (stats.DeadlineClock).
"""

from __future__ import annotations

import concurrent.futures
import logging
import queue
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from fillsim.schemas import wire
from fillsim.schemas.control import (
    EndReason,
    PauseReason,
    SessionCommand,
    SessionEvent,
    SessionStatus,
)

from .frames import KIND_WALL, FrameExtras
from .intake import ReceivedPose, Refusal, clamp_pose
from .outbox import Outbox
from .scoring import Scorer, frame_fields, score_interval
from .session import LiveSession
from .settings import WorkerSettings
from .stats import DeadlineClock, StepTimes

log = logging.getLogger(__name__)

IDLE_WAIT_S = 0.01  # with no session at all the loop waits for commands this long


def _seq_after(a: int, b: int) -> bool:
    """a is later than b in u32 sequence space (wraps around)."""
    return 0 < ((a - b) & 0xFFFFFFFF) < 0x80000000


class SimLoop:
    def __init__(self, settings: WorkerSettings, make_solver: Callable[[], Any],
                 blowup_type: type[BaseException]) -> None:
        self.settings = settings
        self._make_solver = make_solver
        self._blowup = blowup_type
        self.solver: Any = None
        self.sessions: dict[str, LiveSession] = {}  # written by this thread only
        self.clock = DeadlineClock(settings.period_s)
        self.step_times = StepTimes(settings.stats_window)
        self.outbox = Outbox()
        self.scorer = Scorer()
        self._commands: queue.Queue[tuple[Callable[[], Any], concurrent.futures.Future]] = (
            queue.Queue())
        self._stop = threading.Event()
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._run, name="fillsim-rt-loop", daemon=True)
        self._start_error: BaseException | None = None
        self._last_frame: dict[str, float] = {}
        self._last_score: dict[str, float] = {}
        self._last_tick_wall = time.perf_counter()
        self.on_tick_error: Callable[[BaseException], None] | None = None
        self.lifecycle: Any = None  # set by the worker: end/pause/fail actions (lifecycle.py)

    # ------------------------------------------------------------------ threads
    def start(self, timeout: float | None = None) -> None:
        self.outbox.start()
        self.scorer.start()
        self._thread.start()
        if not self._ready.wait(timeout):
            raise TimeoutError("the real-time loop did not come up")
        if self._start_error is not None:
            raise RuntimeError("the real-time loop failed to start") from self._start_error

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=30.0)
        self.scorer.close()
        self.outbox.flush()
        self.outbox.close()

    def submit(self, fn: Callable[[], Any], timeout: float | None = None) -> Any:
        """Run fn on the loop thread between ticks and return its result (or raise)."""
        if threading.current_thread() is self._thread:
            return fn()
        fut: concurrent.futures.Future = concurrent.futures.Future()
        self._commands.put((fn, fut))
        return fut.result(timeout=timeout)

    def _drain_commands(self, wait: float = 0.0) -> None:
        try:
            item = self._commands.get(timeout=wait) if wait > 0 else self._commands.get_nowait()
        except queue.Empty:
            return
        while True:
            fn, fut = item
            if fut.set_running_or_notify_cancel():
                try:
                    fut.set_result(fn())
                except BaseException as exc:  # noqa: BLE001 - handed to the caller
                    fut.set_exception(exc)
            try:
                item = self._commands.get_nowait()
            except queue.Empty:
                return

    def _run(self) -> None:
        try:
            self.solver = self._make_solver()
        except BaseException as exc:  # noqa: BLE001 - reported by start()
            self._start_error = exc
            self._ready.set()
            return
        self._ready.set()
        self.clock.restart(time.perf_counter())
        while not self._stop.is_set():
            if not self.sessions:
                self._drain_commands(wait=IDLE_WAIT_S)
                self.clock.restart(time.perf_counter())
                continue
            self._drain_commands()
            tick_start = time.perf_counter()
            try:
                self.tick(tick_start)
            except Exception as exc:  # noqa: BLE001 - one bad tick must not stop all sessions
                log.exception("tick failed")
                if self.on_tick_error is not None:
                    self.on_tick_error(exc)
            missed, sleep = self.clock.finish(time.perf_counter())
            if missed:
                for s in self.sessions.values():
                    if s.status is SessionStatus.RUNNING:
                        s.missed += missed
            if sleep > 0.0:
                time.sleep(sleep)  # never spin: a spinning thread holds the GIL from zenoh

    # ------------------------------------------------------------------ device buttons
    def _device_buttons(self, s: LiveSession, buttons: int) -> None:
        """A press of the stylus' primary button dispenses, of the secondary one cures:
        the student's hand stays on the device. Presses (rising edges) act once."""
        pressed = buttons & ~s.buttons
        s.buttons = buttons
        for bit, action in ((wire.BUTTON_PRIMARY, "dispense"), (wire.BUTTON_SECONDARY, "cure")):
            if pressed & bit:
                reply = self.lifecycle.command(SessionCommand(session_id=s.session_id,
                                                              action=action))
                if not reply.ok:
                    log.info("session %s: %s by button refused: %s", s.session_id, action,
                             reply.error)

    # ------------------------------------------------------------------ one tick
    def tick(self, wall: float) -> None:
        now_ns = time.monotonic_ns()
        running: list[LiveSession] = []
        fresh: dict[str, ReceivedPose] = {}
        late_refusals: list[tuple[LiveSession, Refusal]] = []
        for s in list(self.sessions.values()):
            pose, refused = s.slot.take()
            if refused is not None:
                # Answers go out in seq order: a refusal newer than the accepted pose waits
                # until that pose has been answered.
                if pose is not None and _seq_after(refused.seq or 0, pose.pose.seq):
                    late_refusals.append((s, refused))
                else:
                    self._answer_refused(s, refused)
            if pose is not None:
                if s.status is SessionStatus.PAUSED and s.pause_reason == PauseReason.IDLE:
                    self.lifecycle.resume(s, reason=PauseReason.POSE)
                if s.status is SessionStatus.RUNNING:
                    fresh[s.session_id] = pose
                    if s.disconnected:
                        s.disconnected = False
                        self.event(s, "reconnect", {"after_s": s.pose_age_s(now_ns)})
                else:
                    self._answer_inactive(s, pose)
            if s.status is SessionStatus.RUNNING:
                running.append(s)
        clamped: set[str] = set()
        for s in list(running):
            if s.replay is not None:
                fresh.pop(s.session_id, None)  # a replay follows its recording, not poses
                self._replay_events(s)
                if s.status is not SessionStatus.RUNNING:
                    running.remove(s)
                    continue
        for s in running:
            rp = fresh.get(s.session_id)
            if s.replay is not None:
                target = s.replay.pose_at(s.replay_time + self.settings.period_s)
                if target is not None:
                    s.target_position, s.target_quaternion = target
            if rp is not None:
                s.target_position = rp.pose.position
                s.target_quaternion = rp.pose.quaternion
                self._device_buttons(s, rp.pose.buttons)
            pos, quat, was_clamped = clamp_pose(
                s.view.tool_position, s.view.tool_quaternion, s.target_position,
                s.target_quaternion, self.settings.max_step_m,
                self.settings.max_tool_angular_speed * self.settings.period_s)
            if was_clamped and rp is not None:
                clamped.add(s.session_id)
                s.clamped += 1
            # Through the Attempt when it tracks the tool (dispense tip, tool boundary).
            setter = getattr(s.attempt, "set_tool_pose", None)
            if callable(setter):
                setter(pos, quat)
            else:
                s.view.set_tool_pose(0, pos, quat)
        if running:
            step_us = self._step_and_read(running)
        else:
            step_us = 0.0
        # Wall time a running session is charged for this tick (its time limit is wall time);
        # capped so one long stall (a kernel compile) does not eat the attempt.
        wall_dt = min(max(wall - self._last_tick_wall, 0.0), 0.1)
        self._last_tick_wall = wall
        for s in running:
            if s.status is not SessionStatus.RUNNING:
                continue  # failed during the step
            try:
                self._after_step(s, fresh.get(s.session_id), s.session_id in clamped, step_us,
                                 wall_dt)
            except Exception as exc:  # noqa: BLE001 - one session's bug must not stall all
                self._session_error(s, exc)
        for s, refused in late_refusals:
            self._answer_refused(s, refused)
        for s in list(self.sessions.values()):
            try:
                self._low_rate(s, wall, now_ns)
            except Exception as exc:  # noqa: BLE001
                self._session_error(s, exc)

    def _replay_events(self, s: LiveSession) -> None:
        """Apply a replay's recorded events whose time has come (before this tick's step)."""
        for ev in s.replay.due_events(s.replay_time):
            if ev.kind == "reset":
                self.lifecycle.replay_rebuild(s, offset=ev.t)
                continue
            cmd = SessionCommand(session_id=s.session_id, action=ev.kind,
                                 volume_m3=ev.volume_m3, light_position=ev.light_position,
                                 light_direction=ev.light_direction)
            reply = self.lifecycle.material(s, cmd)
            if not reply.ok:
                log.info("replay %s: recorded %s at %.3f s refused: %s", s.session_id,
                         ev.kind, ev.t, reply.error)

    def _session_error(self, s: LiveSession, exc: BaseException) -> None:
        log.exception("session %s: internal error", s.session_id)
        if s.live:
            self.lifecycle.fail(s, f"internal error: {type(exc).__name__}: {exc}")

    def _step_and_read(self, running: list[LiveSession]) -> float:
        t0 = time.perf_counter_ns()
        states = None
        stepped = False
        for _attempt in range(3):  # each retry follows the removal of a blown-up scene
            try:
                if not stepped:
                    self.solver.step()
                    stepped = True
                states = self.solver.read()
                break
            except self._blowup as exc:
                stepped = True  # the other scenes did advance: never step them twice
                self._fail_scene(getattr(exc, "scene_id", None), str(exc))
                if not any(s.status is SessionStatus.RUNNING for s in running):
                    break
        step_us = (time.perf_counter_ns() - t0) / 1e3
        self.step_times.add(step_us)
        for s in running:
            if s.status is SessionStatus.RUNNING and states is not None:
                s.view.state = states.get(s.view.real_id)
        return step_us

    def _fail_scene(self, scene_id: int | None, message: str) -> None:
        for s in self.sessions.values():
            if s.status is SessionStatus.RUNNING and (scene_id is None
                                                      or s.view.real_id == scene_id):
                self.lifecycle.fail(s, message)

    def _after_step(self, s: LiveSession, rp: ReceivedPose | None, clamped: bool,
                    step_us: float, wall_dt: float) -> None:
        st = s.view.state
        if st is None:
            return
        s.ticks += 1
        s.step_times.add(step_us)
        s.running_wall_s += wall_dt
        # What the hand must feel: the solver's force scaled back to the real instrument.
        scale = s.blueprint.force_scale
        force = np.asarray(st.tool_force, np.float32) * np.float32(scale)
        torque = np.asarray(st.tool_torque, np.float32) * np.float32(scale)
        contact = s.contact.update(force, st.tool_position)
        if rp is not None:
            flags = wire.FORCE_POSE_CLAMPED if clamped else 0
            s.force_seq += 1
            s.pub.force.put(wire.encode_force(
                s.force_seq, rp.pose.seq, rp.pose.t_ns, force, torque, flags=flags,
                step_time_us=step_us, contact_normal=contact.normal,
                stiffness=contact.stiffness, penetration=contact.penetration,
                proxy_position=st.tool_position))
            s.forces_sent += 1
        t = s.sim_time
        if s.replay is not None:  # a replay records nothing and raises no force events
            if t - s.advanced_t >= 1.0 / self.settings.advance_hz:
                s.attempt.advance(t - s.advanced_t)
                s.advanced_t = t
            return
        sampled = s.telemetry.offer(t, st.tool_position, st.tool_quaternion, force)
        if sampled is not None:  # judged on the samples the scores count on too
            limit = s.blueprint.excessive_force_n or self.settings.excessive_force_n
            if s.force_excursions.update(sampled, limit):
                self.event(s, "excessive_force",
                           {"force_n": s.force_excursions.magnitude, "limit_n": limit})
        if t - s.advanced_t >= 1.0 / self.settings.advance_hz:
            s.attempt.advance(t - s.advanced_t)  # curing and working-time progress
            s.advanced_t = t

    def _answer_refused(self, s: LiveSession, refused: Refusal) -> None:
        if not refused.owner or refused.seq is None:
            return
        s.force_seq += 1
        s.pub.force.put(wire.encode_force(
            s.force_seq, refused.seq, refused.t_ns or 0, (0.0, 0.0, 0.0),
            flags=wire.FORCE_REFUSED, proxy_position=s.view.tool_position))

    def _answer_inactive(self, s: LiveSession, rp: ReceivedPose) -> None:
        flags = wire.FORCE_PAUSED if s.status is SessionStatus.PAUSED else wire.FORCE_ENDED
        s.force_seq += 1
        s.pub.force.put(wire.encode_force(
            s.force_seq, rp.pose.seq, rp.pose.t_ns, (0.0, 0.0, 0.0), flags=flags,
            proxy_position=s.view.tool_position))

    # ------------------------------------------------------------------ low rate
    def _low_rate(self, s: LiveSession, wall: float, now_ns: int) -> None:
        """One session's checks and low-rate sends; the caller isolates its errors."""
        cfg = self.settings
        if s.replay is not None:
            self._replay_low_rate(s, wall, now_ns)
            return
        if s.status is SessionStatus.RUNNING:
            age = s.pose_age_s(now_ns)
            if s.slot.received and not s.disconnected and age > cfg.disconnect_after_s:
                s.disconnected = True
                self.event(s, "disconnect", {"no_pose_for_s": age})
            if age > cfg.idle_pause_after_s:
                self.lifecycle.pause(s, reason=PauseReason.IDLE)
            elif s.time_left() <= 0.0:
                self.lifecycle.end(s, SessionStatus.ENDED, reason=EndReason.TIME_LIMIT)
                return
        if self._ended_or_gone(s, now_ns):
            return
        # The duty limit is the worker's: every session shares it.
        interval = score_interval(cfg.score_hz, s.score_cost_s * len(self.sessions))
        if (s.status is SessionStatus.RUNNING and not s.scoring and s.view.state is not None
                and wall - self._last_score.get(s.session_id, -1e30) >= interval):
            self._last_score[s.session_id] = wall
            self.scorer.submit(s, s.view.state, s.telemetry.force_log())
        if s.telemetry.due(wall):
            batch = s.telemetry.flush(wall)
            if batch is not None:
                self.outbox.put(s.pub.telemetry, batch.model_dump_json().encode())
        self._publish_frame_if_due(s, wall)

    def _replay_low_rate(self, s: LiveSession, wall: float, now_ns: int) -> None:
        """A replay: ends at the end of its recording (or when paused too long), sends no
        telemetry or scores, and no frames while it fast-forwards to a seek."""
        if s.status is SessionStatus.RUNNING:
            rt = s.replay_time
            if s.replay.seeking(rt):
                return
            if s.replay.seek_to is not None:  # arrived
                s.replay.seek_to = None
                s.frames.force_keyframe()
                if s.replay.pause_at_seek:
                    s.replay.pause_at_seek = False
                    self.lifecycle.pause(s, reason=PauseReason.SEEK)
                    return
            if s.replay.finished(rt):
                self.lifecycle.end(s, SessionStatus.ENDED, reason=EndReason.REPLAY_END)
                return
        if self._ended_or_gone(s, now_ns):
            return
        self._publish_frame_if_due(s, wall)

    def _ended_or_gone(self, s: LiveSession, now_ns: int) -> bool:
        """Ends a session paused past its limit (LiveSession.paused_too_long) and forgets one
        ended long enough; True when the session is not live (nothing more to do for it
        this round)."""
        cfg = self.settings
        if s.paused_too_long(now_ns, cfg.idle_end_after_s, cfg.held_pause_end_after_s):
            reason = EndReason.HELD_PAUSE if s.pause_held else EndReason.IDLE
            self.lifecycle.end(s, SessionStatus.IDLE_ENDED, reason=reason)
            return True
        if not s.live:
            if s.ended_at is not None and time.monotonic() - s.ended_at > cfg.ended_keep_s:
                self.lifecycle.forget(s)
            return True
        return False

    def _publish_frame_if_due(self, s: LiveSession, wall: float) -> None:
        # running: at the frame rate; paused or ended: a keyframe now and then for viewers
        cfg = self.settings
        period = (1.0 / cfg.frame_hz if s.status is SessionStatus.RUNNING
                  else cfg.keyframe_every_s)
        if wall - self._last_frame.get(s.session_id, -1e30) >= period:
            self._last_frame[s.session_id] = wall
            self.publish_frame(s, wall)

    def drop_timers(self, session_id: str) -> None:
        self._last_frame.pop(session_id, None)
        self._last_score.pop(session_id, None)

    def publish_frame(self, s: LiveSession, wall: float, flags: int = 0) -> None:
        st = s.view.state
        if st is None:
            return
        if s.status is SessionStatus.PAUSED:
            flags |= wire.FRAME_PAUSED
        elif not s.live:
            flags |= wire.FRAME_ENDED
        fill, void, over = frame_fields(s.last_scores)
        cured_mask = getattr(s.attempt, "cured_mask", None)
        # The exercise layer turns a fully cured particle into WALL and keeps its tag.
        cured = cured_mask(st) if callable(cured_mask) else (st.kinds == KIND_WALL) & (st.tags > 0)
        extras = FrameExtras(
            sim_time=s.replay_time, tool_position=st.tool_position,
            tool_quaternion=st.tool_quaternion,
            tool_force=self._shown_force(s, st),
            fill=fill,
            void_volume=void, overfill_volume=over, time_left=s.time_left(), flags=flags)
        payload = s.frames.encode(st.positions, st.kinds, st.tags, cured, extras, wall)
        self.outbox.put(s.pub.frame, payload, droppable=True)

    @staticmethod
    def _shown_force(s: LiveSession, st) -> np.ndarray:
        # A live attempt shows the force it is judged on (the trailing 50 ms mean of
        # force_excursions), so the HUD's gauge and its excessive-force warning agree with
        # the events and the score; a replay records nothing and shows the tick's force.
        if s.replay is None:
            return np.asarray(s.force_excursions.mean, np.float32)
        return np.asarray(st.tool_force, np.float32) * np.float32(s.blueprint.force_scale)

    def event(self, s: LiveSession, kind: str, data: dict[str, Any] | None = None) -> None:
        ev = SessionEvent(session_id=s.session_id, kind=kind, t=s.sim_time, data=data or {})
        if s.replay is not None:  # a replay is no attempt: nothing goes to the recorder
            log.debug("replay %s: %s %s", s.session_id, kind, data or "")
            return
        log.info("session %s: %s %s", s.session_id, kind, data or "")
        self.outbox.put(s.pub.event, ev.model_dump_json().encode())
