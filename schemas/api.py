"""REST bodies of the hub's HTTP API: the one source the web app's types come from.

Requests forbid unknown fields and non-finite numbers, so bad input is a clear 422.
Times are UTC seconds since the epoch (wall clock) or simulated seconds (`t`).
"""

from __future__ import annotations

import enum
import math
from typing import Annotated, Any

from fillsim.schemas.control import Direction, Position, SessionStatus, WorkerCapacity
from fillsim.schemas.scores import Band
from pydantic import BaseModel, ConfigDict, Field, StringConstraints, model_validator

Finite = Annotated[float, Field(allow_inf_nan=False)]
Vec3 = tuple[Finite, Finite, Finite]
Quat = tuple[Finite, Finite, Finite, Finite]
Username = Annotated[str, Field(pattern=r"^[A-Za-z0-9_.@-]{3,64}$")]
Password = Annotated[str, Field(min_length=8, max_length=128)]
ExerciseName = Annotated[str, Field(pattern=r"^[A-Za-z0-9_-]{1,64}$")]
SessionId = Annotated[str, Field(pattern=r"^[A-Za-z0-9_-]{4,64}$")]


class _Request(BaseModel):
    model_config = ConfigDict(extra="forbid")


class _Reply(BaseModel):
    model_config = ConfigDict(from_attributes=True)


class Role(enum.StrEnum):
    STUDENT = "student"
    TUTOR = "tutor"
    ADMIN = "admin"


class ErrorBody(_Reply):
    detail: str


# ---------------------------------------------------------------- auth and users


class Token(_Reply):
    access_token: str
    token_type: str = "bearer"
    expires_in: int  # s
    role: Role
    user_id: int


class UserCreate(_Request):
    username: Username
    password: Password
    full_name: str = Field(default="", max_length=200)
    role: Role = Role.STUDENT
    cohort_id: int | None = Field(default=None, ge=1, le=2**62)  # required for a tutor


class PasswordChange(_Request):
    current_password: str = Field(max_length=128)
    new_password: Password


class PasswordReset(_Request):
    """A new password set by an admin, or by a tutor for one of their students (who has
    forgotten theirs): no current password, as for PasswordChange."""

    new_password: Password


class UserUpdate(_Request):
    """What a tutor or an admin may change of an account; at least one field. Deactivating
    keeps every attempt and score of the account: it only refuses its logins and tokens."""

    full_name: str | None = Field(default=None, max_length=200)
    is_active: bool | None = None

    @model_validator(mode="after")
    def _something(self) -> UserUpdate:
        if self.full_name is None and self.is_active is None:
            raise ValueError("name full_name or is_active")
        return self


class UserPublic(_Reply):
    id: int
    username: str
    full_name: str
    role: Role
    is_active: bool
    created_at: float


# ---------------------------------------------------------------- cohorts


def trimmed_text(max_length: int) -> Any:
    """A text people type: surrounding blanks dropped, never empty, at most max_length."""
    return Annotated[str, StringConstraints(strip_whitespace=True, min_length=1,
                                            max_length=max_length)]


# A cohort's name as shown in every picker.
CohortName = trimmed_text(100)


class CohortCreate(_Request):
    name: CohortName


class CohortUpdate(_Request):
    name: CohortName


class CohortPublic(_Reply):
    id: int
    name: str
    lab: str
    created_at: float


class CohortDetail(CohortPublic):
    members: list[UserPublic]


class MemberAdd(_Request):
    user_id: int = Field(ge=1, le=2**62)


# ---------------------------------------------------------------- exercises, assignments


class ExercisePublic(_Reply):
    name: str
    title: str
    description: str
    material: str
    time_limit_s: float | None
    available: bool


class AssignmentCreate(_Request):
    exercise: ExerciseName
    cohort_id: int = Field(ge=1, le=2**62)
    due_at: Finite | None = Field(default=None, ge=0, le=1e11)


class AssignmentPublic(_Reply):
    id: int
    exercise: str
    cohort_id: int
    created_by: int | None
    created_at: float
    due_at: float | None


# ---------------------------------------------------------------- sessions and attempts


class SessionStart(_Request):
    exercise: ExerciseName
    student_id: int | None = Field(default=None, ge=1, le=2**62)  # tutor/admin only


