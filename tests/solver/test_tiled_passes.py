"""The tiled density and force passes against the serial ones (issue 2).

On CUDA a small layout steps with a block of 32 lanes per particle: lanes share a list or
the rows of a grid walk, an inclusive scan over the lanes keeps neighbour and bond lists
in the serial visit order, and tile_sum reduces. On CPU Warp's tiles are one lane wide, so
there the tiled kernels must reproduce the serial kernels bit for bit: that checks their
bookkeeping (row flattening, list offsets, the bond pass). With Warp's CPU blocks
(cooperative fibers) the same kernels run 32 lanes on the CPU, as on CUDA: the sums are
reduced in another order, so the two agree to rounding, not to the bit.
"""

from __future__ import annotations

import bisect

import numpy as np
import pytest
import warp as wp
from fillsim.server.solver import BatchedSolver, Kind, batched
from fillsim.server.solver.builders import (
    lattice,
    make_spec,
    material,
    paper_scene,
    paper_tool_path,
)

STEPS = 30


def _lists(solver: BatchedSolver) -> tuple[list[tuple], list[tuple]]:
    # Each slot's bond list and neighbour list (entries with their bond bits), in the order
    # the passes wrote them: what the next substeps search and visit.
    a = solver._arrays
    nb = a["nb0"].numpy() & 0xFFFF
    bonds = a["bonds0"].numpy().reshape(len(nb), -1)
    nn = np.minimum(a["nnbr"].numpy(), solver.max_neighbours)
    nbr = a["nbr"].numpy().reshape(len(nn), -1)
    return ([tuple(bonds[i, :nb[i]]) for i in range(len(nb))],
            [tuple(nbr[i, :nn[i]]) for i in range(len(nn))])


def _run(device: str, tiled: bool, steps: int, lanes: int | None = None,
         lists: list | None = None):
    spec, geo = paper_scene()
    solver = BatchedSolver(dt=4e-5, substeps=2, device=device, tiled=tiled, tile_lanes=lanes)
    sid = solver.add_scene(spec)
    states = []
    for k in range(steps):
        # the first pose teleports the tool into its path: an epoch, then fast particles
        # walking the grid, then list substeps: every branch of both passes runs
        solver.set_tool_pose(sid, paper_tool_path(geo, k, period=60), (0.0, 0.0, 0.0, 1.0))
        solver.step()
        states.append(solver.read()[sid])
        if lists is not None:
            lists.append(_lists(solver))
    return states, spec.h


@pytest.mark.parametrize("epoch_grid", [True, False], ids=["epoch-grid", "current-grid"])
def test_tiled_passes_match_serial(device: str, epoch_grid: bool, monkeypatch,
                                   agree_to_rounding) -> None:
    # both ways of finding fast particles: the paper scene's own (epoch grid and fast
    # bits) and a large scene's (current grid), which the paper scene takes below 2 940
    if not epoch_grid:
        monkeypatch.setattr(batched, "EPOCH_GRID_MAX_SLOTS", 1000)
    serial_lists: list = []
    tiled_lists: list = []
    serial, h = _run(device, tiled=False, steps=STEPS, lists=serial_lists)
    tiled, _ = _run(device, tiled=True, steps=STEPS, lists=tiled_lists)
    end = serial[-1]
    assert np.linalg.norm(end.tool_force) > 0.0  # the tool is in the material
    assert end.bonded.any() and end.touching_wall.any()
    if device == "cpu":
        for a, b in zip(serial, tiled, strict=True):
            for name in ("positions", "velocities", "bonded", "touching_wall", "tool_force",
                         "tool_torque"):
                assert np.array_equal(getattr(a, name), getattr(b, name)), name
        return
    agree_to_rounding(serial, tiled, h)
    _same_lists(serial_lists, tiled_lists)


