"""The default ExerciseBackend: the real exercise layer (`fillsim.server.exercise`).

Maps a BuiltExercise onto what the worker publishes (static geometry, bounds, the tool's
start at the exercise's park position, time limit) and the scale between solver forces
and the force on the real instrument (the exercise layer's similitude FORCE_SCALE, which
is what the haptic device must render).
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from .backend import SceneBlueprint, bounds_of
from .contact import material_stiffness

log = logging.getLogger(__name__)

IDENTITY_Q = np.array([0.0, 0.0, 0.0, 1.0], np.float32)
WARMUP_EXERCISE = "box_practice"
WARMUP_SCALE = 0.05


def _merge_meshes(parts: list[tuple[np.ndarray | None, np.ndarray | None]]
                  ) -> tuple[np.ndarray, np.ndarray]:
    verts, faces, base = [], [], 0
    for v, f in parts:
        if v is None or f is None or len(v) == 0:
            continue
        verts.append(np.asarray(v, np.float32).reshape(-1, 3))
        faces.append(np.asarray(f, np.int64).reshape(-1, 3) + base)
        base += len(verts[-1])
    if not verts:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32)
    return np.concatenate(verts), np.concatenate(faces).astype(np.uint32)


class ExerciseLayerBackend:
    """Builds exercises by built-in name or file path; the Attempt is the exercise layer's."""

    def __init__(self) -> None:
        self._exercises: dict[str, Any] = {}

    def _exercise(self, name: str) -> Any:
        from fillsim.server.exercise import load_exercise

        if name not in self._exercises:
            self._exercises[name] = load_exercise(name)
        return self._exercises[name]

    def build(self, exercise: str, scale: float) -> SceneBlueprint:
        ex = self._exercise(exercise)
        built = ex.build(scale)
        spec = built.spec
        lo, hi = bounds_of(spec)
        verts, faces = _merge_meshes([(built.mesh_vertices, built.mesh_faces),
                                      (built.band_vertices, built.band_faces)])
        force_scale = float(getattr(built, "force_scale", 1.0))
        p = built.params
        prior = force_scale * material_stiffness(p.k_pressure, p.rest_density, p.h)
        # Excessive force: the top of the material's clinical condensation pressure on the
        # active tool's working face (the same limit the condensation score grades).
        tool = built.tools[built.active_tool]
        low_pa, high_pa = (float(x) for x in built.material.condensation_pressure_pa)
        excessive = high_pa * float(tool.face_area_m2)
        return SceneBlueprint(
            spec=spec,
            built=built,
            bounds_lo=lo,
            bounds_hi=hi,
            wall_positions=np.asarray(built.wall_positions, np.float32),
            tooth_vertices=verts,
            tooth_faces=faces,
            tool_position=np.asarray(built.park_position, np.float32),
            # over the cavity centre, 4 mm above its highest point (the park position): a
            # clinician cures with the instrument out of the way and the light guide close
            cure_light_position=np.asarray(built.park_position, np.float32),
            tool_quaternion=IDENTITY_Q.copy(),
            time_limit_s=float(ex.time_limit_s),
            prior_stiffness=prior,
            excessive_force_n=excessive if excessive > 0.0 else None,
            force_scale=force_scale,
            facts={
                "exercise": ex.name,
                "title": ex.title,
                "scale": float(scale),
                "particle_size_m": float(built.particle_size),
                "filling_budget": int(built.filling_budget),
                "force_scale": force_scale,
                "dispenser_tip": [float(x) for x in built.dispenser_tip],
                "cure_light_position": [float(x) for x in built.park_position],
                # centre of the cavity floor: where scripted trajectories are anchored
                "cavity_anchor": [float(built.park_position[0]), float(built.park_position[1]),
                                  float(built.target.depth_range[0])],
                "active_tool": str(built.active_tool),
                "excessive_force_n": excessive,
                # the material's clinical condensation pressure on that face, in N: the
                # live view's gauge band (its top is the excessive-force limit)
                "force_range_n": [low_pa * float(tool.face_area_m2), excessive],
            },
        )

    def make_attempt(self, blueprint: SceneBlueprint, solver: Any, scene_id: int) -> Any:
        from fillsim.server.exercise import Attempt

        return Attempt(blueprint.built, solver, scene_id)

    def warmup(self, solver: Any) -> None:
        """Compile the solver's kernels on a tiny scene so the first session does not wait
        (and those of the shapes a later layout may switch to)."""
        load = getattr(solver, "load_kernels", None)
        if callable(load):
            load()
        bp = self.build(WARMUP_EXERCISE, WARMUP_SCALE)
        sid = solver.add_scene(bp.spec)
        try:
            solver.step()
            solver.read()
        finally:
            solver.remove_scene(sid)
