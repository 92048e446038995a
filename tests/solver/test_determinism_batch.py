"""Bit-for-bit reproducibility and independence of batched scenes (issue 2).

Neighbour sums are gathered per particle in a fixed order (no float atomics), so two
identical runs give identical bytes, and a scene's result cannot depend on which other
scenes share the launches, nor on a neighbour scene being removed.
"""

from __future__ import annotations

import numpy as np
import pytest
from fillsim.server.solver import BatchedSolver, Kind
from fillsim.server.solver.builders import (
    lattice,
    make_spec,
    material,
    paper_scene,
    paper_tool_path,
)

STEPS = 60


def _blob_scene(n: int, k_pressure: float):
    s = 1e-3
    h = 2 * s
    pos = lattice((n, n, n), s) + np.float32(0.1 * s)
    return make_spec([(pos, Kind.FILLING, material(1100.0, s, h, k_pressure, 0.1, 1e4))],
                     h=h, adhesion_a=0.6 * h, adhesion_b=0.9 * h)


def _drive(solver: BatchedSolver, sid: int, geo: dict, steps: int, start: int = 0) -> None:
    for k in range(start, start + steps):
        solver.set_tool_pose(sid, paper_tool_path(geo, k, period=60), (0.0, 0.0, 0.0, 1.0))
        solver.step()


def _snapshot(state) -> bytes:
    return b"".join(
        np.ascontiguousarray(a).tobytes()
        for a in (state.positions, state.velocities, state.bonded, state.touching_wall,
                  state.tool_force, state.tool_torque)
    )


def test_two_runs_identical(device: str) -> None:
    snaps = []
    for _ in range(2):
        spec, geo = paper_scene()
        solver = BatchedSolver(dt=4e-5, substeps=2, device=device)
        sid = solver.add_scene(spec)
        _drive(solver, sid, geo, STEPS)
        st = solver.read()[sid]
        assert np.linalg.norm(st.tool_force) > 0.0  # the tool is in the material
        assert st.bonded.any() and st.touching_wall.any()
        snaps.append(_snapshot(st))
    assert snaps[0] == snaps[1]


def test_batched_equals_alone_and_removal_leaves_others(device: str) -> None:
    spec, geo = paper_scene()
    alone = BatchedSolver(dt=4e-5, substeps=2, device=device)
    a_id = alone.add_scene(spec)
    _drive(alone, a_id, geo, STEPS)
    ref_mid = _snapshot(alone.read()[a_id])
    _drive(alone, a_id, geo, STEPS, start=STEPS)
    ref_end = _snapshot(alone.read()[a_id])

    batch = BatchedSolver(dt=4e-5, substeps=2, device=device)
    b1 = batch.add_scene(_blob_scene(6, 30.0))  # different sizes and materials, before and after
    spec2, _ = paper_scene()
    b_id = batch.add_scene(spec2)
    b3 = batch.add_scene(_blob_scene(9, 60.0))
    _drive(batch, b_id, geo, STEPS)
    assert _snapshot(batch.read()[b_id]) == ref_mid
    blob3_before = _snapshot(batch.read()[b3])
    batch.remove_scene(b1)  # relayout: the others' slots move, bit for bit
    assert _snapshot(batch.read()[b3]) == blob3_before
    _drive(batch, b_id, geo, STEPS, start=STEPS)
    assert _snapshot(batch.read()[b_id]) == ref_end
    assert set(batch.read()) == {b_id, b3}


def test_host_threads_share_the_passes_bit_for_bit(device: str) -> None:
    # On CPU the density and force passes are split over host threads (interleaved slots);
    # each particle's sums stay in one thread, so the result is the same for any count.
    if device != "cpu":
        pytest.skip("host threads share CPU passes only: CUDA runs one launch per pass")
    snaps = []
    for threads in (1, 2, 3):
        spec, geo = paper_scene()
        solver = BatchedSolver(dt=4e-5, substeps=2, device=device, cpu_threads=threads)
        sid = solver.add_scene(spec)
        blob = solver.add_scene(_blob_scene(6, 30.0))
        _drive(solver, sid, geo, STEPS)
        st = solver.read()
        assert st[sid].bonded.any()
        snaps.append(_snapshot(st[sid]) + _snapshot(st[blob])
                     + str(st[sid].bond_overflows).encode())
    assert snaps[0] == snaps[1] == snaps[2]


