"""Benchmark cases: the paper's scene, large blocks, and batches of paper scenes.

Each case builds a BatchedSolver and returns a `drive(step)` callable that sets the tool
poses for that step (the tool moves through the material in every case).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from fillsim.server.solver import BatchedSolver, Kind, SceneSpec
from fillsim.server.solver.builders import (
    box_walls,
    icosphere,
    lattice,
    make_spec,
    material,
    paper_scene,
    paper_tool_path,
)

DT = 4e-5  # s: within the CFL bound of the paper materials (0.4 h / sqrt(K_P,wall))
IDENTITY = (0.0, 0.0, 0.0, 1.0)


@dataclass
class Case:
    name: str
    particles: int  # per scene
    scenes: int
    solver: BatchedSolver
    drive: Callable[[int], None]


def block_scene(n_total: int, spacing: float = 5e-4) -> tuple[SceneSpec, dict]:
    """A block of filling in a 1-layer wall box with the 42-particle ball: ~n_total particles."""
    s = spacing
    h = 2 * s
    k = max(4, int(round((n_total / 1.08) ** (1.0 / 3.0))))
    nz = max(4, int(round(n_total / 1.08 / (k * k))))
    fill = lattice((k, k, nz), s)
    walls = box_walls((0.0, 0.0, 0.0), (s * (k - 1), s * (k - 1), s * (nz + 2)), s, layers=1)
    tool = icosphere(1.6 * s, 1)
    spec = make_spec(
        [
            (fill, Kind.FILLING, material(2000.0, s, h, 20.0, 0.5, 5e4)),
            (walls, Kind.WALL, material(2000.0, s, h, 80.0, 0.0, 0.0)),
            (tool, Kind.TOOL, material(2000.0, s, h, 80.0, 0.0, 2e4)),
        ],
        h=h, adhesion_a=0.6 * h, adhesion_b=0.9 * h,
    )
    geo = {
        "centre": np.array([s * (k - 1) / 2, s * (k - 1) / 2, 0.0]),
        "surface_z": s * (nz - 1),
        "spacing": s,
    }
    return spec, geo


def build_case(name: str, device: str, substeps: int, tiled: bool | None = None,
               skin: float | None = None, scene_blocks: bool | None = None,
               blocks_per_scene: int | None = None,
               block_threads: int | None = None, tile_lanes: int | None = None) -> Case:
    # None: the solver's defaults (and a solver copy older than these parameters works)
    extra = {} if skin is None else {"neighbour_skin": skin}
    if scene_blocks is not None:
        extra["scene_blocks"] = scene_blocks
    if blocks_per_scene is not None:
        extra["blocks_per_scene"] = blocks_per_scene
    if block_threads is not None:
        extra["block_threads"] = block_threads
    if tile_lanes is not None:
        extra["tile_lanes"] = tile_lanes
    solver = BatchedSolver(dt=DT, substeps=substeps, device=device, tiled=tiled, **extra)
    if name == "paper" or name.startswith("batch"):
        count = 1 if name == "paper" else int(name[5:])
        sids, geos = [], []
        for _ in range(count):
            spec, geo = paper_scene()
            sids.append(solver.add_scene(spec))
            geos.append(geo)
        particles = len(spec.kinds)
    else:
        target = {"30k": 30_000, "300k": 300_000, "1m": 1_000_000}[name]
        spec, geo = block_scene(target)
        sids, geos = [solver.add_scene(spec)], [geo]
        particles = len(spec.kinds)

    def drive(step: int) -> None:
        for j, (sid, geo) in enumerate(zip(sids, geos, strict=True)):
            # each scene's tool runs its own phase of the circular path
            solver.set_tool_pose(sid, paper_tool_path(geo, step + 37 * j), IDENTITY)

    return Case(name, particles, len(sids), solver, drive)
