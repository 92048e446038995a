"""The haptic client: the fixed-rate loop that joins a device to a server session.

Each tick: read the device, take in the server's newest FORCE (checked by the inbox),
move the proxy against the local contact model, send the proxy's pose (low-passed over a
few ms: pose_filter.py), and command the force to the device through the watchdog gain,
the passivity guard and the force clamp.
Nothing in a tick blocks: zenoh traffic goes through a ring channel polled here, device
adapters return immediately, and the status callback runs only in a tick's spare time.
"""

from __future__ import annotations

import gc
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from fillsim.schemas.wire import FORCE_ENDED, FORCE_PAUSED, FORCE_POSE_CLAMPED, encode_pose

from fillsim.stop_flag import StopFlag

from .contact import ContactModel, Proxy
from .coupling import CouplingGains, check_gains
from .devices.base import Device
from .inbox import Inbox
from .link import Link
from .pace import ServerPace
from .passivity import PassivityGuard
from .pose_filter import DEFAULT_POSE_SMOOTHING_S, SentPoseFilter
from .safety import SlewLimiter, Watchdog, WatchdogConfig, clamp_force
from .timing import (
    DEFAULT_SPIN_S,
    LoopStats,
    Pacer,
    RealtimeReport,
    boost_process_threads,
    lower_process_threads,
    make_realtime,
    undo_realtime,
)

ZERO3 = np.zeros(3)


@dataclass
class ClientConfig:
    lab: str
    session_id: str
    token: bytes  # 16 bytes from the hub
    connect: list[str] = field(default_factory=lambda: ["tcp/127.0.0.1:7447"])
    mode: str = "client"
    zenoh_config: str | None = None
    rate_hz: float = 1000.0
    gains: CouplingGains = field(default_factory=CouplingGains)
    watchdog: WatchdogConfig = field(default_factory=WatchdogConfig)
    max_force: float | None = None  # N at the device; None: the device's own limit
    workspace_scale: float = 1.0  # scene metres per device metre
    workspace_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # scene m of device 0
    force_gain: float = 1.0  # device newtons per scene newton
    realtime_priority: int = 20  # SCHED_FIFO priority; 0 keeps normal scheduling
    cpu: int | None = None
    spin_s: float = DEFAULT_SPIN_S
    blend_max_s: float = 0.010
    blend_min_s: float = 0.003  # even 1 kHz updates blend over a few ticks
    max_force_rate: float = 1000.0  # N/s at the device: 1 N per millisecond
    pose_smoothing_s: float = DEFAULT_POSE_SMOOTHING_S  # of the pose sent (pose_filter.py); 0: off
    trace_ticks: int = 0  # keep per-tick arrays (tests, plots); 0 = off
    # A simulated hand's script speed follows the server's simulated-time rate (pace.py)
    follow_server_pace: bool = False

    def __post_init__(self) -> None:
        if len(self.token) != 16:
            raise ValueError("the session token is 16 bytes (32 hex digits)")


class Trace:
    """Per-tick arrays for tests and plots, preallocated so recording never allocates."""

    def __init__(self, n: int) -> None:
        self.n = 0
        self.t = np.zeros(n)
        self.x_dev = np.zeros((n, 3))
        self.x_proxy = np.zeros((n, 3))
        self.x_sent = np.zeros((n, 3))  # scene frame, as sent to the server
        self.force = np.zeros((n, 3))
        self.gain = np.zeros(n)
        self.energy = np.zeros(n)
        self.age = np.full(n, np.nan)
        self.update = np.zeros(n, bool)

    def add(self, t: float, x_dev, x_p, x_sent, f, gain: float, energy: float, age,
            got: bool) -> None:
        i = self.n
        if i >= len(self.t):
            return
        self.t[i], self.gain[i], self.energy[i], self.update[i] = t, gain, energy, got
        self.x_dev[i], self.x_proxy[i], self.x_sent[i], self.force[i] = x_dev, x_p, x_sent, f
        if age is not None:
            self.age[i] = age
        self.n = i + 1

    def view(self, name: str) -> np.ndarray:
        return getattr(self, name)[: self.n]


