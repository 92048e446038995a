"""Tool pose and force sampled at 100 Hz of simulated time, sent in batches of ~0.1 s.

A sample's pose is the tick's; its force is the mean over the ticks since the previous
sample, as a load cell's anti-aliased reading would be (the per-tick SPH force spikes; see
fillsim.server.exercise.force_excursions)."""

from __future__ import annotations

import numpy as np
from fillsim.schemas.control import TelemetryBatch, TelemetrySample


class TelemetryBuffer:
    def __init__(self, session_id: str, sample_hz: float = 100.0, batch_s: float = 0.1) -> None:
        self.session_id = session_id
        self.sample_period = 1.0 / sample_hz
        self.batch_s = batch_s
        self._samples: list[TelemetrySample] = []
        self._next_t = 0.0
        self._force_sum = np.zeros(3)
        self._force_ticks = 0
        self._last_flush_wall: float | None = None
        # The whole attempt's force log (t, fx, fy, fz) for scoring condensation.
        self._log: list[tuple[float, float, float, float]] = []

    def reset(self) -> None:
        self._samples.clear()
        self._log.clear()
        self._next_t = 0.0
        self._force_sum[:] = 0.0
        self._force_ticks = 0

    def offer(self, t: float, position, quaternion, force) -> tuple[float, float, float] | None:
        """Called every tick; keeps one sample per 1/sample_hz of simulated time and returns
        its (window-mean) force when this tick made one."""
        self._force_sum += np.asarray(force, dtype=np.float64)
        self._force_ticks += 1
        if t + 1e-12 < self._next_t:
            return None
        self._next_t = t + self.sample_period
        mean = self._force_sum / self._force_ticks
        self._force_sum[:] = 0.0
        self._force_ticks = 0
        f = (float(mean[0]), float(mean[1]), float(mean[2]))
        self._samples.append(TelemetrySample(
            t=float(t),
            position=tuple(float(x) for x in position),
            quaternion=tuple(float(x) for x in quaternion),
            force=f,
        ))
        self._log.append((float(t), *f))
        return f

    def due(self, wall_now: float) -> bool:
        if self._last_flush_wall is None:
            self._last_flush_wall = wall_now
        return bool(self._samples) and wall_now - self._last_flush_wall >= self.batch_s

    def flush(self, wall_now: float) -> TelemetryBatch | None:
        self._last_flush_wall = wall_now
        if not self._samples:
            return None
        batch = TelemetryBatch(session_id=self.session_id, samples=self._samples)
        self._samples = []
        return batch

    def force_log(self) -> np.ndarray:
        """(n, 4) float64 rows of t, fx, fy, fz."""
        if not self._log:
            return np.zeros((0, 4), np.float64)
        return np.asarray(self._log, np.float64)
