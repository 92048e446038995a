"""The force and torque the hand feels are the sums over the tool's particles (issue 2):
F = sum_i f_i and T = sum_i (x_i - p) x f_i about the tool origin p, whichever number of
threads shares the sum (CUDA splits it over a scene's lanes)."""

from __future__ import annotations

import numpy as np
import pytest
from fillsim.server.solver import BatchedSolver, Kind
from fillsim.server.solver.builders import paper_scene, paper_tool_path

# a quarter turn about an oblique axis: the torque's lever arms are rotated x_local
AXIS = np.array([1.0, 2.0, 2.0]) / 3.0
QUAT = (*(AXIS * np.sin(np.pi / 8)), float(np.cos(np.pi / 8)))


@pytest.mark.parametrize("lanes", [1, 4])
def test_tool_force_and_torque_are_the_sums_over_its_particles(device: str, lanes: int
                                                               ) -> None:
    spec, geo = paper_scene()
    solver = BatchedSolver(dt=4e-5, substeps=1, device=device, scene_blocks=False)
    # threads a scene's row has (CUDA: they race for the last arrival; the CPU runs them
    # one after another)
    solver._mark_lanes_choice = lanes
    sid = solver.add_scene(spec)
    origin = np.asarray(paper_tool_path(geo, 15, period=60), np.float64)
    solver.place_tool(sid, origin, QUAT)  # in the material, held still
    for _ in range(30):
        solver.step()
    st = solver.read()[sid]
    arr = solver.read_arrays(sid, "kind", "x", "tool_f")
    tool = arr["kind"] == int(Kind.TOOL)
    f = arr["tool_f"][tool].astype(np.float64)
    lever = arr["x"][tool].astype(np.float64) - origin
    assert np.abs(f).sum() > 0.0, "the tool touches nothing: the sums went untested"
    scale = np.linalg.norm(f, axis=1).sum()
    np.testing.assert_allclose(st.tool_force, f.sum(axis=0), rtol=0, atol=1e-5 * scale)
    arm = np.linalg.norm(lever, axis=1).max()
    np.testing.assert_allclose(st.tool_torque, np.cross(lever, f).sum(axis=0), rtol=0,
                               atol=1e-5 * scale * arm)


@pytest.mark.parametrize(("lanes", "blocks"), [(1, False), (4, False), (1, True)])
def test_a_steps_tool_force_is_the_mean_over_its_substeps(device: str, lanes: int,
                                                          blocks: bool) -> None:
    # The hand gets one force a step: the mean of its substeps' sums (each thread adds up
    # its partial over the substeps; the last substep adds the partials). Against the same
    # scene stepped one substep a call, whose forces are averaged here; on both shapes
    # (blocks: the whole step in one launch).
    spec, geo = paper_scene()
    origin = np.asarray(paper_tool_path(geo, 15, period=60), np.float64)
    substeps = 3
    solvers = []
    for per_call in (substeps, 1):
        solver = BatchedSolver(dt=4e-5, substeps=per_call, device=device, scene_blocks=blocks)
        solver._mark_lanes_choice = lanes
        sid = solver.add_scene(spec)
        solver.place_tool(sid, origin, QUAT)
        solvers.append((solver, sid))
    (batched, sid_b), (single, sid_s) = solvers
    for step in range(12):
        batched.step()
        forces, torques = [], []
        for _ in range(substeps):
            single.step()
            st = single.read()[sid_s]
            forces.append(st.tool_force)
            torques.append(st.tool_torque)
        got = batched.read()[sid_b]
        np.testing.assert_array_equal(got.positions, st.positions)  # the same motion
        scale = np.abs(forces).max()
        if step > 2:
            assert scale > 0.0, "the tool touches nothing: the mean went untested"
        np.testing.assert_allclose(got.tool_force, np.mean(forces, axis=0), rtol=0,
                                   atol=1e-5 * scale + 1e-12)
        np.testing.assert_allclose(got.tool_torque, np.mean(torques, axis=0), rtol=0,
                                   atol=1e-5 * np.abs(torques).max() + 1e-15)
