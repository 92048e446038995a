"""One session's window onto the shared BatchedSolver, with a scene id that never changes.

The exercise layer's Attempt drives the solver (dispense adds particles, curing changes
their gains). It gets a SceneView instead of the solver itself, which:
- forwards its calls to the session's real scene, whatever that scene's id is now;
- records every per-particle property the Attempt sets, so the scene can be *parked*:
  a paused session's scene is taken out of the batched step (read, removed) and put
  back on resume with the same slots, positions, velocities and properties. Adhesion
  bonds are not carried across a park: they re-form from distance on the next steps;
- serves read() from the state the loop read this tick, so an Attempt never causes a
  second device->host copy.
Only the loop thread calls it (Warp launches stay on one thread).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

_PROPS = ("mass", "rest_density", "k_pressure", "k_adhesion", "viscosity")
KIND_EMPTY = 0
KIND_TOOL = 3


class SceneView:
    def __init__(self, solver: Any, spec: Any, tool_position, tool_quaternion) -> None:
        self._solver = solver
        self._spec = spec
        n = len(np.asarray(spec.kinds))
        cap = n if spec.capacity is None else int(spec.capacity)
        self.capacity = cap
        self._props = {}
        for name in _PROPS:
            arr = np.zeros(cap, np.float32)
            arr[:n] = np.asarray(getattr(spec, name), np.float32)
            self._props[name] = arr
        self._kinds = np.zeros(cap, np.int32)
        self._kinds[:n] = np.asarray(spec.kinds, np.int32)
        self._tool_local = np.zeros((cap, 3), np.float32)
        tool = self._kinds == KIND_TOOL
        self._tool_local[:n][tool[:n]] = np.asarray(spec.positions, np.float32)[tool[:n]]
        self.tool_position = np.asarray(tool_position, np.float32).copy()
        self.tool_quaternion = np.asarray(tool_quaternion, np.float32).copy()
        self.time_offset = 0.0  # simulated time before the last unpark
        self._state: Any = None  # SceneState of the last tick
        self._state_time = 0.0  # its scene time, kept while the state is dropped
        self.real_id: int | None = solver.add_scene(spec)
        # placed, not moved: a fresh scene's tool sits at the origin, and a move would
        # drag it to the hand through the material over the first step
        solver.place_tool(self.real_id, self.tool_position, self.tool_quaternion)

    # ------------------------------------------------------------ the Attempt's API
    @property
    def active(self) -> bool:
        return self.real_id is not None

    def _rid(self) -> int:
        if self.real_id is None:
            raise RuntimeError("the session is paused: its scene is not in the solver")
        return self.real_id

    def add_particles(self, scene_id: int, positions, *, kind, mass, rest_density,
                      k_pressure, k_adhesion, viscosity, tags=None, velocities=None):
        slots = self._solver.add_particles(
            self._rid(), positions, kind=kind, mass=mass, rest_density=rest_density,
            k_pressure=k_pressure, k_adhesion=k_adhesion, viscosity=viscosity, tags=tags,
            velocities=velocities)
        slots = np.asarray(slots)
        n = len(slots)
        values = dict(mass=mass, rest_density=rest_density, k_pressure=k_pressure,
                      k_adhesion=k_adhesion, viscosity=viscosity)
        for name, value in values.items():
            self._props[name][slots] = np.broadcast_to(np.asarray(value, np.float32), (n,))
        self._kinds[slots] = np.broadcast_to(np.asarray(kind, np.int32), (n,))
        return slots

    def set_particle_properties(self, scene_id: int, indices, *, kind=None, k_pressure=None,
                                viscosity=None, k_adhesion=None) -> None:
        self._solver.set_particle_properties(self._rid(), indices, kind=kind,
                                             k_pressure=k_pressure, viscosity=viscosity,
                                             k_adhesion=k_adhesion)
        idx = np.asarray(indices, np.int64).reshape(-1)
        for name, value in (("k_pressure", k_pressure), ("viscosity", viscosity),
                            ("k_adhesion", k_adhesion)):
            if value is not None:
                self._props[name][idx] = np.broadcast_to(np.asarray(value, np.float32), idx.shape)
        if kind is not None:
            self._kinds[idx] = np.broadcast_to(np.asarray(kind, np.int32), idx.shape)

    def set_tool_pose(self, scene_id: int, position, quaternion) -> None:
        self.tool_position = np.asarray(position, np.float32).copy()
        self.tool_quaternion = np.asarray(quaternion, np.float32).copy()
        if self.real_id is not None:
            self._solver.set_tool_pose(self.real_id, position, quaternion)

    def place_tool(self, scene_id: int, position, quaternion) -> None:
        self.tool_position = np.asarray(position, np.float32).copy()
        self.tool_quaternion = np.asarray(quaternion, np.float32).copy()
        if self.real_id is not None:
            self._solver.place_tool(self.real_id, position, quaternion)

    def read(self) -> dict[int, Any]:
        if self.state is None:
            self.state = self._solver.read()[self._rid()]
        return {0: self.state}

    def stability(self, scene_id: int = 0):
        return self._solver.stability(self._rid())

    def __getattr__(self, name: str) -> Any:
        # dt, substeps, device_name, ...: whatever else the Attempt asks of the solver.
        return getattr(self._solver, name)

    # ------------------------------------------------------------ the worker's API
    @property
    def state(self) -> Any:
        return self._state

    @state.setter
    def state(self, st: Any) -> None:
        # Dropping the state (the scene changed: a dispense, a cure) does not stop the
        # clock: sim_time stays at the last step's time until the next read.
        self._state = st
        if st is not None:
            self._state_time = float(st.time)

    @property
    def sim_time(self) -> float:
        return self.time_offset + self._state_time

    def park(self) -> None:
        """Take the scene out of the batched step, keeping everything needed to resume."""
        if self.real_id is None:
            return
        if self.state is None:
            self.state = self._solver.read()[self.real_id]
        self._solver.remove_scene(self.real_id)
        self.real_id = None

    def unpark(self) -> None:
        if self.real_id is not None:
            return
        st = self.state
        positions = np.where((st.kinds == KIND_TOOL)[:, None], self._tool_local, st.positions)
        spec = dataclasses.replace(
            self._spec,
            positions=positions.astype(np.float32),
            kinds=np.asarray(st.kinds, np.int32).copy(),
            tags=np.asarray(st.tags, np.int32).copy(),
            velocities=np.asarray(st.velocities, np.float32).copy(),
            capacity=self.capacity,
            **{name: self._props[name].copy() for name in _PROPS},
        )
        # EMPTY slots keep zero mass: the solver ignores them.
        self.time_offset += float(st.time)
        self.real_id = self._solver.add_scene(spec)
        self._solver.place_tool(self.real_id, self.tool_position, self.tool_quaternion)
        self._state = None
        self._state_time = 0.0  # the new scene's clock starts at 0 after time_offset

    def close(self) -> None:
        if self.real_id is not None:
            self._solver.remove_scene(self.real_id)
            self.real_id = None
