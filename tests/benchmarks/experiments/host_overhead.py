"""Whether the bench's CUDA step is bound by the GPU or by the host's work around it.

usage: PYTHONPATH=<warp>:. python3 tests/benchmarks/experiments/host_overhead.py
       [--cases paper,batch8] [--calls 200]

After the bench's warm-up (40 calls of 10 steps, the tool stirring), three loops of the
same calls, us a step: (1) the bench's: drive the tool, step, one sync at the end; (2) the
same with the host's time to return from each call (no sync), which is the host's share
if it cannot run ahead of the GPU; (3) the step's CUDA graph replayed alone (no pose
upload, no Python around it): the GPU's own rate. (1) near (3): GPU bound; (1) above (3)
by about (2): the host's work does not overlap the GPU's (the pose uploads from pageable
memory, the launch, Python).
"""

from __future__ import annotations

import argparse
import time

import warp as wp
from kernel_times import SUBSTEPS, warmed_case  # this folder (the script's own)


def measure(name: str, calls: int, device: str) -> None:
    case, call = warmed_case(name, device)
    solver = case.solver
    t0 = time.perf_counter()
    for k in range(40, 40 + calls):
        call(k)
    wp.synchronize()
    bench_us = (time.perf_counter() - t0) / (calls * SUBSTEPS) * 1e6
    host = 0.0
    t0 = time.perf_counter()
    for k in range(40 + calls, 40 + 2 * calls):
        h0 = time.perf_counter()
        call(k)
        host += time.perf_counter() - h0
    wp.synchronize()
    again_us = (time.perf_counter() - t0) / (calls * SUBSTEPS) * 1e6
    host_us = host / (calls * SUBSTEPS) * 1e6
    if not solver.use_graph:  # the CPU: a dry run
        print(f"{name}: {bench_us:.1f} and {again_us:.1f} us a step, host {host_us:.1f}")
        return
    graph = solver._graphs[solver._substeps_done % 2]
    wp.synchronize()
    t0 = time.perf_counter()
    for _ in range(calls):
        wp.capture_launch(graph)
    wp.synchronize()
    replay_us = (time.perf_counter() - t0) / (calls * SUBSTEPS) * 1e6
    print(f"{name}: bench loop {bench_us:.1f} us a step ({1e6 / bench_us:.0f} steps/s), "
          f"again {again_us:.1f} with the host returning after {host_us:.1f}; graph "
          f"alone {replay_us:.1f} ({1e6 / replay_us:.0f} steps/s)")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cases", default="paper,batch8")
    p.add_argument("--calls", type=int, default=200)
    p.add_argument("--device", default="cuda", help="cuda (cpu: a dry run)")
    args = p.parse_args()
    wp.config.quiet = True
    for name in args.cases.split(","):
        measure(name, args.calls, args.device)


if __name__ == "__main__":
    main()
