"""Helpers of the worker tests: real zenoh sessions on loopback, the real solver and exercises.

A router listens on tcp/127.0.0.1:<free port>; the worker and the "hub/client" side are
client-mode sessions connected to it, with multicast scouting off. Scenes are the
box_practice exercise at a small scale so Warp's CPU device keeps up.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from fillsim.schemas import wire

from fillsim.zenoh_session import open_session

LAB = "testlab"
EXERCISE = "box_practice"
SCALE = 0.05  # ~100 wall, 42 tool and 80 filling particles: quick on Warp's CPU device


def layers_ready() -> str | None:
    try:
        from fillsim.server.exercise import Attempt, load_exercise  # noqa: F401
        from fillsim.server.solver import BatchedSolver  # noqa: F401
    except (ImportError, AttributeError) as exc:
        return f"solver or exercise layer not available yet: {exc}"
    return None


def wait_for(pred: Callable[[], object], timeout: float = 10.0, step: float = 0.02) -> object:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = pred()
        if value:
            return value
        time.sleep(step)
    raise AssertionError(f"condition not met within {timeout} s")


def make_worker(endpoint: str, worker_id: str, backend=None, **overrides):
    from fillsim.server.worker import Worker, WorkerSettings

    base = dict(tick_hz=1000.0, substeps=4, max_sessions=4, scale=SCALE,
                idle_pause_after_s=30.0, idle_end_after_s=60.0)
    base.update(overrides)
    z = open_session("client", connect=[endpoint])
    worker = Worker(z, LAB, worker_id, settings=WorkerSettings(**base), backend=backend).start()
    return worker, z


@dataclass
class Channel:
    """Everything one session's keys carried, decoded, in arrival order."""

    forces: queue.Queue = field(default_factory=queue.Queue)
    frames: list = field(default_factory=list)
    events: list = field(default_factory=list)
    telemetry: list = field(default_factory=list)
    subs: list = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def event_kinds(self) -> list[str]:
        with self.lock:
            return [e.kind for e in self.events]

    def drain_forces(self) -> list[tuple[int, wire.Force]]:
        out = []
        while True:
            try:
                out.append(self.forces.get_nowait())
            except queue.Empty:
                return out

    def close(self) -> None:
        for s in self.subs:
            s.undeclare()


@dataclass
class Driver:
    """The client side of one session: a pose publisher and the session's channels."""

    sid: str
    token: bytes
    pub: object
    ch: Channel
    start_position: np.ndarray
    facts: dict = field(default_factory=dict)  # data of the start Reply
    seq: int = 0

    def send(self, position=None, quaternion=(0.0, 0.0, 0.0, 1.0), token: bytes | None = None,
             raw: bytes | None = None) -> tuple[int, int]:
        self.seq += 1
        t_ns = time.monotonic_ns()
        pos = self.start_position if position is None else position
        payload = raw if raw is not None else wire.encode_pose(
            self.seq, t_ns, token or self.token, pos, quaternion)
        self.pub.put(payload)
        return self.seq, t_ns

    def force_for(self, seq: int, timeout: float = 5.0) -> wire.Force:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                _, f = self.ch.forces.get(timeout=max(end - time.monotonic(), 0.001))
            except queue.Empty:
                break
            if f.answers_seq == seq:
                return f
        raise AssertionError(f"no FORCE answering seq {seq} within {timeout} s")