class SessionStarted(_Reply):
    session_id: str
    attempt_id: int
    token_hex: str  # the 16-byte session token every POSE carries
    lab: str
    worker_id: str
    zenoh_endpoints: list[str]  # where a haptic client connects (mode client)
    key_prefix: str  # fillsim/<lab>/session/<sid>
    pose_key: str
    force_key: str
    frames_path: str  # WebSocket path; add ?token=<jwt>
    # The worker's facts of the scene: bounds, tool start pose, dispenser tip, cavity
    # anchor, tick rate, force scale (what a client needs to place its workspace).
    scene: dict[str, Any] = Field(default_factory=dict)


class AttemptPublic(_Reply):
    attempt_id: int
    session_id: str
    student_id: int
    student_username: str
    exercise: str
    worker_id: str | None
    status: SessionStatus
    started_at: float
    ended_at: float | None
    end_reason: str
    scores: dict[str, Any] | None = None
    feedback_count: int = 0  # tutors' feedback notes on it (progress reports)
    feedback_unread: int = 0  # of those, new to its student (not opened since written)


class LiveState(_Reply):
    """What the hub knows from the latest frame of a running session."""

    sim_time: float
    fill: float
    void_volume: float
    overfill_volume: float
    time_left: float
    tool_position: Vec3
    tool_force: Vec3
    paused: bool
    ended: bool
    # while paused: who or what paused it ("paused by tutor 'x'"), when the hub knows
    pause_reason: str | None = None
    frames_received: int
    viewers: int


class SessionState(_Reply):
    attempt: AttemptPublic
    live: LiveState | None = None
    stats: dict[str, Any] | None = None  # the worker's SessionStats, when it answers
    # a live session's scene facts from its worker (as SessionStarted.scene): the force
    # range of its material on its tool (force_range_n, excessive_force_n), bounds, ...
    scene: dict[str, Any] | None = None


class DispenseRequest(_Request):
    volume_m3: Finite | None = Field(default=None, gt=0.0, lt=1e-6)


class CureRequest(_Request):
    """Cure with the light at light_position (m, each coordinate within +-10), pointing
    along light_direction (each component within +-1000)."""

    light_position: Position
    light_direction: Direction  # any length but zero; the hub normalises it

    @model_validator(mode="after")
    def _direction_not_zero(self) -> CureRequest:
        if math.hypot(*self.light_direction) < 1e-9:
            raise ValueError("light_direction must not be zero")
        return self


class CommandResult(_Reply):
    session_id: str
    action: str
    ok: bool
    data: dict[str, Any] = Field(default_factory=dict)


class ReplayStart(_Request):
    """Start a re-simulation of a recorded attempt: at replay time start_at (the worker
    fast-forwards there), paused there when paused is true."""

    start_at: Finite = Field(default=0.0, ge=0.0, le=1e6)
    paused: bool = False


class ReplayStarted(_Reply):
    """A replay placed on a worker: watch it on frames_path like a live session (no token:
    a replay takes no poses and records nothing)."""

    replay_id: str  # the replay's own session id
    source_session_id: str  # the recorded attempt's session
    attempt_id: int
    worker_id: str
    exercise: str
    frames_path: str  # WebSocket path; add ?token=<jwt>
    end_t: float  # s of replay time where it ends by itself
    start_at: float
    scene: dict[str, Any] = Field(default_factory=dict)


class SeekRequest(_Request):
    """Go to replay time time_s (s): restarts from 0 when earlier than now; stays paused."""

    time_s: Finite = Field(ge=0.0, le=1e6)


class PoseInput(_Request):
    """A tool pose from the browser (mouse/keyboard drive), m and xyzw."""

    position: Position  # each coordinate within +-10 m
    quaternion: Quat = (0.0, 0.0, 0.0, 1.0)  # near unit length; the hub normalises it
    buttons: int = Field(default=0, ge=0, le=2**32 - 1)

    @model_validator(mode="after")
    def _unit_quaternion(self) -> PoseInput:
        if not 0.5 <= math.hypot(*self.quaternion) <= 2.0:
            raise ValueError("quaternion must be close to unit length")
        return self


class FrameAck(_Request):
    """A viewer's receipt on the frames WebSocket (a text message): it has applied the
    FRAME with this sequence number. Once a viewer sends one, the hub keeps at most
    FRAME_ACK_WINDOW frames unacknowledged, so a slow viewer's frames fold into the latest
    state on the hub instead of queueing in socket buffers."""

    ack: int = Field(ge=0, le=2**32 - 1)


