"""Session lifecycle on the loop thread: start, pause, resume, reset, end, fail, commands.

Every action touches only its own session's scene (add, park, unpark or remove it in the
shared solver) and publishes the matching SessionEvent. rpc.py calls these through
SimLoop.submit(), the loop itself calls pause/end/fail for idle, time limit and blowups.
"""

from __future__ import annotations

import logging
import time
from typing import Any

import numpy as np
import zenoh
from fillsim.schemas import keys, wire
from fillsim.schemas.control import (
    EndReason,
    PauseReason,
    Reply,
    SessionCommand,
    SessionStatus,
    StartSession,
)

from .backend import ExerciseBackend, SceneBlueprint
from .loop import SimLoop
from .scene_view import SceneView
from .scoring import scores_json
from .session import LiveSession, Publishers

log = logging.getLogger(__name__)

# A cure that names no light (a device button) shines straight down from the exercise's
# light position over the cavity (SceneBlueprint.cure_light_position), else from the tool.
DEFAULT_LIGHT_DIRECTION = (0.0, 0.0, -1.0)


class StartRefused(RuntimeError):
    """A start this worker will not do; the message says why."""


class SessionAlreadyExists(StartRefused):
    pass


class WorkerFull(StartRefused):
    pass


class UnstableScene(StartRefused):
    pass


