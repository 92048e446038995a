"""The tool pose sent to the server: the proxy, low-passed over a few milliseconds.

The proxy is massless: it sits where the coupling spring balances the local contact
model, F / K_c from the device (1 mm per newton at the default 1 000 N/m). The model's
normal is the direction of the latest SPH force, which swings from update to update as
particles rearrange, so in contact the proxy, and the simulated tool placed at it, jumped
by tenths of a millimetre every few milliseconds and stirred up the very force noise that
moved it. The hand still feels the proxy's force unfiltered; only the pose that drives the
simulation is smoothed (first order, time constant tau). Along the normal that loop has a
gain k / (K_c + k) < 1, so the lag cannot destabilise it.
"""

from __future__ import annotations

import numpy as np

DEFAULT_POSE_SMOOTHING_S = 0.008


class SentPoseFilter:
    def __init__(self, tau_s: float) -> None:
        if not np.isfinite(tau_s) or tau_s < 0.0:
            raise ValueError(f"pose smoothing time constant must be >= 0 s, not {tau_s}")
        self.tau_s = float(tau_s)
        self._x: np.ndarray | None = None

    def update(self, x: np.ndarray, dt_s: float) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        if self._x is None or self.tau_s == 0.0 or not np.all(np.isfinite(self._x)):
            self._x = x.copy()  # x may be the caller's array
        else:
            alpha = dt_s / (self.tau_s + dt_s) if dt_s > 0.0 else 0.0
            self._x = self._x + alpha * (x - self._x)
        return self._x  # rebound each update, never changed in place: safe to hand out