def _same_lists(serial_lists: list, tiled_lists: list) -> None:
    # Every list in the serial visit order (a lane's share, the scans and lane_place that
    # place entries and bonds): entries both runs hold come in the same order. Which
    # pairs are listed or bonded may differ only where the runs' rounding moved a pair
    # across r_list, A or B, a few particles in thousands; and where it moved a particle
    # into another cell, its neighbours' walks visit that one particle elsewhere. A
    # misplaced entry or bond changes the lists of every particle that takes that path.
    assert any(len(b) > 0 for b in serial_lists[-1][0])  # bonds to compare
    for k, (a, b) in enumerate(zip(serial_lists, tiled_lists, strict=True)):
        for what, la, lb in (("bond", a[0], b[0]), ("neighbour", a[1], b[1])):
            differ = 0
            displaced: set = set()
            for ea, eb in zip(la, lb, strict=True):
                common = set(ea) & set(eb)
                displaced |= _out_of_order([e for e in ea if e in common],
                                           [e for e in eb if e in common])
                differ += len(common) != len(ea) or len(common) != len(eb)
            few = max(2, len(la) // 500)
            assert len(displaced) <= few, (
                f"{what} lists in another order after step {k}: {len(displaced)} entries "
                f"displaced, first {[int(e) for e in sorted(displaced)[:8]]}")
            assert differ <= few, f"{differ} {what} lists differ after step {k}"


def _out_of_order(a: list, b: list) -> set:
    # The entries of a (b: the same entries) outside a longest run they share in order:
    # those visited at another place of the walk.
    if a == b:
        return set()
    at = {e: n for n, e in enumerate(b)}
    seq = [at[e] for e in a]
    tails: list[int] = []  # tails[m]: index in seq of the smallest end of a run of m + 1
    ends: list[int] = []  # seq[tails[m]], kept beside tails for the bisection
    back = [-1] * len(seq)
    for n, q in enumerate(seq):
        m = bisect.bisect_left(ends, q)
        back[n] = tails[m - 1] if m > 0 else -1
        tails[m:m + 1] = [n]
        ends[m:m + 1] = [q]
    kept = set()
    n = tails[-1]
    while n >= 0:
        kept.add(n)
        n = back[n]
    return {e for n, e in enumerate(a) if n not in kept}


def test_tiled_passes_with_32_lanes_on_cpu_blocks_match_serial(device: str,
                                                               agree_to_rounding) -> None:
    # The lanes' shares, the scans that place list entries and bonds, and the reductions,
    # as CUDA runs them (Warp's CPU blocks: 32 fibers per block on one host thread).
    if device != "cpu":
        return  # on CUDA the test above already runs 32 lanes
    was = wp.config.enable_cpu_blocks
    wp.config.enable_cpu_blocks = True
    serial_lists: list = []
    tiled_lists: list = []
    try:
        serial, h = _run(device, tiled=False, steps=STEPS, lists=serial_lists)
        tiled, _ = _run(device, tiled=True, steps=STEPS, lanes=32, lists=tiled_lists)
    finally:
        wp.config.enable_cpu_blocks = was
    differs = any(not np.array_equal(a.positions, b.positions)
                  for a, b in zip(serial, tiled, strict=True))
    assert differs  # 32 lanes really reduced in another order
    agree_to_rounding(serial, tiled, h)
    _same_lists(serial_lists, tiled_lists)


def test_tiled_passes_match_serial_under_strong_compression(device: str) -> None:
    # Spacing h/5: ~520 neighbours within h (lists of 128 overflow, every particle walks
    # the grid in both passes) and ~80 candidates in a walk's row, past the 64 that a
    # lane's bonded-candidate mask covers: the bond pass re-checks those rows instead.
    if device != "cpu":
        pytest.skip("the bit-for-bit comparison needs one-lane tiles (CPU)")
    h = 2e-3
    spacing = h / 5
    group = (lattice((8, 8, 8), spacing), Kind.FILLING,
             material(1000.0, spacing, h, 20.0, 0.1, 1e4))
    runs = []
    for tiled in (False, True):
        solver = BatchedSolver(dt=2e-5, substeps=2, device=device, tiled=tiled)
        sid = solver.add_scene(make_spec([group], h=h, adhesion_a=0.6 * h, adhesion_b=0.9 * h))
        states = []
        for _ in range(4):
            solver.step()
            st = solver.read()[sid]
            # the bond lists themselves, in visit order (what the next substep searches)
            lists = [solver._arrays[n].numpy().copy() for n in ("bonds0", "bonds1", "nb0", "nb1")]
            states.append((st, lists))
        runs.append(states)
    assert runs[0][-1][0].bonded.any()
    for (a, lists_a), (b, lists_b) in zip(*runs, strict=True):
        for name in ("positions", "velocities", "bonded"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        for la, lb in zip(lists_a, lists_b, strict=True):
            assert np.array_equal(la, lb)


def test_forces_pass_running_the_next_keys_matches_serial(device: str) -> None:
    # The tiled passes take finish_then_keys' work: the forces pass integrates its
    # particle and runs its keys of the next substep while other blocks still read this
    # substep's fast flags, so the next flags go to the other of two arrays; the density
    # pass sums the tool force of the substep before. Four substeps a step, the tool
    # stirring: particles turn fast between substeps. On the CPU's one-lane tiles the
    # blocks run one after another, so a flag set in place would be read by every later
    # block a substep early (a neighbour dropped from a list, found in no fast bits).
    if device != "cpu":
        pytest.skip("the bit-for-bit comparison needs one-lane tiles (CPU)")
    spec, geo = paper_scene()
    runs = []
    for tiled in (False, True):
        solver = BatchedSolver(dt=4e-5, substeps=4, device=device, tiled=tiled)
        sid = solver.add_scene(spec)
        states = []
        for k in range(40):
            solver.set_tool_pose(sid, paper_tool_path(geo, k, period=60), (0.0, 0.0, 0.0, 1.0))
            solver.step()
            states.append((solver.read()[sid], solver.read_arrays(sid, "fast")["fast"]))
        runs.append(states)
    assert runs[0][-1][1].any()  # fast particles at the end, as along the way
    for k, ((a, fast_a), (b, fast_b)) in enumerate(zip(*runs, strict=True)):
        for name in ("positions", "velocities", "bonded", "tool_force", "tool_torque"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), (name, k)
        assert np.array_equal(fast_a, fast_b), k


def test_tile_lanes_beyond_a_word_are_refused(device: str) -> None:
    # lane_place counts a round's bonds with a bit a lane of a 32-bit word
    for lanes in (0, 33, 64):
        with pytest.raises(ValueError, match=f"tile_lanes must be 1-32 .*not {lanes}"):
            BatchedSolver(dt=4e-5, device=device, tiled=True, tile_lanes=lanes)
