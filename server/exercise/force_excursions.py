"""Excessive-force excursions, counted the same way live (worker) and in the scores.

The SPH tool force changes from one 1 ms tick to the next as particles enter and leave the
tool's support, with single-tick spikes several times the mean, and the instrument jolts
against the paste at tens of Hz. What a student controls is slower: voluntary hand force
varies at up to ~10 Hz (Brooks 1990, "Telerobotic response requirements", IEEE SMC). So
force is recorded as 10 ms means (the telemetry's 100 Hz samples, what a load cell would
read) and judged on the trailing mean of the last 50 ms of them (half a 10 Hz period): an
excursion starts when that exceeds the limit and ends only when it falls below
RELEASE_SHARE of it, so a press hovering at the limit counts once.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable

import numpy as np

WINDOW_S = 0.01  # the 100 Hz of the telemetry samples
CONTROL_SAMPLES = 5  # trailing samples judged together: 50 ms
RELEASE_SHARE = 0.8  # an excursion ends below this share of the limit


class ExcursionCounter:
    """Hysteresis over the trailing mean of successive force samples (N, 3-vectors):
    one count per excursion."""

    def __init__(self, samples: int = CONTROL_SAMPLES) -> None:
        self._recent: deque[np.ndarray] = deque(maxlen=samples)
        self.over = False
        self.count = 0
        self.mean = np.zeros(3)  # the last trailing mean, N (what the HUD's gauge shows)
        self.magnitude = 0.0  # its magnitude

    def reset(self) -> None:
        self._recent.clear()
        self.over = False
        self.count = 0
        self.mean = np.zeros(3)
        self.magnitude = 0.0

    def update(self, force, limit: float) -> bool:
        """Feed one sample's force; True when it starts a new excursion above `limit`."""
        self._recent.append(np.asarray(force, dtype=np.float64).reshape(3))
        self.mean = mean = sum(self._recent) / self._recent.maxlen  # none before the first
        self.magnitude = m = math.sqrt(float(mean @ mean))
        if not self.over and m > limit:
            self.over = True
            self.count += 1
            return True
        if self.over and m < RELEASE_SHARE * limit:
            self.over = False
        return False


def count_excursions(forces: Iterable, limit: float, samples: int = CONTROL_SAMPLES) -> int:
    """Excursions in a sequence of force samples (3-vectors, one per WINDOW_S)."""
    counter = ExcursionCounter(samples)
    for f in forces:
        counter.update(f, limit)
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
