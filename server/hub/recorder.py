"""Telemetry and event subscriber: writes each live session's record into the store.

Runs in zenoh's callback threads, so it only parses and queues (the writer thread does
the disk). An 'ended' or 'failed' event finishes the attempt with its scores.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import zenoh
from fillsim.schemas.control import (
    PauseReason,
    SessionEvent,
    TelemetryBatch,
    end_reason_text,
    pause_reason_text,
)
from fillsim.schemas.keys import all_sessions_key, session_id_from_key
from fillsim.server.hub.counters import HubCounters
from fillsim.server.hub.sessions import SessionRegistry
from fillsim.server.store.writer import BatchWriter
from pydantic import ValidationError

log = logging.getLogger(__name__)

FINAL_FROM_END = {"ended", "idle_ended"}


def final_status(event: SessionEvent) -> str | None:
    """The attempt status an event sets, or None if it does not end the attempt."""
    if event.kind == "failed":
        return "failed"
    if event.kind == "ended":
        status = str(event.data.get("status", "ended"))
        if event.data.get("reason") in ("idle", "idle_ended"):
            status = "idle_ended"
        return status if status in FINAL_FROM_END else "ended"
    return None


class Recorder:
    def __init__(
        self,
        session: zenoh.Session,
        lab: str,
        registry: SessionRegistry,
        writer: BatchWriter,
        counters: HubCounters,
        on_final: Callable[[str], None],
    ) -> None:
        self.session = session
        self.lab = lab
        self.registry = registry
        self.writer = writer
        self.counters = counters
        self.on_final = on_final
        self._subscribers: list = []

    def start(self) -> None:
        self._subscribers = [
            self.session.declare_subscriber(all_sessions_key(self.lab, "telemetry"),
                                            self._on_telemetry),
            self.session.declare_subscriber(all_sessions_key(self.lab, "event"),
                                            self._on_event),
        ]

    def close(self) -> None:
        for sub in self._subscribers:
            sub.undeclare()
        self._subscribers = []

    def _attempt_of(self, sample: zenoh.Sample, claimed: str) -> int | None:
        try:
            key_sid = session_id_from_key(str(sample.key_expr))
        except ValueError:
            return None
        live = self.registry.recording_target(key_sid)
        if live is None or claimed != key_sid:
            self.counters.refuse("record_unknown_session")
            return None
        return live.attempt_id

    def _note_pause_state(self, event: SessionEvent) -> None:
        """The worker's own pauses and resumes (idle, a pose after it) reach the live
        session here; a request's are noted by the hub from its reply."""
        live = self.registry.get(event.session_id)
        reason = str(event.data.get("reason") or "")
        if live is None or reason not in (PauseReason.IDLE, PauseReason.POSE):
            return
        if event.kind == "paused":
            live.paused_by_worker(pause_reason_text(reason))
        else:
            live.resumed(by_request=False)

    def _on_telemetry(self, sample: zenoh.Sample) -> None:
        self.counters.message("telemetry")
        try:
            batch = TelemetryBatch.model_validate_json(sample.payload.to_bytes())
        except ValidationError:
            self.counters.refuse("telemetry_invalid")
            return
        attempt_id = self._attempt_of(sample, batch.session_id)
        if attempt_id is None:
            return
        rows = [(s.t, *s.position, *s.quaternion, *s.force) for s in batch.samples]
        self.writer.add_samples(attempt_id, rows)

    def _on_event(self, sample: zenoh.Sample) -> None:
        self.counters.message("event")
        try:
            event = SessionEvent.model_validate_json(sample.payload.to_bytes())
        except ValidationError:
            self.counters.refuse("event_invalid")
            return
        attempt_id = self._attempt_of(sample, event.session_id)
        if attempt_id is None:
            return
        data = {k: v for k, v in event.data.items() if k != "scores"}
        self.writer.add_event(attempt_id, event.t, event.kind, data)
        status = final_status(event)
        if status is None:
            if event.kind in ("paused", "resumed", "reset"):  # a reset scene runs
                self.writer.set_status(attempt_id, "paused" if event.kind == "paused"
                                       else "running")
                self._note_pause_state(event)
            return
        scores = event.data.get("scores")
        reason = end_reason_text(str(event.data.get("reason") or event.data.get("message")
                                     or event.data.get("error") or ""))
        self.writer.finish_attempt(attempt_id, status, reason,
                                   scores if isinstance(scores, dict) else None)
        log.info("session %s %s", event.session_id, status)
        self.on_final(event.session_id)
