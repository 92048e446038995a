"""Neighbour lists slot-major or entry-major: the same simulation, bit for bit.

Where one GPU thread walks a particle's list, its entries are stored entry-major in
slices of 32 slots (entry k of a slice's slots together) so that a warp's reads are one
line; the tiled passes and the CPU keep slot-major lists. Only where the entries lie
changes: every sum runs over the same entries in the same order, so the bytes of a run
cannot depend on it, through relayouts that keep a scene's lists (a scene added) and
that change their order too (on a GPU, the layout's passes change when scenes come and
go); a relayout keeps every list.
"""

from __future__ import annotations

import numpy as np
import pytest
from fillsim.server.solver import BatchedSolver
from fillsim.server.solver.builders import paper_scene, paper_tool_path

STEPS = 25  # a layout
HOLD = 6  # its first steps, tools still


def _lists(solver: BatchedSolver) -> list[tuple[int, ...]]:
    # every slot's list entries as the layout stores them (slices of 2^shift slots, each
    # entry-major), up to its count
    total, mn, shift = solver._total, solver.max_neighbours, solver._list_shift
    if total == 0:
        return []
    nbr = solver._arrays["nbr"].numpy()
    count = np.minimum(solver._arrays["nnbr"].numpy(), mn)
    return [tuple(nbr[(i >> shift) * (mn << shift) + (np.arange(count[i]) << shift)
                      + (i & ((1 << shift) - 1))]) for i in range(total)]


def _run(device: str, scene_blocks: bool, columns: list[bool]) -> bytes:
    # one scene more in each layout, each layout's lists in the order given
    solver = BatchedSolver(dt=4e-5, substeps=2, device=device, tiled=False if not
                           scene_blocks else None, scene_blocks=scene_blocks, cpu_threads=1)
    geos = {}
    for layout, entry_major in enumerate(columns):
        solver._list_columns_choice = entry_major
        kept = _lists(solver)
        spec, geo = paper_scene()
        geos[solver.add_scene(spec)] = geo
        assert solver._list_shift == (5 if entry_major else 0)
        # a kept scene's lists are its lists still, entry for entry, in either order
        # (scenes are added at the end: its slots keep their numbers)
        assert _lists(solver)[:len(kept)] == kept
        for k in range(STEPS):
            # the tools held still in a layout's first steps: the kept scenes sum over the
            # lists the relayout copied (a moving tool soon makes a scene rebuild them)
            t = layout * STEPS + max(k, HOLD)
            for n, (sid, g) in enumerate(geos.items()):
                solver.set_tool_pose(sid, paper_tool_path(g, t + 9 * n, period=40),
                                     (0.0, 0.0, 0.0, 1.0))
            solver.step()
    states = solver.read()
    assert any(st.bonded.any() for st in states.values()), "no bonds: their lists untested"
    return b"".join(np.ascontiguousarray(getattr(st, f)).tobytes() for st in states.values()
                    for f in ("positions", "velocities", "bonded", "touching_wall",
                              "tool_force", "tool_torque"))


@pytest.mark.parametrize("scene_blocks", [False, True], ids=["launches", "blocks"])
def test_entry_major_lists_give_the_same_bits(device: str, scene_blocks: bool) -> None:
    slot_major = _run(device, scene_blocks, [False, False])
    assert _run(device, scene_blocks, [True, True]) == slot_major
    # a relayout that turns the lists from one order to the other
    assert _run(device, scene_blocks, [False, True]) == slot_major
    assert _run(device, scene_blocks, [True, False]) == slot_major


def test_the_tiled_passes_refuse_entry_major_lists(device: str) -> None:
    solver = BatchedSolver(dt=4e-5, device=device, tiled=True, tile_lanes=1)
    solver._list_columns_choice = True
    with pytest.raises(ValueError, match="slot-major"):
        solver.add_scene(paper_scene()[0])