class Lifecycle:
    def __init__(self, loop: SimLoop, zsession: zenoh.Session, lab: str,
                 backend: ExerciseBackend) -> None:
        self.loop = loop
        self.z = zsession
        self.lab = lab
        self.backend = backend
        loop.lifecycle = self

    # ------------------------------------------------------------------ helpers
    def _publishers(self, sid: str) -> Publishers:
        def pub(channel: str, **qos: Any) -> Any:
            return self.z.declare_publisher(keys.session_key(self.lab, sid, channel), **qos)

        return Publishers(
            force=pub("force", priority=zenoh.Priority.REAL_TIME, express=True,
                      congestion_control=zenoh.CongestionControl.DROP),
            frame=pub("frame", priority=zenoh.Priority.DATA_HIGH,
                      congestion_control=zenoh.CongestionControl.DROP),
            event=pub("event", priority=zenoh.Priority.DATA,
                      congestion_control=zenoh.CongestionControl.BLOCK),
            telemetry=pub("telemetry", priority=zenoh.Priority.DATA,
                          congestion_control=zenoh.CongestionControl.BLOCK),
        )

    def live_count(self) -> int:
        return sum(1 for s in self.loop.sessions.values() if s.live)

    def _new_view(self, bp: SceneBlueprint) -> tuple[SceneView, Any]:
        view = SceneView(self.loop.solver, bp.spec, bp.tool_position, bp.tool_quaternion)
        try:
            self._check_stable(view)
            attempt = self.backend.make_attempt(bp, view, 0)
        except BaseException:
            view.close()
            raise
        return view, attempt

    def _check_stable(self, view: SceneView) -> None:
        """Refuse a scene whose particles need a smaller time step than this worker's."""
        report = getattr(self.loop.solver, "stability", None)
        if not callable(report):
            return
        rep = view.stability()
        dt_max = float(getattr(rep, "dt_max", float("inf")))
        if self.loop.settings.dt > dt_max:
            raise UnstableScene(
                f"the scene needs dt <= {dt_max * 1e6:.0f} us, this worker steps "
                f"{self.loop.settings.dt * 1e6:.0f} us ({self.loop.settings.substeps} substeps "
                f"per tick): start it at a smaller scale or on a worker with more substeps")

    # ------------------------------------------------------------------ start
    def start(self, req: StartSession, bp: SceneBlueprint) -> Reply:
        old = self.loop.sessions.get(req.session_id)
        if old is not None and old.live:
            raise SessionAlreadyExists(f"session {req.session_id} is already running here")
        if self.live_count() >= self.loop.settings.max_sessions:
            raise WorkerFull(f"worker is full ({self.loop.settings.max_sessions} sessions)")
        if old is not None:
            self.forget(old)
        view, attempt = self._new_view(bp)
        cfg = self.loop.settings
        s = LiveSession(req, bp, view, attempt, self._publishers(req.session_id),
                        cfg.stats_window, cfg.keyframe_every_s, cfg.telemetry_hz,
                        cfg.telemetry_batch_s)
        self.loop.sessions[req.session_id] = s
        # The scale is recorded with the attempt so that a replay rebuilds the same scene.
        # So is the force band of its material on its tool, for the report's force plot.
        self.loop.event(s, "started", {"exercise": req.exercise, "student": req.student,
                                       "scale": bp.facts.get("scale"),
                                       "force_range_n": bp.facts.get("force_range_n"),
                                       "excessive_force_n": bp.excessive_force_n})
        return Reply(ok=True, data=self.facts(s))

    def facts(self, s: LiveSession) -> dict[str, Any]:
        cfg = self.loop.settings
        bp = s.blueprint
        return {
            "session_id": s.session_id,
            "tick_hz": cfg.tick_hz,
            "dt": cfg.dt,
            "substeps": cfg.substeps,
            "max_tool_speed": cfg.max_tool_speed,
            "bounds_lo": [float(x) for x in bp.bounds_lo],
            "bounds_hi": [float(x) for x in bp.bounds_hi],
            "tool_position": [float(x) for x in bp.tool_position],
            "tool_quaternion": [float(x) for x in bp.tool_quaternion],
            "time_limit_s": bp.time_limit_s,
            "capacity": s.view.capacity,
            **bp.facts,
            **({"replay": s.replay.facts()} if s.replay is not None else {}),
        }

    # ------------------------------------------------------------------ pause / resume
    def pause(self, s: LiveSession, reason: str = PauseReason.COMMAND) -> None:
        if s.status is SessionStatus.PAUSED:
            s.paused_ns = time.monotonic_ns()  # asked again: the held pause's clock restarts
            if reason != s.pause_reason:
                # a request over the worker's own pause holds it: a pose no longer resumes it
                s.pause_reason = reason
                self.loop.event(s, "paused", {"reason": reason})
            return
        if s.status is not SessionStatus.RUNNING:
            return
        s.view.park()
        s.status = SessionStatus.PAUSED
        s.pause_reason = reason
        s.paused_ns = time.monotonic_ns()
        self.loop.event(s, "paused", {"reason": reason})
        self.loop.publish_frame(s, time.perf_counter())

    def resume(self, s: LiveSession, reason: str = PauseReason.COMMAND) -> None:
        if s.status is not SessionStatus.PAUSED:
            return
        s.view.unpark()
        s.status = SessionStatus.RUNNING
        s.pause_reason = None
        s.slot.last_ns = max(s.slot.last_ns, time.monotonic_ns() - 1)  # idle clock restarts
        s.frames.force_keyframe()
        self.loop.event(s, "resumed", {"reason": reason})

    def _rebuild_scene(self, s: LiveSession) -> None:
        """A fresh scene of the exercise, running, with the tool back at its start."""
        s.view.close()
        s.view, s.attempt = self._new_view(s.blueprint)
        s.status = SessionStatus.RUNNING
        s.pause_reason = None
        s.target_position = np.asarray(s.blueprint.tool_position, np.float32).copy()
        s.target_quaternion = np.asarray(s.blueprint.tool_quaternion, np.float32).copy()
        s.contact.reset()
        s.frames.force_keyframe()

    def reset(self, s: LiveSession) -> None:
        """Rebuild the scene to the exercise's start; the session keeps its id and token."""
        self._rebuild_scene(s)
        s.telemetry.reset()
        s.last_scores = None
        s.running_wall_s = 0.0
        s.advanced_t = 0.0
        s.force_excursions.reset()
        self.loop.event(s, "reset", {})

    # ------------------------------------------------------------------ end / fail
    def final_scores(self, s: LiveSession) -> dict[str, Any]:
        state = s.view.state
        if state is None and s.view.active:
            state = s.view.read()[0]
        if state is None:
            return {}
        try:
            s.last_scores = s.attempt.scores(state, s.telemetry.force_log())
        except Exception:  # noqa: BLE001 - an ended attempt is recorded even without scores
            log.warning("final scores of %s failed", s.session_id, exc_info=True)
            return {}
        return scores_json(s.last_scores)

    # ------------------------------------------------------------------ replay
    def replay_rebuild(self, s: LiveSession, offset: float) -> None:
        """A replay's scene starts again (a recorded reset, or a seek back to 0)."""
        self._rebuild_scene(s)
        s.advanced_t = 0.0
        s.replay.offset = offset

    def seek(self, s: LiveSession, time_s: float) -> Reply:
        """Go to replay time time_s: restart from 0 when it lies behind, then fast-forward
        (no frames meanwhile); a paused replay is paused again once there."""
        tr = s.replay
        target = min(max(0.0, float(time_s)), tr.end_t)
        was_paused = s.status is SessionStatus.PAUSED
        if target + 1e-9 < s.replay_time:
            tr.restart()
            self.replay_rebuild(s, offset=0.0)
        elif was_paused:
            s.view.unpark()
            s.status = SessionStatus.RUNNING
            s.pause_reason = None
        tr.seek_to = target
        tr.pause_at_seek = was_paused or tr.pause_at_seek
        s.slot.last_ns = max(s.slot.last_ns, time.monotonic_ns() - 1)
        return Reply(ok=True, data={"status": s.status.value, "seek_to": target,
                                    "paused_after": tr.pause_at_seek})

    def end(self, s: LiveSession, status: SessionStatus = SessionStatus.ENDED,
            reason: str = EndReason.COMMAND) -> dict[str, Any]:
        if not s.live:
            return scores_json(s.last_scores)
        scores = self.final_scores(s) if s.replay is None else {}
        self._flush_telemetry(s)
        s.status = status
        s.ended_at = time.monotonic()
        self.loop.publish_frame(s, time.perf_counter())
        s.view.close()
        self.loop.event(s, "ended", {"status": status.value, "reason": reason,
                                     "sim_time": s.sim_time, "wall_time": s.running_wall_s,
                                     "scores": scores})
        return scores

    def fail(self, s: LiveSession, message: str) -> None:
        log.warning("session %s failed: %s", s.session_id, message)
        self._flush_telemetry(s)
        s.status = SessionStatus.FAILED
        s.ended_at = time.monotonic()
        try:
            s.view.close()
        except Exception:  # noqa: BLE001 - the scene may already be gone
            log.debug("removing a failed scene", exc_info=True)
        self.loop.event(s, "failed", {"message": message})

    def forget(self, s: LiveSession) -> None:
        if s.live:
            self.end(s, SessionStatus.INTERRUPTED, reason=EndReason.FORGOTTEN)
        self.loop.sessions.pop(s.session_id, None)
        self.loop.drop_timers(s.session_id)
        # The outbox may still hold this session's messages: undeclare after they went.
        self.loop.outbox.put(_Undeclare(s.pub), b"")

    def close_all(self) -> None:
        for s in list(self.loop.sessions.values()):
            if s.live:
                self.end(s, SessionStatus.INTERRUPTED, reason=EndReason.WORKER_STOPPED)
            self.forget(s)

    def _flush_telemetry(self, s: LiveSession) -> None:
        batch = s.telemetry.flush(time.perf_counter())
        if batch is not None:
            self.loop.outbox.put(s.pub.telemetry, batch.model_dump_json().encode())

    # ------------------------------------------------------------------ commands
    def command(self, cmd: SessionCommand) -> Reply:
        s = self.loop.sessions.get(cmd.session_id)
        if s is None:
            return Reply(ok=False, error=f"no session {cmd.session_id} on this worker")
        if not s.live:
            return Reply(ok=False, error=f"session {cmd.session_id} has {s.status.value}",
                         data={"status": s.status.value})
        action = cmd.action
        if s.replay is not None and action in ("reset", "dispense", "cure"):
            return Reply(ok=False, error=f"a replay follows its recording: no {action}")
        if action == "seek":
            if s.replay is None:
                return Reply(ok=False, error="seek is for replay sessions")
            if cmd.time_s is None:
                return Reply(ok=False, error="seek needs time_s")
            return self.seek(s, cmd.time_s)
        if action == "pause":
            self.pause(s, reason=cmd.reason or PauseReason.COMMAND)
        elif action == "resume":
            self.resume(s, reason=cmd.reason or PauseReason.COMMAND)
        elif action == "reset":
            self.reset(s)
        elif action == "end":
            scores = self.end(s, SessionStatus.ENDED, reason=cmd.reason or EndReason.COMMAND)
            return Reply(ok=True, data={"status": s.status.value, "scores": scores})
        elif action in ("dispense", "cure"):
            if s.status is not SessionStatus.RUNNING:
                return Reply(ok=False, error=f"session is {s.status.value}: resume it first")
            return self._material_action(s, cmd)
        return Reply(ok=True, data={"status": s.status.value})

    def material(self, s: LiveSession, cmd: SessionCommand) -> Reply:
        """A dispense or cure (a replay's recorded ones come here too)."""
        return self._material_action(s, cmd)

    def _material_action(self, s: LiveSession, cmd: SessionCommand) -> Reply:
        try:
            if cmd.action == "dispense":
                increment = int(s.attempt.dispense(cmd.volume_m3))
                data = {"increment": increment, "volume_m3": cmd.volume_m3}
            else:
                default = s.blueprint.cure_light_position
                if default is None:
                    default = s.view.tool_position
                pos = cmd.light_position or tuple(float(x) for x in default)
                direction = cmd.light_direction or DEFAULT_LIGHT_DIRECTION
                s.attempt.cure(np.asarray(pos, np.float32), np.asarray(direction, np.float32))
                data = {"light_position": list(pos), "light_direction": list(direction)}
        except (RuntimeError, ValueError) as exc:  # DispenseRefused, CureRefused, bad input
            return Reply(ok=False, error=f"{type(exc).__name__}: {exc}")
        s.view.state = None  # the scene changed; an Attempt reading it gets fresh state
        self.loop.event(s, cmd.action, data)
        return Reply(ok=True, data=data)

    # ------------------------------------------------------------------ static scene
    def static_bytes(self, session_id: str) -> bytes:
        s = self.loop.sessions.get(session_id)
        if s is None:
            raise KeyError(f"no session {session_id} on this worker")
        bp = s.blueprint
        return wire.encode_static(0, bounds_lo=bp.bounds_lo, bounds_hi=bp.bounds_hi,
                                  wall_positions=bp.wall_positions, vertices=bp.tooth_vertices,
                                  faces=bp.tooth_faces)


class _Undeclare:
    """An outbox item that undeclares a session's publishers once its queue reaches it."""

    def __init__(self, pubs: Publishers) -> None:
        self._pubs = pubs

    def put(self, _payload: bytes) -> None:
        self._pubs.undeclare()
