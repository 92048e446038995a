"""One student's attempt at an exercise: owns its solver scene while it runs.

The server steps the solver; the attempt adds increments (dispense), runs the curing
light (cure), moves curing and amalgam setting forward with simulated time (advance),
logs the instrument force and scores the state. Forces in the log are the real
instrument forces (solver force x built.force_scale, see materials.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from fillsim.schemas.scores import Scores

from .build import BuiltExercise
from .curing import STIFFEN, dose_rate, hardening, lit, required_dose
from .dispensing import place_increment
from .errors import CureRefused, DispenseRefused
from .scoring import compute_scores
from .tools import quat_rotate, tool_world

# Setting material grows stiffer and more viscous, but an explicit step stays stable only
# while nu = mu / rho <= 0.125 h^2 / dt (the solver's viscous bound): at 4x the paste's
# viscosity the CPU worker's dt was 2.3x past it and a curing increment blew apart. The
# rise stops at this share of the bound (half: with K_P rising too, the pressure and
# viscous limits add up; 0.8 still blew up an amalgam); cured particles turn rigid anyway.
VISCOUS_BOUND_SHARE = 0.5

FILLING, WALL, TOOL, EMPTY = 1, 2, 3, 0


@dataclass
class _Light:
    origin: np.ndarray
    direction: np.ndarray
    remaining_s: float


class Attempt:
    """Attempt(built, solver, scene_id): scene_id None adds built.spec to the solver."""

    def __init__(self, built: BuiltExercise, solver, scene_id: int | None = None) -> None:
        self.built = built
        self.solver = solver
        self.scene_id = solver.add_scene(built.spec) if scene_id is None else scene_id
        spec = built.spec
        cap = int(spec.capacity)
        n = len(spec.kinds)
        self.kinds = np.zeros(cap, np.int32)
        self.kinds[:n] = spec.kinds
        self.tags = np.zeros(cap, np.int32)
        self.born = np.zeros(cap)  # simulated time each slot was dispensed
        self.dose = np.zeros(cap)
        self.base_kp = np.zeros(cap, np.float32)
        self.base_mu = np.zeros(cap, np.float32)
        self.time_s = 0.0
        self.increments = 0
        self.force_log: list[tuple[float, float, float, float]] = []
        self.light: _Light | None = None
        self.tool_position = np.asarray(built.park_position, dtype=np.float64)
        self.tool_quaternion = np.array([0.0, 0.0, 0.0, 1.0])
        # Placed, not moved: a fresh scene's tool is at the origin, and a move would drag it
        # to the park position through the material over the first step (at m/s).
        solver.place_tool(self.scene_id, self.tool_position, self.tool_quaternion)

    # ---- instrument ---------------------------------------------------------------------
    @property
    def tool(self):
        return self.built.tools[self.built.active_tool]

    def set_tool_pose(self, position, quaternion) -> None:
        self.tool_position = np.asarray(position, dtype=np.float64)
        self.tool_quaternion = np.asarray(quaternion, dtype=np.float64)
        self.solver.set_tool_pose(self.scene_id, self.tool_position, self.tool_quaternion)

    def record_force(self, state) -> None:
        f = np.asarray(state.tool_force, dtype=np.float64) * self.built.force_scale
        self.force_log.append((float(state.time), float(f[0]), float(f[1]), float(f[2])))

    def _state(self, state):
        return state if state is not None else self.solver.read()[self.scene_id]

    # ---- dispensing ---------------------------------------------------------------------
    def dispense_tip(self) -> np.ndarray:
        """Where the material leaves the dispenser now."""
        if self.built.active_tool == "dispenser_tip":
            out = self.tool.exit_direction
            step = quat_rotate(self.tool_quaternion, out) * self.built.particle_size
            return self.tool_position + step
        return np.asarray(self.built.dispenser_tip, dtype=np.float64)

    def dispense(self, volume_m3: float | None = None, *, state=None, tip=None) -> int:
        """Place one increment of the exercise's material; returns its number (tag)."""
        b, p = self.built, self.built.params
        disp = b.exercise.dispenser
        vol = disp.increment_volume_m3 if volume_m3 is None else float(volume_m3)
        if not np.isfinite(vol) or vol <= 0:
            raise DispenseRefused(f"volume must be positive, got {vol}")
        if vol > disp.max_increment_volume_m3:
            raise DispenseRefused(f"{vol:.3g} m^3 is more than the dispenser gives at once "
                                  f"({disp.max_increment_volume_m3:.3g} m^3)")
        n = int(round(vol / p.spacing**3))
        free = int((self.kinds == EMPTY).sum())
        if n > free:
            raise DispenseRefused(f"particle budget: the increment needs {n} particles, "
                                  f"{free} of the scene's budget are left")
        st = self._state(state)
        live = st.kinds != EMPTY
        filling = st.positions[live & (st.kinds == FILLING)]
        boundary = np.concatenate([
            st.positions[live & (st.kinds == WALL)],
            tool_world(self.tool.points, self.tool_position, self.tool_quaternion),
        ])
        lo, hi = (np.asarray(x) for x in b.spec.bounds)
        where = self.dispense_tip() if tip is None else np.asarray(tip, dtype=np.float64)
        pos = place_increment(n, where, p.spacing, filling, boundary, b.target, (lo, hi))
        tag = self.increments + 1
        from fillsim.server.solver import BudgetExceeded

        try:
            slots = self.solver.add_particles(
                self.scene_id, pos, kind=FILLING, mass=p.mass, rest_density=p.rest_density,
                k_pressure=p.k_pressure, k_adhesion=p.k_adhesion, viscosity=p.viscosity,
                tags=tag)
        except BudgetExceeded as exc:
            raise DispenseRefused(f"particle budget: {exc}") from exc
        self.increments = tag
        self.kinds[slots] = FILLING
        self.tags[slots] = tag
        self.born[slots] = self.time_s
        self.dose[slots] = 0.0
        self.base_kp[slots] = p.k_pressure
        self.base_mu[slots] = p.viscosity
        return tag

    # ---- curing and setting -------------------------------------------------------------
    def cure(self, position, direction, *, exposure_s: float | None = None) -> None:
        """Switch the curing light on at position, pointing along direction."""
        mat = self.built.material
        if not mat.light_cure:
            raise CureRefused(f"{mat.label} is not light-cured: it sets chemically with time")
        d = np.asarray(direction, dtype=np.float64)
        if not np.all(np.isfinite(d)) or np.linalg.norm(d) < 1e-12:
            raise CureRefused("the light direction must be a non-zero vector")
        cur = self.built.exercise.curing
        t = exposure_s or cur.exposure_s or mat.cure_time_s
        self.light = _Light(np.asarray(position, dtype=np.float64), d / np.linalg.norm(d), t)

    def advance(self, dt_s: float, *, state=None) -> None:
        """Move curing (light on) or amalgam setting forward by dt_s of simulated time."""
        if dt_s < 0:
            raise ValueError("dt_s must be >= 0")
        self.time_s += dt_s
        mat = self.built.material
        soft = np.nonzero(self.kinds == FILLING)[0]
        if len(soft) == 0:
            if self.light is not None:
                self.light.remaining_s -= dt_s
                self.light = None if self.light.remaining_s <= 0 else self.light
            return
        if mat.light_cure:
            if self.light is None:
                return
            st = self._state(state)
            use = min(dt_s, self.light.remaining_s)
            cur = self.built.exercise.curing
            inside, axial = lit(st.positions[soft].astype(np.float64), self.light.origin,
                                self.light.direction, np.radians(cur.cone_half_angle_deg),
                                cur.range_m)
            self.dose[soft] += use * dose_rate(axial, inside, mat.depth_of_cure_m)
            self.light.remaining_s -= dt_s
            if self.light.remaining_s <= 0:
                self.light = None
            c = np.clip(self.dose[soft] / required_dose(mat.cure_time_s), 0.0, 1.0)
            changed = inside
            factor = 1.0 + (STIFFEN - 1.0) * c
        else:
            age = self.time_s - self.born[soft]
            factor = hardening(age, mat.working_time_s)
            c = np.where(age >= mat.set_time_s, 1.0, 0.0)
            changed = np.ones(len(soft), dtype=bool)
        idx = soft[changed]
        if len(idx) == 0:
            return
        f = factor[changed]
        done = c[changed] >= 1.0
        p = self.built.params
        mu_cap = self.viscosity_cap()
        if (~done).any():
            soft_idx = idx[~done]
            self.solver.set_particle_properties(
                self.scene_id, soft_idx, k_pressure=self.base_kp[soft_idx] * f[~done],
                viscosity=np.minimum(self.base_mu[soft_idx] * f[~done], mu_cap))
        if done.any():
            self.solver.set_particle_properties(
                self.scene_id, idx[done], kind=WALL, k_pressure=p.k_pressure_wall,
                viscosity=min(p.viscosity * STIFFEN, mu_cap))
            self.kinds[idx[done]] = WALL

    def viscosity_cap(self) -> float:
        """Highest viscosity (Pa s, scaled) setting material may reach at the solver's dt."""
        from fillsim.server.solver.stability import VISCOUS_FACTOR

        dt = getattr(self.solver, "dt", None)
        if not dt:
            return float("inf")
        p = self.built.params
        return VISCOUS_BOUND_SHARE * VISCOUS_FACTOR * p.h**2 * p.rest_density / float(dt)

    # ---- scores -------------------------------------------------------------------------
    def scores(self, state=None, force_log=None) -> Scores:
        st = self._state(state)
        b = self.built
        log = np.asarray(self.force_log if force_log is None else force_log, dtype=np.float64)
        return compute_scores(
            exercise=b.exercise, target=b.target, particle_size=b.particle_size,
            wall_positions=b.wall_positions, positions=st.positions, kinds=st.kinds,
            tags=st.tags, max_increment_m=b.material.max_increment_m,
            condensation_range_pa=tuple(b.material.condensation_pressure_pa),
            tool_area_m2=self.tool.face_area_m2, force_log=log if len(log) else None,
            time_used_s=self.time_s,
        )

    def close(self) -> None:
        """Give the scene back to the solver."""
        self.solver.remove_scene(self.scene_id)