class NotesChanged(_Reply):
    """The hub to a viewer on the frames WebSocket (a text message): the attempt's notes
    changed (a tutor added, corrected or deleted one, or its student read them); the view
    asks for them again (GET /api/sessions/{sid}/feedback). `notes` counts the changes
    since this socket opened."""

    notes: int = Field(ge=1)


FRAME_ACK_WINDOW = 2  # frames in flight past the last receipt: 60 frames/s up to ~30 ms RTT


class ForceReading(_Reply):
    answers_seq: int
    flags: int
    force: Vec3
    torque: Vec3
    contact_normal: Vec3
    stiffness: float
    penetration: float
    proxy_position: Vec3
    step_time_us: float


class PoseAccepted(_Reply):
    seq: int
    force: ForceReading | None  # the answer, if it came within the wait


# ---------------------------------------------------------------- scores and reports


class ScoresPublic(_Reply):
    attempt_id: int
    session_id: str
    data: dict[str, Any]
    overall: float | None
    fill: float | None
    voids: float | None
    overfill: float | None
    max_force: float | None
    band: str | None  # overall pass/repair/fail
    recorded_at: float


class EventPublic(_Reply):
    t: float
    kind: str
    data: dict[str, Any]
    wall_time: float


class SeriesColumns(_Reply):
    """Tool pose and force at 100 Hz, column-wise for plotting."""

    t: list[float]
    px: list[float]
    py: list[float]
    pz: list[float]
    qx: list[float]
    qy: list[float]
    qz: list[float]
    qw: list[float]
    fx: list[float]
    fy: list[float]
    fz: list[float]
    force_magnitude: list[float]


class AttemptSeries(_Reply):
    attempt: AttemptPublic
    samples: SeriesColumns
    events: list[EventPublic]


# ---------------------------------------------------------------- feedback

# A tutor's written feedback on an attempt.
FeedbackText = trimmed_text(4000)


class FeedbackCreate(_Request):
    text: FeedbackText


class FeedbackUpdate(_Request):
    text: FeedbackText


class FeedbackPublic(_Reply):
    id: int
    session_id: str
    author_id: int | None  # None: the author's account is gone, the feedback stays
    author: str  # the author's full name, else username; "" when gone
    author_role: Role | None
    text: str
    created_at: float
    edited_at: float | None = None  # its author's last correction
    read_at: float | None = None  # when its student opened it; None: new to them


class StudentProgress(_Reply):
    student: UserPublic
    attempts: list[AttemptPublic]  # oldest first, each with its scores


class ScoreDistribution(_Reply):
    """The values of one graded score (a Scores item) over a cohort's scored attempts."""

    name: str  # the item's name, e.g. fill_fraction
    unit: str  # the item's unit as Scores has it: "1" (a fraction), "count", or SI
    count: int
    mean: float
    min: float
    p25: float
    median: float
    p75: float
    max: float
    values: list[float]
    # how many of those attempts this item graded pass, repair and fail (where the cohort
    # is weak at a glance); an item stored without a band is in values only
    bands: dict[str, int] = {}


class StudentSummary(_Reply):
    """One student of a cohort report. An attempt's overall result is its Scores' band
    (the worst graded item): there is no numeric overall score to average."""

    student: UserPublic
    attempts: int
    finished: int
    last_band: Band | None  # band of the latest scored attempt
    common_band: Band | None  # most frequent band of the scored attempts (a tie: the worse)
    bands: dict[str, int]  # scored attempts per band


class CohortExercise(_Reply):
    """An exercise the cohort's students have attempted: what its report can narrow to."""

    name: str
    title: str
    attempts: int


class CohortReport(_Reply):
    cohort: CohortPublic
    # the exercise the students' lines and distributions are narrowed to (None: all);
    # scores of different exercises do not pool into one meaningful distribution
    exercise: str | None = None
    exercises: list[CohortExercise] = []
    students: list[StudentSummary]
    scores: list[ScoreDistribution]


# ---------------------------------------------------------------- operations


class WorkerPublic(WorkerCapacity):
    model_config = ConfigDict(extra="ignore", from_attributes=True)
    last_seen: float


class Health(_Reply):
    status: str  # "ok" or "degraded"
    lab: str
    database: str
    zenoh: str
    workers: int
    version: str
