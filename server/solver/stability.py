"""Time-step bound of a scene: CFL on the pressure wave speed, force and viscous limits.

Weakly compressible SPH with P = K_P (rho - rho_init) has sound speed c = sqrt(K_P) (the
slope dP/drho). The three bounds (Monaghan 1992; Becker & Teschner 2007 for the factors):
  CFL      dt <= 0.4 h / (c + v_max)
  force    dt <= 0.25 sqrt(h / a_max)
  viscous  dt <= 0.125 h^2 / nu_max, nu = mu / rho_init
"""

from __future__ import annotations

import math

import numpy as np

from .types import Kind, StabilityReport

CFL_FACTOR = 0.4
FORCE_FACTOR = 0.25
VISCOUS_FACTOR = 0.125


def stability_bounds(
    *,
    dt: float,
    h: float,
    kinds: np.ndarray,
    k_pressure: np.ndarray,
    viscosity: np.ndarray,
    rest_density: np.ndarray,
    velocities: np.ndarray,
    accelerations: np.ndarray,
    gravity,
) -> StabilityReport:
    live = kinds != Kind.EMPTY
    moving = kinds == Kind.FILLING
    # walls and the tool enter the pair pressure (P_i + P_j)/2, so their gains count too
    kp = float(np.max(k_pressure[live])) if live.any() else 0.0
    c = math.sqrt(max(kp, 0.0))
    v_max = float(np.max(np.linalg.norm(velocities[moving], axis=1))) if moving.any() else 0.0
    a_meas = (
        float(np.max(np.linalg.norm(accelerations[moving], axis=1))) if moving.any() else 0.0
    )
    a_max = max(a_meas, float(np.linalg.norm(np.asarray(gravity, np.float64))))
    if moving.any():
        nu = viscosity[moving] / np.maximum(rest_density[moving], 1e-12)
        nu_max = float(np.max(nu))
    else:
        nu_max = 0.0
    if not (math.isfinite(v_max) and math.isfinite(a_meas)):
        # inf or NaN in the filling's motion: no dt is stable (NaN compares false with
        # every bound, so without this a NaN scene read as ok)
        return StabilityReport(
            dt=dt, dt_max=0.0, dt_cfl=0.0, dt_force=0.0, dt_viscous=0.0, wave_speed=c,
            v_max=v_max, a_max=a_max, ok=False,
            warnings=[f"non-finite filling velocity or acceleration (v_max {v_max}, a_max "
                      f"{a_meas}): no time step is stable; the scene will blow up"])
    inf = float("inf")
    dt_cfl = CFL_FACTOR * h / (c + v_max) if (c + v_max) > 0 else inf
    dt_force = FORCE_FACTOR * math.sqrt(h / a_max) if a_max > 0 else inf
    dt_visc = VISCOUS_FACTOR * h * h / nu_max if nu_max > 0 else inf
    dt_max = min(dt_cfl, dt_force, dt_visc)
    rep = StabilityReport(
        dt=dt, dt_max=dt_max, dt_cfl=dt_cfl, dt_force=dt_force, dt_viscous=dt_visc,
        wave_speed=c, v_max=v_max, a_max=a_max,
    )
    for name, bound in (("CFL (pressure wave)", dt_cfl), ("force", dt_force),
                        ("viscous", dt_visc)):
        if dt > bound:
            rep.ok = False
            rep.warnings.append(f"dt={dt:.3g} s exceeds the {name} bound {bound:.3g} s")
    return rep