class HapticClient:
    def __init__(self, config: ClientConfig, device: Device, link: Link | None = None) -> None:
        self.cfg = config
        self.device = device
        self.pacer = Pacer(config.rate_hz, config.spin_s)
        T = self.pacer.period_s
        self.T = T
        self.link = link or Link(config.lab, config.session_id, config.connect, config.mode,
                                 config_file=config.zenoh_config)
        self._own_link = link is None
        self.stats = LoopStats(self.pacer.period_ns)
        self.inbox = Inbox()
        self.watchdog = Watchdog(config.watchdog, T)
        self.guard = PassivityGuard(T)
        self.sent_pose = SentPoseFilter(config.pose_smoothing_s)
        self.proxy = Proxy(config.gains.stiffness, config.gains.damping, T, config.blend_max_s,
                           config.blend_min_s)
        self.slew = SlewLimiter(config.max_force_rate, T)
        self.realtime: RealtimeReport | None = None
        self.trace = Trace(config.trace_ticks) if config.trace_ticks else None
        self.server_pace = (ServerPace(config.rate_hz)
                            if config.follow_server_pace and hasattr(device, "pace") else None)
        self._scale = float(config.workspace_scale)
        self._offset = np.asarray(config.workspace_offset, dtype=np.float64)
        self._fgain = float(config.force_gain)
        self._max_force = 0.0
        # Sequence numbers continue across client restarts (milliseconds of the wall
        # clock), so a worker that insists on increasing seq accepts a restarted client.
        self.seq = (time.time_ns() // 1_000_000) & 0xFFFFFFFF
        self.token = config.token  # replaced (one attribute write) if the hub re-issues it
        self.last_sent_seq: int | None = None
        self._payloads: list[bytes] = []
        self._last_update_ns = 0
        self._prev_tick_ns = 0
        self._rtt = np.zeros(4096)
        self._rtt_n = 0
        self.rtt_ms = math.nan
        self.server_step_us = math.nan
        self.server_flags = 0
        self.clamped_ticks = 0
        self.pose_clamped = 0
        self.nonfinite_ticks = 0
        self.ended = False
        self.sent = 0
        self.unsent = 0
        self.force = ZERO3.copy()
        self.model = ContactModel.free()
        self._cleared = True
        self._x_sent: np.ndarray | None = None  # the pose last sent (held while silent)
        self._opened = False
        self.recorder: Any = None  # PoseRecorder, fed the device pose each tick
        self._t_start_ns = 0

    # ---------------------------------------------------------------- setup

    def open(self) -> None:
        """Open the device, check the coupling against it, start the link."""
        if self._opened:
            return
        self.device.open()
        limits = self.device.limits
        self._max_force = limits.max_force if self.cfg.max_force is None else min(
            self.cfg.max_force, limits.max_force)
        # The hand feels the coupling scaled by the workspace map: check it in device units.
        s = self._scale * self._fgain
        g = self.cfg.gains
        check_gains(CouplingGains(g.stiffness * s, g.damping * s, g.margin), self.cfg.rate_hz,
                    limits.damping, limits.max_stiffness)
        if self._own_link:
            self.link.start()
        self._opened = True

    def close(self) -> None:
        try:
            self.device.set_force(ZERO3.copy())
        finally:
            self.device.close()
            if self._own_link:
                self.link.close()
            self._opened = False

    # ---------------------------------------------------------------- one tick

    def tick(self, now_ns: int) -> None:
        dt = self.T if not self._prev_tick_ns else (now_ns - self._prev_tick_ns) * 1e-9
        self._prev_tick_ns = now_ns
        state = self.device.read()
        x_dev = np.asarray(state.position, dtype=np.float64)
        if self.recorder is not None:
            if not self._t_start_ns:
                self._t_start_ns = now_ns
            self.recorder.add((now_ns - self._t_start_ns) * 1e-9, x_dev, state.quaternion,
                              state.buttons)
        x_scene = self._offset + self._scale * x_dev

        got = self._take_forces(now_ns)
        age = (now_ns - self._last_update_ns) * 1e-9 if self._last_update_ns else None
        gain = self.watchdog.update(age, got, dt)
        # The server went silent after it had spoken: the tool is held where it was sent
        # last. Following the device instead, with no force to stop it, a hand that was
        # pressing sank into the material it could no longer feel, and the server met the
        # tool there when it came back (4-12 N from a 0.5-1 N press, CPU demo 2026-12-21).
        silent = (age is not None and age > self.watchdog.cfg.timeout_s
                  and self.watchdog.tripped)
        if silent and gain == 0.0 and not self._cleared:
            # once an outage: the stale material must not come back with the server, but
            # the models that come with it are fresh (they were wiped here too, each one
            # while the watchdog waited for enough of them to ramp in)
            self.proxy.clear()
            self.guard.reset()
            self._cleared = True

        x_p, f_scene, compliance = self.proxy.step(x_scene)
        if not math.isfinite(float(x_p @ x_p)):
            x_p = x_scene
        # in the simulation's time where the hand follows the server's pace (the demo)
        pace = self.device.pace if self.server_pace is not None else 1.0
        if silent and self._x_sent is not None:
            x_sent = self._x_sent
        else:
            x_sent = self._x_sent = self.sent_pose.update(x_p, dt * pace)
        payload = encode_pose(self.seq, now_ns, self.token, x_sent, state.quaternion,
                              state.buttons)
        if self.link.send(payload):
            self.last_sent_seq = self.seq
            self.sent += 1
        else:
            self.unsent += 1
        self.seq = (self.seq + 1) & 0xFFFFFFFF

        s = self._scale * self._fgain
        f_dev = self.slew((self._fgain * gain) * f_scene)
        v_dev = self.guard.observe(x_dev)
        f_dev = self.guard.control(f_dev, v_dev, compliance / s)
        f_safe, clamped, nonfinite = clamp_force(f_dev, self._max_force)
        self.clamped_ticks += clamped
        self.nonfinite_ticks += nonfinite
        self.device.set_force(f_safe)
        self.guard.commit(f_safe)
        self.force = f_safe
        if self.trace is not None:
            self.trace.add(now_ns * 1e-9, x_dev, x_p, x_sent, f_safe, gain, self.guard.energy,
                           age, got)

    def _take_forces(self, now_ns: int) -> bool:
        self._payloads.clear()
        self.link.poll(self._payloads)
        newest = None
        for payload in self._payloads:
            msg = self.inbox.check(payload, self.last_sent_seq)
            if msg is not None:
                newest = msg
        if newest is None:
            return False
        self.server_flags = newest.flags
        self.ended = self.ended or bool(newest.flags & FORCE_ENDED)
        self.pose_clamped += bool(newest.flags & FORCE_POSE_CLAMPED)
        rtt_ns = now_ns - newest.t_client_ns
        if 0 <= rtt_ns < 10_000_000_000:
            self.rtt_ms = rtt_ns * 1e-6
            self._rtt[self._rtt_n % len(self._rtt)] = self.rtt_ms
            self._rtt_n += 1
        self.server_step_us = newest.step_time_us
        normal = newest.contact_normal.astype(np.float64)
        norm = float(np.linalg.norm(normal))
        self.model = ContactModel(
            force=newest.force.astype(np.float64),
            normal=normal / norm if norm > 0.0 else ZERO3,
            stiffness=float(newest.stiffness),
            penetration=float(newest.penetration),
            origin=newest.proxy_position.astype(np.float64),
        )
        interval = (now_ns - self._last_update_ns) * 1e-9 if self._last_update_ns else self.T
        self.proxy.set_model(self.model, interval)
        self._last_update_ns = now_ns
        self._cleared = False
        return True

    # ---------------------------------------------------------------- running

    def run(
        self,
        duration_s: float | None = None,
        stop: threading.Event | StopFlag | None = None,
        on_status: Callable[[dict[str, Any]], None] | None = None,
        status_every_s: float = 0.25,
        until: Callable[[HapticClient], bool] | None = None,
    ) -> dict[str, Any]:
        """Run the paced loop until duration, stop, `until(client)` or the session ends."""
        self.open()
        stop = stop or threading.Event()
        if self.cfg.realtime_priority > 0 or self.cfg.cpu is not None:
            self.realtime = make_realtime(self.cfg.realtime_priority, self.cfg.cpu)
            if self.cfg.realtime_priority > 1 and self.realtime.scheduler != "SCHED_OTHER":
                self.realtime.boosted_threads = boost_process_threads(
                    self.cfg.realtime_priority - 1)
        else:
            self.realtime = RealtimeReport()
        status_every_ns = int(status_every_s * 1e9)
        # A full collection walks every object of the process (milliseconds): freeze what
        # exists now, and collect only the young generation, in a tick's spare time.
        gc_was_enabled = gc.isenabled()
        gc.collect()
        gc.freeze()
        gc.disable()
        next_gc = 0
        t0 = self.pacer.start()
        end_ns = t0 + int(duration_s * 1e9) if duration_s is not None else None
        next_status = t0 + status_every_ns
        self._window = (t0, 0)
        try:
            while not stop.is_set() and not self.ended:
                now = self.pacer.wait_next()
                self.tick(now)
                self.stats.record(now, self.pacer.missed)
                if self.server_pace is not None and self.server_pace.due(now):
                    self.device.pace = self.server_pace.update(now, self.inbox.accepted)
                if end_ns is not None and now >= end_ns:
                    break
                if until is not None and until(self):
                    break
                if on_status is not None and now >= next_status:
                    if self.pacer.time_left_ns() > 300_000:  # only in a tick's spare time
                        next_status = now + status_every_ns
                        on_status(self.status(now))
                elif now >= next_gc and self.pacer.time_left_ns() > 400_000:
                    next_gc = now + 100_000_000
                    gc.collect(0)
        finally:
            gc.unfreeze()
            if gc_was_enabled:
                gc.enable()
            self.device.set_force(ZERO3.copy())
            if self.cfg.realtime_priority > 0:
                lower_process_threads(self.realtime.boosted_threads)
                undo_realtime()
        return self.report()

    # ---------------------------------------------------------------- reporting

    def status(self, now_ns: int | None = None) -> dict[str, Any]:
        now_ns = time.monotonic_ns() if now_ns is None else now_ns
        t_prev, n_prev = getattr(self, "_window", (now_ns, 0))
        span = (now_ns - t_prev) * 1e-9
        rate = (self.stats.ticks - n_prev) / span if span > 0 else 0.0
        self._window = (now_ns, self.stats.ticks)
        age = (now_ns - self._last_update_ns) * 1e-9 if self._last_update_ns else None
        return {
            "rate_hz": rate,
            "rtt_ms": self.rtt_ms,
            "force_n": float(np.linalg.norm(self.force)),
            "update_age_ms": None if age is None else age * 1e3,
            "watchdog": self.watchdog.state,
            "gain": self.watchdog.gain,
            "connected": self.link.connected,
            "missed": self.pacer.missed,
            "refused": self.inbox.refused_total,
            "server_refusals": self.inbox.server_refusals,
            "paused": bool(self.server_flags & FORCE_PAUSED),
            "ended": self.ended,
            "passivity_activations": self.guard.activations,
        }

    def update_age_s(self) -> float | None:
        """Seconds since the last good server update (None: none yet); read-only."""
        if not self._last_update_ns:
            return None
        return (time.monotonic_ns() - self._last_update_ns) * 1e-9

    def rtt_summary(self) -> dict[str, float]:
        n = min(self._rtt_n, len(self._rtt))
        if n == 0:
            return {}
        r = self._rtt[:n]
        return {"rtt_p50_ms": float(np.percentile(r, 50)),
                "rtt_p99_ms": float(np.percentile(r, 99)), "rtt_max_ms": float(r.max())}

    def report(self) -> dict[str, Any]:
        rt = self.realtime or RealtimeReport()
        return {
            "device": self.device.name,
            "rate_hz_nominal": self.cfg.rate_hz,
            **self.stats.summary(),
            **self.rtt_summary(),
            "poses_sent": self.sent,
            "poses_unsent": self.unsent,
            "forces_accepted": self.inbox.accepted,
            **({"sim_pace": float(self.server_pace.pace)} if self.server_pace else {}),
            "forces_refused": dict(self.inbox.refused),
            "server_refusals": self.inbox.server_refusals,
            "watchdog_trips": self.watchdog.trips,
            "watchdog_recoveries": self.watchdog.recoveries,
            "force_clamped_ticks": self.clamped_ticks,
            "force_slew_limited_ticks": self.slew.limited,
            "nonfinite_ticks": self.nonfinite_ticks,
            "passivity_activations": self.guard.activations,
            "passivity_dissipated_j": self.guard.dissipated,
            "link_opens": self.link.opens,
            "scheduler": rt.scheduler,
            "boosted_threads": len(rt.boosted_threads),
            "realtime_notes": rt.notes,
        }
