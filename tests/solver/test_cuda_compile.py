"""The solver's CUDA kernels compile for the GPU hosts' cards, on a machine without a GPU.

CI has no GPU, and the CPU build of a kernel can pass where its CUDA build fails (tile
operations, native code, types the CPU compiler accepts and NVRTC does not). Warp's NVRTC
compiles the module ahead of time for sm_90 (H100, H200): with the 32-lane block of the
tiled passes and with the default block of the others, as the solver launches them.
"""

from __future__ import annotations

import pytest

wp = pytest.importorskip("warp")

HOPPER = 90


def _nvrtc_archs() -> set[int]:
    wp.init()
    from warp._src import context  # noqa: PLC0415 - no public accessor in warp 1.19

    return set(context.runtime.nvrtc_supported_archs)


def _sm90_ptx(module_name: str, block_dim: int, out) -> str:
    """The module's PTX for sm_90 at this block size (the module's options restored)."""
    module = wp.get_module(module_name)
    saved = dict(module.options)
    try:
        module.options["block_dim"] = block_dim
        wp.compile_aot_module(module_name, arch=HOPPER, module_dir=str(out), use_ptx=True)
    finally:
        module.options.clear()
        module.options.update(saved)
    ptx = list(out.glob("*.sm90.ptx"))
    assert ptx, f"no PTX written for {module_name} at block_dim {block_dim}"
    return ptx[0].read_text(errors="replace")


def test_solver_kernels_compile_for_sm90(tmp_path) -> None:
    if HOPPER not in _nvrtc_archs():
        pytest.skip("this Warp build has no NVRTC for sm_90")
    from fillsim.server.solver import kernels as K  # noqa: PLC0415

    for block_dim in (K.TILE_LANES, 256):
        text = _sm90_ptx(K.__name__, block_dim, tmp_path / f"block{block_dim}")
        for kernel in ("forces_tiled", "density_pressure_tiled", "grid_keys"):
            assert kernel in text, f"{kernel} missing from the sm_90 build"


def test_scene_blocks_compile_for_sm90(tmp_path) -> None:
    # whole steps in one launch: the barriers are native CUDA (__syncthreads, fences,
    # atomics), which the CPU build leaves out
    if HOPPER not in _nvrtc_archs():
        pytest.skip("this Warp build has no NVRTC for sm_90")
    from fillsim.server.solver import scene_blocks as B  # noqa: PLC0415

    text = _sm90_ptx(B.__name__, B.THREADS, tmp_path)
    assert "scene_steps" in text
    assert "bar.sync" in text and "membar.gl" in text  # the scene barrier is in
    assert "%globaltimer" in text  # and its bounded wait
    # the register cap that lets THREADS threads a block launch (uncapped, 512 failed on
    # an H100 with CUDA error 701)
    assert f".maxnreg {B.MAX_REGISTERS}" in text
