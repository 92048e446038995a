"""Replays: a recorded attempt (samples and events from the store) turned into the
ReplaySpec a worker re-simulates, and the hub's memory of the replays it placed.

A replay is no attempt: it has no row in the store, the recorder never hears of it (the
worker publishes no telemetry or events for it), and only its frames go through the relay.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from fillsim.schemas.control import DIRECTION_MAX, WORKSPACE_M, ReplayEvent, ReplaySpec

KEEP_S = 3600.0  # a replay is forgotten this long after it was started
MAX_REPLAYS = 64  # per hub; the oldest are forgotten first


@dataclass
class ReplaySession:
    session_id: str  # the replay's own session id (its frames path)
    source_session_id: str
    attempt_id: int
    student_id: int
    worker_id: str
    exercise: str
    token: bytes  # unused by the worker (replays take no poses); kept for the rpc shape
    scene: dict = field(default_factory=dict)
    started: float = field(default_factory=time.monotonic)


def _vec(value: Any, n: int, limit: float = math.inf) -> tuple[float, ...] | None:
    try:
        out = tuple(float(x) for x in value)
    except (TypeError, ValueError):
        return None
    ok = len(out) == n and all(math.isfinite(x) and abs(x) <= limit for x in out)
    return out if ok else None


def _recorded_light(data: dict) -> tuple[tuple | None, tuple | None] | None:
    """The light pose of a recorded cure; None when it lies outside what a cure accepts
    (recorded before the API bounded it: such a cure lit nothing, so it is not replayed)."""
    pos, direction = data.get("light_position"), data.get("light_direction")
    light = (_vec(pos, 3, WORKSPACE_M), _vec(direction, 3, DIRECTION_MAX))
    if (pos is not None and light[0] is None) or (direction is not None and light[1] is None):
        return None
    return light


def recorded_scale(events: list[dict]) -> float | None:
    """The scale the attempt ran at (its 'started' event), None when not recorded."""
    for ev in events:
        if ev["kind"] == "started" and isinstance(ev["data"], dict):
            scale = ev["data"].get("scale")
            if isinstance(scale, int | float) and 0.0 < float(scale) <= 1.0:
                return float(scale)
    return None


def build_spec(source_session_id: str, samples: list[dict], events: list[dict], *,
               start_at: float = 0.0, start_paused: bool = False) -> ReplaySpec:
    """One monotonic replay clock from samples and events (dicts of the store's columns) in
    recorded order: after the
    k-th reset, times are shifted by the replay time of that reset."""
    offsets = [0.0]  # replay time at the start of each segment
    out_events: list[ReplayEvent] = []
    for ev in events:
        base = offsets[-1]
        t = base + max(0.0, float(ev["t"]))
        data = ev["data"] if isinstance(ev["data"], dict) else {}
        kind = ev["kind"]
        if kind == "reset":
            out_events.append(ReplayEvent(t=t, kind="reset"))
            offsets.append(t)
        elif kind == "dispense":
            vol = data.get("volume_m3")
            ok = isinstance(vol, int | float) and 0.0 < float(vol) < 1e-6
            out_events.append(ReplayEvent(t=t, kind="dispense",
                                          volume_m3=float(vol) if ok else None))
        elif kind == "cure" and (light := _recorded_light(data)) is not None:
            out_events.append(ReplayEvent(t=t, kind="cure", light_position=light[0],
                                          light_direction=light[1]))
    ts, pos, quat = [], [], []
    segment, prev = 0, -math.inf
    for s in samples:
        t = float(s["t"])
        if t + 1e-6 < prev and segment + 1 < len(offsets):
            segment += 1  # time went back: the next segment (after a reset) begins
        prev = t
        ts.append(offsets[segment] + t)
        pos.append((float(s["px"]), float(s["py"]), float(s["pz"])))
        quat.append((float(s["qx"]), float(s["qy"]), float(s["qz"]), float(s["qw"])))
    end = max(([ts[-1]] if ts else []) + [e.t for e in out_events], default=0.0)
    return ReplaySpec(source_session_id=source_session_id, t=ts, positions=pos,
                      quaternions=quat, events=out_events,
                      start_at=min(max(0.0, start_at), end), start_paused=start_paused)


class ReplayRegistry:
    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._replays: dict[str, ReplaySession] = {}

    def add(self, replay: ReplaySession) -> list[str]:
        """Remember one; returns the ids of those forgotten to make room (old ones)."""
        now = time.monotonic()
        with self._lock:
            dropped = [sid for sid, r in self._replays.items() if now - r.started > KEEP_S]
            for sid in dropped:
                del self._replays[sid]
            while len(self._replays) >= MAX_REPLAYS:
                oldest = min(self._replays.values(), key=lambda r: r.started)
                dropped.append(oldest.session_id)
                del self._replays[oldest.session_id]
            self._replays[replay.session_id] = replay
        return dropped

    def get(self, session_id: str) -> ReplaySession | None:
        with self._lock:
            return self._replays.get(session_id)

    def pop(self, session_id: str) -> ReplaySession | None:
        with self._lock:
            return self._replays.pop(session_id, None)