def test_bond_states_kept_in_list_entries_match_the_bond_list_search(device: str) -> None:
    # The force pass reads a pair's last bond state from i's list entry (LIST_BONDED) while
    # the entries are current, instead of searching i's bond list. Forcing the search every
    # substep (list_bonds cleared before each one-substep step) must give the same bytes.
    # 400 substeps: the start splash, in which the scene rebuilds its lists every substep
    # (fresh entries: the search runs anyway), and then substeps that keep their lists.
    snaps, used = [], []
    for search_always in (False, True):
        spec, geo = paper_scene()
        solver = BatchedSolver(dt=4e-5, substeps=1, device=device)
        sid = solver.add_scene(spec)
        lists_kept, built = 0, None
        for k in range(400):
            if search_always:
                solver._arrays["list_bonds"].zero_()
            # the bench's stirring speed (a revolution in 4 000 substeps)
            solver.set_tool_pose(sid, paper_tool_path(geo, k, period=4000), (0.0, 0.0, 0.0, 1.0))
            solver.step()
            now = solver._arrays["x_built"].numpy().copy()  # rewritten when lists are rebuilt
            lists_kept += int(built is not None and np.array_equal(now, built))
            built = now
        st = solver.read()[sid]
        assert st.bonded.sum() > 100  # a stirred paste with many bonds: the rule is exercised
        used.append(lists_kept)
        snaps.append(_snapshot(st))
    assert used[0] > 100, used  # substeps that kept their lists, where entries are read
    assert snaps[0] == snaps[1]


@pytest.mark.parametrize("lanes", [2, 8])
def test_fast_particles_cell_marks_shared_by_lanes_keep_the_bits(device: str,
                                                                 lanes: int) -> None:
    # On CUDA grid_keys gives each slot several threads that share a fast particle's cell
    # marks (the tool's particles are always fast). The marked cells, so every sum, are
    # those of one thread marking them all; on the CPU the lanes run one after another.
    snaps = []
    for mark_lanes in (1, lanes):
        spec, geo = paper_scene()
        solver = BatchedSolver(dt=4e-5, substeps=2, device=device, scene_blocks=False)
        solver._mark_lanes_choice = mark_lanes
        sid = solver.add_scene(spec)
        _drive(solver, sid, geo, STEPS)
        st = solver.read()[sid]
        assert np.linalg.norm(st.tool_force) > 0.0
        snaps.append(_snapshot(st))
    assert snaps[0] == snaps[1]


def test_a_step_of_substeps_is_as_many_steps_of_one(device: str) -> None:
    # A step of S substeps finishes each substep in the launch that starts the next
    # (finish_then_keys, with its scratch in the other parity's set); a step of one
    # substep launches them apart. With the tool held still (its interpolated pose is then
    # the pose itself), S steps of one substep and one step of S must give the same bytes.
    # The lanes that share a fast particle's cell marks (CUDA's grid_keys) are taken here.
    spec, geo = paper_scene()
    pose = paper_tool_path(geo, 0, period=60)
    runs = []
    for substeps, lanes in ((1, 1), (4, 4)):
        solver = BatchedSolver(dt=4e-5, substeps=substeps, device=device, scene_blocks=False)
        solver._mark_lanes_choice = lanes
        sid = solver.add_scene(spec)
        solver.place_tool(sid, pose, (0.0, 0.0, 0.0, 1.0))
        fast_seen = 0
        for _ in range(48 // substeps):
            solver.step()
            fast_seen += int(solver.read_arrays(sid, "fast")["fast"].any())
        st = solver.read()[sid]
        runs.append((fast_seen, st.positions.tobytes() + st.velocities.tobytes()
                     + st.bonded.tobytes() + st.touching_wall.tobytes()))
    assert runs[1][0] > 0, "no fast particle: the keys' fast path went untested"
    assert runs[0][1] == runs[1][1]
