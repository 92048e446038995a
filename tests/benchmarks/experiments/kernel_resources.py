"""Registers, local memory (spills) and resident blocks an SM of each solver kernel, at the
block sizes the solver launches them with (CUDA only).

usage: PYTHONPATH=<warp>:. python3 tests/benchmarks/experiments/kernel_resources.py
A tiled pass of the paper scene is one block a particle (2 940 blocks of 32 lanes):
whether they are all resident at once on the card's SMs is what this answers; the other
kernels at the paper step's launch dims, and the scene-blocks step at batch32's. Occupancy is the
driver's (cuOccupancyMaxActiveBlocksPerMultiprocessor), which counts registers, shared
memory and the per-SM block limit.
"""

from __future__ import annotations

import ctypes

import warp as wp
import warp._src.codegen as codegen
from fillsim.server.bench.scenes import build_case
from fillsim.server.solver import kernels as K
from fillsim.server.solver import scene_blocks as B

TILED_LANES = 32  # the tiled passes' block (one particle a block)
DEFAULT_BLOCK = 256  # wp.launch's default


def resident_blocks(kernel: wp.Kernel, block_dim: int, device: wp.context.Device) -> int:
    """The driver's count of blocks of block_dim threads one SM holds at once."""
    from warp._src.context import _resolve_cuda_kernel_forward_entry_point

    _, module_exec, func, _ = _resolve_cuda_kernel_forward_entry_point(
        kernel, device, block_dim, "resident_blocks")
    cuda = ctypes.CDLL("libcuda.so.1")
    name = module_exec.get_kernel_mangled_name(kernel)
    forward = codegen.cuda_kernel_forward_name(kernel, name=name)
    smem = module_exec.meta.get(forward + "_smem_bytes", 0)
    blocks = ctypes.c_int(0)
    with wp.ScopedDevice(device):
        err = cuda.cuOccupancyMaxActiveBlocksPerMultiprocessor(
            ctypes.byref(blocks), ctypes.c_void_p(func), ctypes.c_int(block_dim),
            ctypes.c_size_t(smem))
    if err != 0:
        raise RuntimeError(f"cuOccupancyMaxActiveBlocksPerMultiprocessor: error {err}")
    return blocks.value


def report(kernel: wp.Kernel, block_dim: int, device: wp.context.Device, blocks_needed: int
           ) -> None:
    props = wp.get_cuda_kernel_properties(kernel, device=device, block_dim=block_dim)
    per_sm = resident_blocks(kernel, block_dim, device)
    on_card = per_sm * device.sm_count
    waves = blocks_needed / on_card if on_card else float("inf")
    print(f"  {kernel.key:28s} block {block_dim:4d}  regs {props['register_count']:4d}"
          f"  local {props['local_memory_size']:5d} B  blocks/SM {per_sm:3d}"
          f"  blocks {blocks_needed:5d} = {waves:4.2f} of the card's")


def main() -> None:
    device = wp.get_device("cuda")
    case = build_case("paper", "cuda", 10)
    case.solver.step()  # loads every module the step uses
    slots = case.solver._total
    print(f"{device.name}: {device.sm_count} SMs; paper scene {slots} slots")
    tiled = [K.density_pressure_tiled, K.forces_tiled]
    for kernel in tiled:
        report(kernel, TILED_LANES, device, slots)
    # the launch dims the paper step uses (one scene: slots + 1 rows of the finish kernels)
    threads = {K.finish_then_keys: (slots + 1) * K.MARK_LANES,
               K.finish_substep: (slots + 1) * K.MARK_LANES,
               K.grid_keys: slots * K.MARK_LANES, K.sort_keys: slots}
    for kernel, n in threads.items():
        report(kernel, DEFAULT_BLOCK, device, -(-n // DEFAULT_BLOCK))
    print("batch32 as scene blocks (4 blocks a scene):")
    report(B.scene_steps, B.THREADS, device, 32 * 4)


if __name__ == "__main__":
    main()
