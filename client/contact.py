"""The local contact model the server sends, and the proxy the device is coupled to.

Between server updates the client renders the material from an intermediate
representation (Adachi et al. 1995; Mark et al. 1996): at the server's proxy position x0
the material pushed with force F0; along the contact normal n it stiffens with k (N/m).
Writing s = (x - x0) . n, the normal part is f_n(s) = max(0, f_n0 - k s) (a plane spring
anchored where the server's force vanishes; an adhesive pull, f_n0 < 0, is held as is) and
the tangential part (drag, shear) is held and fades with the normal part. Out of contact
a negative penetration is the gap to the surface: f_n(s) = max(0, k (penetration - s)), so
a fast approach between two updates meets the surface where it is.

The proxy is massless and quasi-static: the coupling spring K pulls it to the device,
the local model pushes it out, K (x_d - x_p) + F(x_p) = 0, solved in closed form. The hand
then feels F(x_p) (plus the coupling damper): the series stiffness K k / (K + k) <= K, so
however stiff the material, the hand never sees more than the coupling allows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ZERO3 = np.zeros(3)


@dataclass(frozen=True)
class ContactModel:
    force: np.ndarray  # (3,) N, F0 at x0
    normal: np.ndarray  # (3,) unit, or zeros when the server reports no contact normal
    stiffness: float  # N/m, >= 0
    penetration: float  # m, as reported (shown in the status; the plane comes from F0, k)
    origin: np.ndarray  # (3,) m, x0: where the server placed the tool

    @staticmethod
    def free(origin: np.ndarray | None = None) -> ContactModel:
        return ContactModel(ZERO3, ZERO3, 0.0, 0.0, ZERO3 if origin is None else origin)

    @property
    def compliance(self) -> float:
        """m/N of the material part, for the passivity guard's energy cap."""
        return 1.0 / self.stiffness if self.stiffness > 0.0 else 0.0

    def solve(self, x_d: np.ndarray, k_c: float) -> tuple[np.ndarray, np.ndarray]:
        """Proxy position and the material force on it, for the device at x_d."""
        n = self.normal
        if self.stiffness <= 0.0 or not n.any():
            # No local spring: hold the server's force (proxy offset by F/K).
            return x_d + self.force / k_c, self.force
        f_n0 = float(self.force @ n)
        f_t = self.force - f_n0 * n
        s_d = float((x_d - self.origin) @ n)
        if f_n0 <= 0.0 and self.penetration <= 0.0:
            # Not in contact: the surface lies a gap of -penetration ahead along -n.
            # Spring of k from there on: f_n = k (penetration - s), zero until reached.
            f_anchor = self.stiffness * self.penetration
        else:
            f_anchor = f_n0
        if f_n0 < 0.0 and self.penetration > 0.0:
            f_n = f_n0  # adhesion inside the material: held, no spring pulling it deeper
        else:
            s_p = (k_c * s_d + f_anchor) / (k_c + self.stiffness)
            f_n = max(f_anchor - self.stiffness * s_p, 0.0)  # 0: the device left the plane
            # Drag and shear fade with the contact instead of lingering after it ends.
            at_origin = f_anchor * k_c / (k_c + self.stiffness)
            if at_origin > 0.0:
                f_t = f_t * min(f_n / at_origin, 1.0)
        f = f_t + f_n * n
        return x_d + f / k_c, f


class Proxy:
    """Blends from the previous model to a new one over a short time, so forces never jump."""

    def __init__(self, k_c: float, b_c: float, period_s: float, blend_max_s: float = 0.01,
                 blend_min_s: float = 0.003) -> None:
        self.k_c = k_c
        self.b_c = b_c
        self.T = period_s
        self.blend_max_s = blend_max_s
        self.blend_min_s = min(blend_min_s, blend_max_s)
        self.old = ContactModel.free()
        self.new = ContactModel.free()
        self.blend_s = 0.0  # length of the current blend
        self.since_s = 0.0  # time since the new model arrived
        self._ext_prev: np.ndarray | None = None
        self._ext_rate = np.zeros(3)
        self.position = np.zeros(3)
        self._snap = False  # the next model is taken as it is (after clear())

    def set_model(self, model: ContactModel, interval_s: float) -> None:
        """A fresh server update; blend over about one update interval (capped)."""
        self.old = model if self._snap else self._current_snapshot()
        self.new = model
        self.blend_s = min(max(interval_s, self.blend_min_s, self.T), self.blend_max_s)
        self.since_s = 0.0
        self._snap = False

    def clear(self) -> None:
        """Forget the material (server gone): the proxy snaps back onto the device. The
        next model is not blended in from that: there is nothing to blend from (the hand
        feels no force until the watchdog ramps it in), and a blend would pull the proxy
        through the device's position, perhaps deep in the material, on the way."""
        self.old = self.new = ContactModel.free()
        self._ext_prev = None
        self._ext_rate = np.zeros(3)
        self._snap = True

    def _alpha(self) -> float:
        if self.blend_s <= 0.0:
            return 1.0
        return min(self.since_s / self.blend_s, 1.0)

    def _current_snapshot(self) -> ContactModel:
        # The blend in progress is collapsed into the new model's parameters weighted by
        # alpha: exact for the force at the current point, which is what continuity needs.
        a = self._alpha()
        if a >= 1.0:
            return self.new
        o, n = self.old, self.new
        normal = (1 - a) * o.normal + a * n.normal
        norm = float(np.linalg.norm(normal))
        return ContactModel(
            force=(1 - a) * o.force + a * n.force,
            normal=normal / norm if norm > 1e-9 else ZERO3,
            stiffness=(1 - a) * o.stiffness + a * n.stiffness,
            penetration=(1 - a) * o.penetration + a * n.penetration,
            origin=(1 - a) * o.origin + a * n.origin,
        )

    def step(self, x_d: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """Advance one tick: proxy position, force for the hand, compliance (m/N)."""
        a = self._alpha()
        x_new, f_new = self.new.solve(x_d, self.k_c)
        if a < 1.0:
            x_old, f_old = self.old.solve(x_d, self.k_c)
            x_p = (1 - a) * x_old + a * x_new
            f = (1 - a) * f_old + a * f_new
            comp = (1 - a) * self.old.compliance + a * self.new.compliance
        else:
            x_p, f, comp = x_new, f_new, self.new.compliance
        self.since_s += self.T
        # Coupling damper on the spring's extension rate: zero in free space, damps
        # contact transients. First-order filtered difference (about 160 Hz corner).
        ext = x_p - x_d
        if self._ext_prev is not None:
            raw = (ext - self._ext_prev) / self.T
            beta = min(1.0, self.T * 2 * np.pi * 160.0)
            self._ext_rate = self._ext_rate + beta * (raw - self._ext_rate)
        self._ext_prev = ext
        self.position = x_p
        return x_p, f + self.b_c * self._ext_rate, comp + 1.0 / self.k_c
