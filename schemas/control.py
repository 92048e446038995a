"""Control messages between the hub and the simulation workers (JSON over zenoh).

High-rate data (pose, force, frames) is binary: see wire.py. These are the low-rate
requests, replies, statistics and events; the REST bodies live in api.py.
"""

from __future__ import annotations

import enum
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

# Bounds of every number a request carries into the physics, so an absurd value is a clear
# validation error at the edge instead of an overflow in a float32 cast or a kernel.
WORKSPACE_M = 10.0  # |coordinate| of a position, m: far beyond any scene, exact in float32
DIRECTION_MAX = 1e3  # |component| of a direction (any length, normalised by the receiver)
MAX_REPLAY_TIME_S = 1e6  # s of replay time (about 11 days)
Finite = Annotated[float, Field(allow_inf_nan=False)]
Coordinate = Annotated[float, Field(allow_inf_nan=False, ge=-WORKSPACE_M, le=WORKSPACE_M)]
DirectionComponent = Annotated[float, Field(allow_inf_nan=False, ge=-DIRECTION_MAX,
                                            le=DIRECTION_MAX)]
Position = tuple[Coordinate, Coordinate, Coordinate]  # m, world frame
Direction = tuple[DirectionComponent, DirectionComponent, DirectionComponent]
ReplayTime = Annotated[float, Field(allow_inf_nan=False, ge=0.0, le=MAX_REPLAY_TIME_S)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SessionStatus(enum.StrEnum):
    RUNNING = "running"
    PAUSED = "paused"
    ENDED = "ended"  # ended by the student or the time limit
    IDLE_ENDED = "idle_ended"  # no pose for too long
    INTERRUPTED = "interrupted"  # the server stopped before the attempt ended
    FAILED = "failed"  # the simulation blew up


class EndReason(enum.StrEnum):
    """Why a worker ended a session (the "reason" of its "ended" event)."""

    COMMAND = "command"  # an end request; the request's own reason says whose
    TIME_LIMIT = "time_limit"
    IDLE = "idle"  # paused without a pose past the idle limit
    HELD_PAUSE = "held_pause"  # a requested pause neither lifted nor touched past its limit
    FORGOTTEN = "forgotten"  # the worker let go of it while it was live
    WORKER_STOPPED = "worker_stopped"
    REPLAY_END = "replay_end"


END_REASON_TEXT = {
    EndReason.COMMAND: "ended by request",
    EndReason.TIME_LIMIT: "the exercise's time ran out",
    EndReason.IDLE: "paused without input for too long",
    EndReason.HELD_PAUSE: "paused for longer than the lab's pause limit without a resume",
    EndReason.FORGOTTEN: "its worker let go of it",
    EndReason.WORKER_STOPPED: "its worker stopped",
    EndReason.REPLAY_END: "the recording ended",
}


def end_reason_text(reason: str) -> str:
    """What an attempt's record says of a worker's end reason: its text for a known code,
    anything else (a request's own reason, an error) as it came."""
    try:
        return END_REASON_TEXT[EndReason(reason)]
    except ValueError:
        return reason


class PauseReason(enum.StrEnum):
    """Why a worker paused or resumed a session (the "reason" of those events)."""

    COMMAND = "command"  # a request; the request's own reason says whose
    IDLE = "idle"  # paused: no pose past the idle limit; the next pose resumes it
    SEEK = "seek"  # paused: a replay where it was sought
    POSE = "pose"  # resumed: a pose after an idle pause


PAUSE_REASON_TEXT = {
    PauseReason.COMMAND: "paused by request",
    PauseReason.IDLE: "paused without tool input (moving the tool goes on)",
    PauseReason.SEEK: "paused where the replay was sought",
    PauseReason.POSE: "resumed by the tool's movement",
}


def pause_reason_text(reason: str) -> str:
    """What a paused session says of why: the text of a worker's code, anything else (a
    request's own reason) as it came."""
    try:
        return PAUSE_REASON_TEXT[PauseReason(reason)]
    except ValueError:
        return reason


class WorkerCapacity(_Model):
    worker_id: str
    device: str  # Warp's name of the device, e.g. "cpu" or "NVIDIA H100 80GB HBM3"
    is_gpu: bool
    max_sessions: int
    live_sessions: int
    tick_hz: float
    load: float = Field(ge=0.0, description="fraction of the tick budget the step uses")


MAX_REPLAY_SAMPLES = 360_000  # one hour at 100 Hz
MAX_REPLAY_EVENTS = 10_000


class ReplayEvent(_Model):
    """A material event of a recorded attempt, at its time on the replay's clock."""

    t: ReplayTime  # s of simulated time (monotonic over resets, see ReplaySpec)
    kind: Literal["dispense", "cure", "reset"]
    volume_m3: float | None = Field(default=None, gt=0.0, lt=1e-6)  # dispense; None: default
    light_position: Position | None = None  # cure
    light_direction: Direction | None = None  # cure


class ReplaySpec(_Model):
    """A recorded attempt to re-simulate: tool samples (columns) and material events.

    Times are one monotonic clock: a recording with resets has each later segment shifted
    by the replay time of its reset event (the scene is rebuilt there). The worker drives
    the tool from these samples (interpolated at its simulated time), applies the events
    when their time comes, records nothing, and ends at the last sample or event.
    """

    source_session_id: str | None = None  # the recorded attempt's session
    t: list[ReplayTime] = Field(max_length=MAX_REPLAY_SAMPLES)
    positions: list[Position] = Field(max_length=MAX_REPLAY_SAMPLES)
    quaternions: list[tuple[Finite, Finite, Finite, Finite]] = Field(
        max_length=MAX_REPLAY_SAMPLES)
    events: list[ReplayEvent] = Field(default_factory=list, max_length=MAX_REPLAY_EVENTS)
    # Start by fast-forwarding (no frames) to this replay time; paused there if start_paused.
    start_at: ReplayTime = 0.0
    start_paused: bool = False

    @model_validator(mode="after")
    def _same_lengths(self) -> ReplaySpec:
        if not (len(self.t) == len(self.positions) == len(self.quaternions)):
            raise ValueError("t, positions and quaternions must have the same length")
        if not self.t and not self.events:
            raise ValueError("a replay needs tool samples or events")
        return self


class StartSession(_Model):
    session_id: str = Field(pattern=r"^[A-Za-z0-9_-]{4,64}$")
    lab: str = Field(pattern=r"^[A-Za-z0-9_-]{1,64}$")
    exercise: str
    student: str
    token_hex: str = Field(pattern=r"^[0-9a-f]{32}$")  # 16 bytes that every POSE must carry
    # Geometric scale of the exercise's particle scene (1 = as authored); None lets the
    # worker choose (a CPU worker may run a reduced scene).
    scale: float | None = Field(default=None, gt=0.0, le=1.0)
    # A replay session re-simulates a recorded attempt instead of following poses: it takes
    # no poses (token_hex is then unused), publishes frames only and records nothing.
    replay: ReplaySpec | None = None


class SessionCommand(_Model):
    session_id: str
    action: Literal["pause", "resume", "reset", "end", "dispense", "cure", "seek"]
    volume_m3: float | None = Field(default=None, gt=0.0, lt=1e-6)
    light_position: Position | None = None
    light_direction: Direction | None = None
    # seek (replay sessions only): replay time to go to; restarts from 0 when it is earlier
    # than now and fast-forwards without frames; a paused replay stays paused there.
    time_s: ReplayTime | None = None
    # pause and end: who did it, recorded with the attempt ("ended by tutor 'x'") and, for
    # a pause, shown to the student while it lasts ("paused by tutor 'x'").
    reason: str | None = Field(default=None, min_length=1, max_length=200)


class Reply(_Model):
    ok: bool
    error: str | None = None
    data: dict[str, Any] = Field(default_factory=dict)


class SessionStats(_Model):
    session_id: str
    status: SessionStatus
    sim_time: float
    ticks: int
    missed_ticks: int
    step_time_p50_us: float
    step_time_p99_us: float
    poses_received: int
    poses_refused: dict[str, int] = Field(default_factory=dict)  # reason -> count
    poses_clamped: int = 0
    last_pose_age_s: float | None = None
    client_rtt_ms: float | None = None
    forces_sent: int = 0
    step_time_max_us: float = 0.0
    exercise: str | None = None
    student: str | None = None


class StatsRequest(_Model):
    """Body of the `stats` rpc; no body or session_id None asks for every session."""

    session_id: str | None = None


class StatsReply(_Model):
    """Reply of the `stats` rpc: per-session stats plus what belongs to no session."""

    worker_id: str
    sessions: list[SessionStats]
    ticks: int = 0
    missed_ticks: int = 0
    poses_unknown_session: int = 0  # poses for a session this worker does not hold
    poses_refused: dict[str, int] = Field(default_factory=dict)  # all sessions, by reason


class StaticRequest(_Model):
    """Body of the `static` rpc; the reply payload is wire.encode_static bytes."""

    session_id: str


class SessionInfo(_Model):
    session_id: str
    lab: str
    exercise: str
    student: str
    status: SessionStatus
    sim_time: float
    wall_time: float  # s the session has been running (pauses excluded)


class SessionList(_Model):
    """Reply of the `list` rpc."""

    worker_id: str
    sessions: list[SessionInfo]


class TelemetrySample(_Model):
    t: float  # s of simulated time
    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    force: tuple[float, float, float]


class TelemetryBatch(_Model):
    """Tool pose and force downsampled to 100 Hz, sent in batches of about 0.1 s."""

    session_id: str
    samples: list[TelemetrySample]


class RpcVerb(enum.StrEnum):
    """Verbs of the worker's queryables `worker_rpc_key(lab, wid, verb)`."""

    CAPACITY = "capacity"  # no body -> WorkerCapacity
    START = "start"  # StartSession -> Reply (data: scene facts)
    COMMAND = "command"  # SessionCommand -> Reply (data: e.g. increment)
    STATS = "stats"  # StatsRequest or no body -> StatsReply
    LIST = "list"  # no body -> SessionList
    STATIC = "static"  # StaticRequest -> STATIC bytes; a failure answers reply_err(Reply)


class SessionEvent(_Model):
    session_id: str
    kind: Literal[
        "started", "dispense", "cure", "excessive_force", "disconnect", "reconnect",
        "paused", "resumed", "reset", "ended", "failed",
    ]
    t: float  # s of simulated time
    data: dict[str, Any] = Field(default_factory=dict)
