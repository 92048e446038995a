"""Pacing of the haptic loop and the statistics of its own timing.

Absolute deadlines (t0 + k*T, never "sleep T after the last tick", so errors do not
accumulate); the OS sleep ends `spin_s` before a deadline and the rest is a busy wait on
the monotonic clock, because a plain sleep on Linux overshoots by 50-100 us (timer slack,
wake-up latency). A tick more than one period late is counted as missed and skipped: the
loop keeps its phase rather than bursting to catch up.
"""

from __future__ import annotations

import ctypes
import os
import sys
import threading
import time
from dataclasses import dataclass, field

import numpy as np

PR_SET_TIMERSLACK = 29  # linux/prctl.h
DEFAULT_SPIN_S = 0.0004  # covers the OS sleep's usual 50-100 us overshoot with margin
MIN_RATE_HZ, MAX_RATE_HZ = 10.0, 10_000.0  # loop rates the Pacer accepts


@dataclass
class RealtimeReport:
    """What the loop thread managed to get from the OS (each item best effort)."""

    scheduler: str = "SCHED_OTHER"
    boosted_threads: list[int] = field(default_factory=list)
    affinity: list[int] | None = None
    timer_slack_ns: int | None = None
    notes: list[str] = field(default_factory=list)


def make_realtime(priority: int = 10, cpu: int | None = None) -> RealtimeReport:
    """Ask for SCHED_FIFO, a CPU and 1 ns timer slack for the calling thread.

    Each step falls back cleanly when not permitted (no root, no CAP_SYS_NICE, other OS);
    the report says what was granted so the status line and the benchmark can show it.
    """
    report = RealtimeReport()
    if priority > 0 and hasattr(os, "sched_setscheduler"):
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            report.scheduler = f"SCHED_FIFO({priority})"
        except (PermissionError, OSError) as exc:
            report.notes.append(f"SCHED_FIFO refused ({exc.strerror or exc}); normal scheduling")
    if cpu is not None and hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, {cpu})
        except OSError as exc:
            report.notes.append(f"affinity to CPU {cpu} refused ({exc})")
    if hasattr(os, "sched_getaffinity"):
        report.affinity = sorted(os.sched_getaffinity(0))
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            if libc.prctl(PR_SET_TIMERSLACK, 1, 0, 0, 0) == 0:
                report.timer_slack_ns = 1
        except (OSError, AttributeError) as exc:
            report.notes.append(f"timer slack unchanged ({exc})")
    return report


def boost_process_threads(priority: int) -> list[int]:
    """SCHED_FIFO at `priority` for every other thread of this process (zenoh's runtime,
    the link supervisor); returns the ids of the threads raised.

    The loop shares locks with them (the GIL, zenoh's transmit queue). A normal-priority
    thread preempted by another process while holding one stalls the loop for a whole
    time slice (priority inversion: up to ~10 ms on a loaded 2-core box); at real-time
    priority, below the loop's, they finish their few microseconds first.
    """
    if priority <= 0 or not hasattr(os, "sched_setscheduler"):
        return []
    me = threading.get_native_id()
    raised: list[int] = []
    try:
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return []
    for tid in tids:
        if tid == me:
            continue
        try:
            if os.sched_getscheduler(tid) == os.SCHED_OTHER:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
                raised.append(tid)
        except OSError:
            pass  # not permitted, or the thread has exited
    return raised


def lower_process_threads(tids: list[int]) -> None:
    """Undo boost_process_threads for these threads (the loop has stopped)."""
    for tid in tids:
        try:
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass  # the thread has exited


def undo_realtime() -> None:
    """Back to normal scheduling (the thread may go on to do non-real-time work)."""
    if hasattr(os, "sched_setscheduler"):
        try:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass


class Pacer:
    """Wakes the caller at t0 + k*period with sleep-then-spin."""

    def __init__(self, rate_hz: float, spin_s: float = DEFAULT_SPIN_S) -> None:
        if not MIN_RATE_HZ <= rate_hz <= MAX_RATE_HZ:
            raise ValueError(f"loop rate {rate_hz:g} Hz is outside "
                             f"{MIN_RATE_HZ:g}-{MAX_RATE_HZ:g} Hz")
        self.period_ns = int(round(1e9 / rate_hz))
        self.spin_ns = int(spin_s * 1e9)
        self.t0_ns = 0
        self.k = 0
        self.missed = 0

    @property
    def period_s(self) -> float:
        return self.period_ns * 1e-9

    def start(self, now_ns: int | None = None) -> int:
        self.t0_ns = time.monotonic_ns() if now_ns is None else now_ns
        self.k = 0
        self.missed = 0
        return self.t0_ns

    def deadline_ns(self) -> int:
        return self.t0_ns + self.k * self.period_ns

    def wait_next(self) -> int:
        """Sleep and spin until the next deadline; return the wake-up time (ns)."""
        self.k += 1
        deadline = self.t0_ns + self.k * self.period_ns
        now = time.monotonic_ns()
        if now > deadline + self.period_ns:
            # More than a whole period late: skip the deadlines we cannot meet.
            skipped = (now - deadline) // self.period_ns
            self.missed += int(skipped)
            self.k += int(skipped)
            deadline = self.t0_ns + self.k * self.period_ns
        sleep_ns = deadline - now - self.spin_ns
        if sleep_ns > 0:
            time.sleep(sleep_ns * 1e-9)
        now = time.monotonic_ns()
        while now < deadline:
            now = time.monotonic_ns()
        return now

    def time_left_ns(self) -> int:
        """Time until the next deadline, for optional work after a tick's own work."""
        return self.t0_ns + (self.k + 1) * self.period_ns - time.monotonic_ns()


class LoopStats:
    """Wake-up times of the ticks, kept in a preallocated ring for percentiles."""

    def __init__(self, period_ns: int, capacity: int = 1 << 17) -> None:
        self.period_ns = period_ns
        self._wake = np.zeros(capacity, np.int64)
        self._n = 0
        self.ticks = 0
        self.missed = 0
        self.first_ns = 0
        self.last_ns = 0

    def record(self, wake_ns: int, missed_total: int) -> None:
        if self.ticks == 0:
            self.first_ns = wake_ns
        self._wake[self._n % len(self._wake)] = wake_ns
        self._n += 1
        self.ticks += 1
        self.last_ns = wake_ns
        self.missed = missed_total

    def reset(self) -> None:
        self._n = 0
        self.ticks = 0
        self.missed = 0

    def summary(self) -> dict[str, float]:
        """Achieved rate and period error (|actual period - nominal|) p50/p99/max in us."""
        n = min(self._n, len(self._wake))
        if n < 3:
            return {"ticks": float(self.ticks), "missed": float(self.missed)}
        if self._n <= len(self._wake):
            wake = self._wake[:n]
        else:
            start = self._n % len(self._wake)
            wake = np.concatenate([self._wake[start:], self._wake[:start]])
        periods = np.diff(wake)
        # A skipped deadline shows as a period of k*T; its error counts once as a miss.
        err = np.abs(periods - self.period_ns) / 1e3
        span_s = (self.last_ns - self.first_ns) * 1e-9
        expected = self.ticks + self.missed
        return {
            "ticks": float(self.ticks),
            "missed": float(self.missed),
            "missed_fraction": self.missed / expected if expected else 0.0,
            "rate_hz": (self.ticks - 1) / span_s if span_s > 0 else 0.0,
            "period_error_p50_us": float(np.percentile(err, 50)),
            "period_error_p99_us": float(np.percentile(err, 99)),
            "period_error_max_us": float(err.max()),
        }
