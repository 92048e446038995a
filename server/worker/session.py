"""One live session of a worker: its attempt, scene, pose slot, counters and publishers.

The pose slot is written by zenoh's subscriber thread and taken by the loop thread; the
lock guards only that hand-over and the counters the subscriber updates. Everything else
is touched by the loop thread alone.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from fillsim.schemas.control import PauseReason, SessionStats, SessionStatus, StartSession
from fillsim.server.exercise.force_excursions import ExcursionCounter

from .backend import AttemptLike, SceneBlueprint
from .contact import ContactEstimator
from .frames import FrameDelta
from .intake import ReceivedPose, Refusal, RefusalCounts
from .replay import ReplayTrack
from .scene_view import SceneView
from .stats import StepTimes
from .telemetry import TelemetryBuffer


@dataclass
class Publishers:
    force: Any
    frame: Any
    event: Any
    telemetry: Any

    def undeclare(self) -> None:
        for pub in (self.force, self.frame, self.event, self.telemetry):
            try:
                pub.undeclare()
            except Exception:  # noqa: BLE001 - closing a session must not fail on zenoh
                pass


@dataclass
class PoseSlot:
    """Latest pose per session; older ones are superseded, never queued."""

    lock: threading.Lock = field(default_factory=threading.Lock)
    latest: ReceivedPose | None = None
    refused: Refusal | None = None  # latest refused pose of the owner, to answer REFUSED
    received: int = 0
    last_ns: int = 0  # monotonic ns of the last accepted pose

    def put(self, pose: ReceivedPose) -> None:
        with self.lock:
            self.latest = pose
            self.received += 1
            self.last_ns = pose.received_ns

    def put_refused(self, refusal: Refusal) -> None:
        with self.lock:
            self.refused = refusal

    def take(self) -> tuple[ReceivedPose | None, Refusal | None]:
        with self.lock:
            pose, refused = self.latest, self.refused
            self.latest = None
            self.refused = None
            return pose, refused


class LiveSession:
    def __init__(
        self,
        request: StartSession,
        blueprint: SceneBlueprint,
        view: SceneView,
        attempt: AttemptLike,
        publishers: Publishers,
        stats_window: int,
        keyframe_every_s: float,
        telemetry_hz: float,
        telemetry_batch_s: float,
    ) -> None:
        self.request = request
        self.session_id = request.session_id
        # A replay takes no poses: an empty token makes the subscriber treat its poses
        # as for no session.
        self.replay: ReplayTrack | None = (
            ReplayTrack(request.replay) if request.replay is not None else None)
        self.token = b"" if self.replay is not None else bytes.fromhex(request.token_hex)
        self.blueprint = blueprint
        self.view = view
        self.attempt = attempt
        self.pub = publishers
        self.status = SessionStatus.RUNNING
        self.pause_reason: str | None = None  # a PauseReason, or the pause request's own words
        self.paused_ns = 0  # monotonic ns of the last pause or pause request
        self.slot = PoseSlot()
        self.slot.last_ns = time.monotonic_ns()  # idle time counts from the start
        self.refusals = RefusalCounts()
        self.clamped = 0
        self.forces_sent = 0
        self.force_seq = 0
        self.step_times = StepTimes(stats_window)
        self.ticks = 0
        self.missed = 0
        self.contact = ContactEstimator(blueprint.prior_stiffness)
        self.frames = FrameDelta(blueprint.bounds_lo, blueprint.bounds_hi, keyframe_every_s)
        self.telemetry = TelemetryBuffer(request.session_id, telemetry_hz, telemetry_batch_s)
        self.target_position = np.asarray(blueprint.tool_position, np.float32).copy()
        self.target_quaternion = np.asarray(blueprint.tool_quaternion, np.float32).copy()
        self.last_pose = None  # the pose being answered next (wire.Pose)
        self.disconnected = False
        self.buttons = 0  # device buttons of the last accepted pose (edges trigger actions)
        self.force_excursions = ExcursionCounter()  # excessive-force events raised live
        self.running_wall_s = 0.0  # wall time spent running (pauses excluded)
        self.last_scores: Any = None
        self.scoring = False  # a score job is in flight
        self.score_cost_s = 0.0  # how long the last live score took
        self.ended_at: float | None = None  # monotonic s when it ended
        self.rtt_ms: float | None = None
        self.event_t_last = 0.0
        self.advanced_t = 0.0  # simulated time of the last attempt.advance()

    # ------------------------------------------------------------------ facts
    @property
    def live(self) -> bool:
        return self.status in (SessionStatus.RUNNING, SessionStatus.PAUSED)

    @property
    def sim_time(self) -> float:
        return self.view.sim_time

    @property
    def replay_time(self) -> float:
        """The time frames show: the replay's clock for a replay, else the sim time."""
        t = self.view.sim_time
        return self.replay.time(t) if self.replay is not None else t

    def pose_age_s(self, now_ns: int) -> float:
        return (now_ns - self.slot.last_ns) / 1e9

    @property
    def pause_held(self) -> bool:
        """Paused at someone's request (or a replay's seek), not for the client's silence."""
        return self.status is SessionStatus.PAUSED and self.pause_reason != PauseReason.IDLE

    def paused_too_long(self, now_ns: int, idle_end_s: float, held_end_s: float) -> bool:
        """An idle pause: no pose for idle_end_s. A held one: neither a pose nor a pause
        request for held_end_s."""
        if self.status is not SessionStatus.PAUSED:
            return False
        if not self.pause_held:
            return self.pose_age_s(now_ns) > idle_end_s
        return (now_ns - max(self.slot.last_ns, self.paused_ns)) / 1e9 > held_end_s

    def time_left(self) -> float:
        if self.replay is not None:
            return max(0.0, self.replay.end_t - self.replay_time)
        # The working time is simulated time, as the time_used score counts it: the same
        # as wall time on a host that keeps up; a slower one (Warp on a CPU) must not
        # spend the student's time (the CPU demo ran into its 600 s limit at 85 s).
        return max(0.0, self.blueprint.time_limit_s - self.sim_time)

    def stats(self, now_ns: int) -> SessionStats:
        received = self.slot.received
        return SessionStats(
            session_id=self.session_id,
            status=self.status,
            sim_time=self.sim_time,
            ticks=self.ticks,
            missed_ticks=self.missed,
            step_time_p50_us=self.step_times.percentile(50),
            step_time_p99_us=self.step_times.percentile(99),
            step_time_max_us=self.step_times.maximum,
            poses_received=received,
            poses_refused=self.refusals.snapshot(),
            poses_clamped=self.clamped,
            last_pose_age_s=self.pose_age_s(now_ns) if received else None,
            client_rtt_ms=self.rtt_ms,
            forces_sent=self.forces_sent,
            exercise=self.request.exercise,
            student=self.request.student,
        )
