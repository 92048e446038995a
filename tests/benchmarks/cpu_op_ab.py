"""CPU A/B of solver versions op by op, on one host thread, interleaved (one process).

usage: python tests/benchmarks/cpu_op_ab.py OLD_SOLVER_DIR [WARMUP_SUBSTEPS] [SAMPLES]
Both solvers step the paper scene through the bench's tool path from the same inputs
(WARMUP_SUBSTEPS, 4000 by default: the stirring phase `fillsim bench` times), then each
recorded op of a substep (keys, sort, density, forces, finish) is timed for the old copy
and this checkout's in turn, so the box's load hits both alike. One host thread: the
per-thread cost of the pair work, which is what two threads divide.
"""

from __future__ import annotations

import inspect
import sys
import time
from pathlib import Path

import numpy as np
import warp as wp

wp.config.quiet = True
old_dir = Path(sys.argv[1])
warmup = int(sys.argv[2]) if len(sys.argv) > 2 else 4000
samples = int(sys.argv[3]) if len(sys.argv) > 3 else 40

from fillsim.server.bench.profile import LABELS  # noqa: E402
from fillsim.server.solver.builders import paper_scene, paper_tool_path  # noqa: E402
from solver_copy import old_and_new  # noqa: E402

solvers = {}
for name, mod in old_and_new(old_dir).items():
    spec, geo = paper_scene()
    # the launch path's ops (a copy from before scene blocks has no such parameter)
    takes_shape = "scene_blocks" in inspect.signature(mod.BatchedSolver).parameters
    shape = {"scene_blocks": False} if takes_shape else {}
    s = mod.BatchedSolver(dt=4e-5, substeps=1, device="cpu", cpu_threads=1, **shape)
    sid = s.add_scene(spec)
    for k in range(warmup):
        s.set_tool_pose(sid, paper_tool_path(geo, k // 10), (0, 0, 0, 1))
        s.step()
    s._upload_poses()
    parity = s._substeps_done % 2
    # a substep's ops (since v13 by parity and host-thread width; before, by parity)
    ops = (s._ops_for(parity, s._step_width()) if hasattr(s, "_ops_for")
           else s._ops.get(parity) or s._substep_ops(parity))
    solvers[name] = dict(zip(LABELS, ops, strict=True))
# the same state in both: an op repeated on it costs what one substep's op costs
times = {name: {label: [] for label in LABELS} for name in solvers}
for _ in range(samples):
    for label in LABELS:
        for name, ops in solvers.items():
            t0 = time.perf_counter()
            ops[label]()
            times[name][label].append(time.perf_counter() - t0)
print(f"{'op':10s}{'old us':>10s}{'new us':>10s}{'new/old':>9s}")
for label in LABELS:
    old = float(np.median(times["solver_old"][label])) * 1e6
    new = float(np.median(times["fillsim.server.solver"][label])) * 1e6
    print(f"{label:10s}{old:10.1f}{new:10.1f}{new / old:9.2f}")
total_old = sum(float(np.median(v)) for v in times["solver_old"].values()) * 1e6
total_new = sum(float(np.median(v)) for v in times["fillsim.server.solver"].values()) * 1e6
print(f"{'substep':10s}{total_old:10.1f}{total_new:10.1f}{total_new / total_old:9.2f}")
