"""Excessive-force excursions, counted the same way live (worker) and in the scores.

The SPH tool force changes from one 1 ms tick to the next as particles enter and leave the
tool's support, with single-tick spikes several times the mean. What a student controls,
and what a load cell under the tooth reports, is the force averaged over a few ms: voluntary
hand force varies at up to ~10 Hz (Brooks 1990, "Telerobotic response requirements", IEEE
SMC). So force is judged on 10 ms window means (the telemetry's 100 Hz samples), and an
excursion is one stretch above the limit: it starts when a sample exceeds the limit and
ends only when a sample falls below RELEASE_SHARE of it, so a press hovering at the limit
counts once.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

WINDOW_S = 0.01  # the 100 Hz of the telemetry samples
RELEASE_SHARE = 0.8  # an excursion ends below this share of the limit


class ExcursionCounter:
    """Hysteresis over successive force magnitudes (N): one count per excursion."""

    def __init__(self) -> None:
        self.over = False
        self.count = 0

    def reset(self) -> None:
        self.over = False
        self.count = 0

    def update(self, magnitude: float, limit: float) -> bool:
        """True when this sample starts a new excursion above `limit`."""
        if not self.over and magnitude > limit:
            self.over = True
            self.count += 1
            return True
        if self.over and magnitude < RELEASE_SHARE * limit:
            self.over = False
        return False


def count_excursions(magnitudes: Iterable[float], limit: float) -> int:
    counter = ExcursionCounter()
    for m in magnitudes:
        counter.update(float(m), limit)
    return counter.count


def window_means(t: np.ndarray, values: np.ndarray, window_s: float = WINDOW_S
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Means of `values` (n, ...) over consecutive windows of `window_s` of `t`; returns the
    windows' last times and their means. A log already at one sample per window (the
    worker's telemetry) comes back unchanged."""
    t = np.asarray(t, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    if len(t) != len(values):
        raise ValueError(f"{len(t)} times for {len(values)} values")
    if len(t) == 0:
        return t, values
    # Windows from the first sample on; the slack (1e-3 of a window) keeps samples taken
    # every 10 ms of a summed float clock (0.0299999...) one to a window.
    edges = np.floor((t - t[0]) / window_s + 1e-3).astype(np.int64)
    starts = np.flatnonzero(np.diff(edges, prepend=edges[0] - 1))
    counts = np.diff(np.append(starts, len(t)))
    sums = np.add.reduceat(values, starts, axis=0)
    shape = (-1,) + (1,) * (values.ndim - 1)
    return t[starts + counts - 1], sums / counts.reshape(shape)
