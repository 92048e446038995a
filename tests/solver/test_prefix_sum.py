"""The grid sort's scan that allocates nothing as it runs (server/solver/prefix_sum.py).

On CUDA it sits in a conditional graph node's body, so that the substeps where no scene
rebuilds skip the sort; Warp's own scan allocates scratch there, which CUDA refuses.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import warp as wp
from fillsim.server.solver import BatchedSolver
from fillsim.server.solver.builders import paper_scene, paper_tool_path
from fillsim.server.solver.prefix_sum import TILE, ExclusiveScan


@pytest.mark.parametrize("n", [1, 7, TILE - 1, TILE, TILE + 1, 3 * TILE + 5,
                               TILE * TILE + 3])
def test_scan_is_the_exclusive_prefix_sum(n: int, device: str) -> None:
    # lengths on both sides of a tile and of a second level of tiles (TILE^2)
    values = np.random.default_rng(n).integers(0, 40, n).astype(np.int32)
    src = wp.array(values, dtype=wp.int32, device=device)
    out = wp.full(n, -1, dtype=wp.int32, device=device)
    ExclusiveScan(n, device)(src, out)
    expected = np.concatenate([[0], np.cumsum(values)[:-1]]).astype(np.int32)
    assert np.array_equal(out.numpy(), expected)
    assert np.array_equal(src.numpy(), values)  # the input is left as it was


def test_scan_refuses_arrays_of_another_length_or_type(device: str) -> None:
    scan = ExclusiveScan(10, device)
    good = wp.zeros(10, dtype=wp.int32, device=device)
    with pytest.raises(ValueError, match="length 10"):
        scan(wp.zeros(9, dtype=wp.int32, device=device), good)
    with pytest.raises(ValueError, match="int32"):
        scan(good, wp.zeros(10, dtype=wp.float32, device=device))
    with pytest.raises(ValueError, match=">= 0"):
        ExclusiveScan(-1, device)


def _stirred(device: str, cell_scan: bool, steps: int = 12) -> list[bytes]:
    spec, geo = paper_scene()
    solver = BatchedSolver(dt=4e-5, substeps=2, device=device, cpu_threads=1)
    sid = solver.add_scene(spec)
    if cell_scan:  # the CUDA path's scan on this device too
        solver._cell_scan = ExclusiveScan(solver._arrays["counts"].shape[0], device)
    out = []
    for k in range(steps):
        solver.set_tool_pose(sid, paper_tool_path(geo, k, period=20), (0.0, 0.0, 0.0, 1.0))
        solver.step()
        st = solver.read()[sid]
        out.append(st.positions.tobytes() + st.velocities.tobytes())
    return out


def test_the_grid_sort_with_this_scan_steps_the_same_bits(device: str) -> None:
    # the CPU solver sorts with Warp's host scan; given this one it steps the same bits
    if device != "cpu":
        pytest.skip("a CUDA solver always scans with this one (the GPU suite runs it)")
    assert _stirred(device, cell_scan=True) == _stirred(device, cell_scan=False)


def test_on_cuda_the_grid_sort_is_a_conditional_graph_node(device: str) -> None:
    if device != "cuda" or not wp.is_conditional_graph_supported():
        pytest.skip("conditional graph nodes: CUDA 12.4+ only")
    spec, _ = paper_scene()
    solver = BatchedSolver(dt=4e-5, substeps=4, device=device)
    solver.add_scene(spec)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the fallback (sort every substep) warns
        solver.step()
    assert solver._conditional_sort
