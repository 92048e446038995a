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


def test_solver_kernels_compile_for_sm90(tmp_path) -> None:
    if HOPPER not in _nvrtc_archs():
        pytest.skip("this Warp build has no NVRTC for sm_90")
    from fillsim.server.solver import kernels as K  # noqa: PLC0415

    module = wp.get_module(K.__name__)
    saved = dict(module.options)
    try:
        for block_dim in (K.TILE_LANES, 256):
            module.options["block_dim"] = block_dim
            out = tmp_path / f"block{block_dim}"
            wp.compile_aot_module(K.__name__, arch=HOPPER, module_dir=str(out), use_ptx=True)
            ptx = list(out.glob("*.sm90.ptx"))
            assert ptx, f"no PTX written for block_dim {block_dim}"
            text = ptx[0].read_text(errors="replace")
            for kernel in ("forces_tiled", "density_pressure_tiled", "grid_keys"):
                assert kernel in text, f"{kernel} missing from the sm_90 build"
    finally:
        module.options.clear()
        module.options.update(saved)


def test_scene_blocks_compile_for_sm90(tmp_path) -> None:
    # whole steps in one launch: the barriers are native CUDA (__syncthreads, fences,
    # atomics), which the CPU build leaves out
    if HOPPER not in _nvrtc_archs():
        pytest.skip("this Warp build has no NVRTC for sm_90")
    from fillsim.server.solver import scene_blocks as B  # noqa: PLC0415

    module = wp.get_module(B.__name__)
    saved = dict(module.options)
    try:
        module.options["block_dim"] = B.THREADS
        wp.compile_aot_module(B.__name__, arch=HOPPER, module_dir=str(tmp_path), use_ptx=True)
        ptx = list(tmp_path.glob("*.sm90.ptx"))
        assert ptx, "no PTX written"
        text = ptx[0].read_text(errors="replace")
        assert "scene_steps" in text
        assert "bar.sync" in text and "membar.gl" in text  # the scene barrier is in
    finally:
        module.options.clear()
        module.options.update(saved)
