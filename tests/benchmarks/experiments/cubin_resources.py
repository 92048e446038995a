"""Registers, spilled local memory and static shared memory of each CUDA kernel of a solver
module, built for sm_90 (H100, H200) on a machine without a GPU.

usage: PYTHONPATH=<parent of the checkout> python tests/benchmarks/experiments/cubin_resources.py
       [--module fillsim.server.solver.kernels] [--block-dim 32] [--only forces,density]

Warp's NVRTC writes the module's cubin (`wp.compile_aot_module(..., use_ptx=False)`); each
kernel's `.nv.info.<kernel>` section holds ptxas's register count (attribute
EIATTR_REGCOUNT) and its stack frame (EIATTR_FRAME_SIZE: local memory a thread, which is
where spills go), and `.nv.shared.<kernel>` its static shared memory. The same figures the
card's occupancy query and Nsight Compute give (kernel_resources.py, ncu_profile.sh), so a
register change can be tried before a device call.
"""

from __future__ import annotations

import argparse
import importlib
import struct
import tempfile
from pathlib import Path

import warp as wp

HOPPER = 90
EIFMT_SVAL = 0x04  # attribute with a size and a value (symbol index, figure)
EIFMT_NVAL = 0x01  # attribute without a value
EIATTR_REGCOUNT = 0x2F
EIATTR_FRAME_SIZE = 0x12


def _sections(elf: bytes) -> list[tuple[str, int, int, int, int]]:
    """(name, type, offset, size, link) of each section of a 64-bit little-endian ELF."""
    shoff = struct.unpack_from("<Q", elf, 0x28)[0]
    entsize, count, names_at = struct.unpack_from("<HHH", elf, 0x3A)
    raw = [struct.unpack_from("<IIQQQQIIQQ", elf, shoff + k * entsize) for k in range(count)]
    strtab = raw[names_at][4]

    def name(offset: int) -> str:
        return elf[strtab + offset:elf.index(b"\0", strtab + offset)].decode()

    return [(name(r[0]), r[1], r[4], r[5], r[6]) for r in raw]


def _symbols(elf: bytes, sections) -> list[str]:
    for _, kind, offset, size, link in sections:
        if kind == 2:  # SHT_SYMTAB: 24-byte entries, names in the linked string table
            strtab = sections[link][2]
            names = []
            for k in range(size // 24):
                at = strtab + struct.unpack_from("<I", elf, offset + 24 * k)[0]
                names.append(elf[at:elf.index(b"\0", at)].decode())
            return names
    return []


def kernel_resources(elf: bytes) -> dict[str, dict[str, int]]:
    """{kernel: {"registers", "frame", "shared"}} of a cubin's forward kernels."""
    sections = _sections(elf)
    symbols = _symbols(elf, sections)
    out: dict[str, dict[str, int]] = {}
    for name, _, offset, size, _ in sections:
        if name.startswith(".nv.shared."):
            out.setdefault(name[len(".nv.shared."):], {})["shared"] = size
        if not name.startswith(".nv.info"):
            continue
        at = offset
        while at < offset + size:
            fmt, attr = elf[at], elf[at + 1]
            if fmt == EIFMT_SVAL:
                length = struct.unpack_from("<H", elf, at + 2)[0]
                if attr in (EIATTR_REGCOUNT, EIATTR_FRAME_SIZE):
                    sym, value = struct.unpack_from("<II", elf, at + 4)
                    key = "registers" if attr == EIATTR_REGCOUNT else "frame"
                    out.setdefault(symbols[sym], {})[key] = value
                at += 4 + length
            elif fmt == EIFMT_NVAL:
                at += 2
            else:
                at += 4
    return {k: v for k, v in out.items() if k.endswith("_cuda_kernel_forward")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--module", default="fillsim.server.solver.kernels")
    parser.add_argument("--block-dim", type=int, default=32,
                        help="threads a block the module is built for (its launch bounds)")
    parser.add_argument("--only", default="", help="comma-separated kernel name prefixes")
    args = parser.parse_args()
    wp.config.quiet = True
    wp.init()
    module = wp.get_module(importlib.import_module(args.module).__name__)
    module.options["block_dim"] = args.block_dim
    with tempfile.TemporaryDirectory() as out:
        wp.compile_aot_module(module.name, arch=HOPPER, module_dir=out, use_ptx=False)
        cubins = list(Path(out).glob("*.cubin"))
        if not cubins:
            raise SystemExit("no cubin written: this Warp build has no NVRTC for sm_90")
        found = kernel_resources(cubins[0].read_bytes())
    wanted = [p for p in args.only.split(",") if p]
    print(f"{'registers':>9} {'frame B':>8} {'shared B':>9}  kernel "
          f"(sm_90, block {args.block_dim})")
    for name, r in sorted(found.items()):
        short = name.removesuffix("_cuda_kernel_forward")
        if wanted and not any(short.startswith(w) for w in wanted):
            continue
        print(f"{r.get('registers', 0):>9} {r.get('frame', 0):>8} {r.get('shared', 0):>9}  "
              f"{short}")


if __name__ == "__main__":
    main()
