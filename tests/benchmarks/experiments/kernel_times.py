"""Each kernel's time on the GPU within a step of the bench's scenes (Warp's CUDA activity
timing around eager launches: kernel execution, without the graph's launch gaps).

usage: PYTHONPATH=<warp>:. python3 tests/benchmarks/experiments/kernel_times.py
       [--cases paper,batch32] [--calls 5] [--shape auto|launches|blocks]
The sum over kernels against a graph replay's step says how much of a replayed step is
kernel work and how much is the gaps between nodes. Warp's radix sort and scan run in
native code and are not among Warp's launches here.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections import defaultdict

import warp as wp
from fillsim.server.bench.scenes import build_case

SUBSTEPS = 10  # a call, as the bench's (the tool's path advances a call)


def warmed_case(name: str, device: str, shape: bool | None = None):
    """(the bench's case, its call k: the tool's pose, then a step) after the bench's
    warm-up: 40 calls, 400 steps of the tool stirring."""
    case = build_case(name, device, SUBSTEPS, scene_blocks=shape)

    def call(k: int) -> None:
        case.drive(k)
        case.solver.step()

    for k in range(40):
        call(k)
    wp.synchronize()
    return case, call


def kernel_times(name: str, calls: int, shape: bool | None, device: str) -> None:
    case, call = warmed_case(name, device, shape)
    solver = case.solver
    t0 = time.perf_counter()
    for k in range(40, 40 + calls):
        call(k)
    wp.synchronize()
    steps = calls * SUBSTEPS
    replay_us = (time.perf_counter() - t0) / steps * 1e6
    solver.use_graph = False
    per_kernel: dict[str, list[float]] = defaultdict(list)
    for k in range(calls):
        wp.timing_begin(cuda_filter=wp.TIMING_KERNEL | wp.TIMING_KERNEL_BUILTIN)
        call(40 + calls + k)
        for r in wp.timing_end():
            per_kernel[r.name].append(r.elapsed * 1e3)  # ms -> us
    shape_name = "blocks" if solver.scene_blocks else "launches"
    print(f"{name} ({shape_name}): graph replay {replay_us:.1f} us a step; kernels, "
          f"us a step over {steps} eager steps:")
    total = 0.0
    for kname, times in sorted(per_kernel.items(), key=lambda kv: -sum(kv[1])):
        share = sum(times) / steps
        total += share
        print(f"  {kname:<48}{share:8.1f}  ({len(times) / steps:.1f} launches a step, "
              f"median {statistics.median(times):.1f} us)")
    print(f"  {'sum of kernels':<48}{total:8.1f}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cases", default="paper,batch32")
    p.add_argument("--calls", type=int, default=5, help="calls of 10 steps timed")
    p.add_argument("--device", default="cuda", help="cuda (cpu: a dry run, no timings)")
    p.add_argument("--shape", choices=("auto", "launches", "blocks"), default="auto")
    p.add_argument("--lineinfo", action="store_true",
                   help="build the CUDA modules with line information (Nsight Compute's "
                        "source view names the Python lines; another module hash)")
    args = p.parse_args()
    wp.config.quiet = True
    wp.config.lineinfo = args.lineinfo
    shape = {"auto": None, "launches": False, "blocks": True}[args.shape]
    for name in args.cases.split(","):
        kernel_times(name, args.calls, shape, args.device)


if __name__ == "__main__":
    main()
