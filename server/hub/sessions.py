"""Live sessions the hub placed: who owns each, its worker, its token (memory only).

The 16-byte token never touches the database: it lives as long as the session, and the
hub uses it to publish the poses a student drives from the browser.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field

from fillsim.schemas import wire
from fillsim.server.hub.errors import StudentBusy


@dataclass
class LiveSession:
    session_id: str
    attempt_id: int
    student_id: int
    worker_id: str
    token: bytes
    exercise: str
    pose_seq: int = 0
    last_force: wire.Force | None = None
    force_cond: threading.Condition = field(default_factory=threading.Condition)
    force_subscriber: object | None = None
    scene: dict = field(default_factory=dict)  # the worker's facts: bounds, tool start, ...
    started: bool = False  # the worker accepted it (scene is set)
    # While paused: why, in words, and the user whose request paused it (None when the
    # worker paused it itself); a tutor's pause is theirs to lift, not the student's.
    pause_reason: str | None = None
    paused_by: int | None = None

    def paused_by_request(self, reason: str, user_id: int) -> None:
        self.pause_reason, self.paused_by = reason, user_id

    def paused_by_worker(self, reason: str) -> None:
        """The worker's own pause (idle): it does not replace a person's."""
        if self.paused_by is None:
            self.pause_reason = reason

    def resumed(self, by_request: bool) -> None:
        """A request lifts any pause; the worker's own resume (a pose after an idle pause)
        only its own."""
        if by_request or self.paused_by is None:
            self.pause_reason, self.paused_by = None, None

    def next_seq(self) -> int:
        self.pose_seq = (self.pose_seq + 1) & 0xFFFFFFFF
        return self.pose_seq


# A worker's last telemetry and its 'ended' event travel over zenoh and may arrive after
# the hub finished the attempt from the end command's reply: they are still recorded.
LATE_RECORD_S = 60.0
MAX_FINISHED_KEPT = 4096


class SessionRegistry:
    def __init__(self, late_record_s: float = LATE_RECORD_S) -> None:
        self._lock = threading.Lock()
        self._live: dict[str, LiveSession] = {}
        self._finished: OrderedDict[str, tuple[float, LiveSession]] = OrderedDict()
        self._starting: set[int] = set()  # students whose session is being placed
        self.late_record_s = late_record_s

    def add(self, live: LiveSession) -> None:
        with self._lock:
            self._live[live.session_id] = live

    def of_student(self, student_id: int) -> LiveSession | None:
        with self._lock:
            return self._of_student(student_id)

    def _of_student(self, student_id: int) -> LiveSession | None:
        return next((s for s in self._live.values() if s.student_id == student_id), None)

    def claim_student(self, student_id: int) -> None:
        """Reserve the student's one live slot while their session is placed; StudentBusy
        when they hold it already. release_student() afterwards, placed or not: once
        added, the live session itself holds the slot until it is popped."""
        with self._lock:
            live = self._of_student(student_id)
            if live is not None:
                raise StudentBusy(
                    f"the student already has a live session {live.session_id} "
                    f"({live.exercise}): re-attach to it, or end it first "
                    f"(POST /api/sessions/{live.session_id}/end)", live)
            if student_id in self._starting:
                raise StudentBusy("a session is being started for the student; try again "
                                  "in a moment")
            self._starting.add(student_id)

    def release_student(self, student_id: int) -> None:
        with self._lock:
            self._starting.discard(student_id)

    def get(self, session_id: str) -> LiveSession | None:
        with self._lock:
            return self._live.get(session_id)

    def pop(self, session_id: str) -> LiveSession | None:
        """Take a finished session out; it stays findable by recording_target a while."""
        with self._lock:
            live = self._live.pop(session_id, None)
            if live is not None:
                self._finished[session_id] = (time.monotonic(), live)
                self._finished.move_to_end(session_id)
                self._expire()
            return live

    def recording_target(self, session_id: str) -> LiveSession | None:
        """The session whose attempt a worker's record belongs to: live, or finished less
        than late_record_s ago (its late messages are the end of its record)."""
        with self._lock:
            live = self._live.get(session_id)
            if live is not None:
                return live
            self._expire()
            kept = self._finished.get(session_id)
            return kept[1] if kept is not None else None

    def _expire(self) -> None:
        horizon = time.monotonic() - self.late_record_s
        while self._finished:
            sid, (at, _) = next(iter(self._finished.items()))
            if at >= horizon and len(self._finished) <= MAX_FINISHED_KEPT:
                break
            del self._finished[sid]

    def all(self) -> list[LiveSession]:
        with self._lock:
            return list(self._live.values())

    def __len__(self) -> int:
        with self._lock:
            return len(self._live)
