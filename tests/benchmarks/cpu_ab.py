"""CPU A/B of solver versions against Warp's example, step by step interleaved (one process).

usage: python tests/benchmarks/cpu_ab.py OLD_SOLVER_DIR [START] [STEPS]
OLD_SOLVER_DIR: a copy of an older server/solver (e.g. `git archive f28927e server | tar -x
-C .basesrv`, then .basesrv/server/solver). Each step() of 10 substeps of the paper scene is
timed for the old solver, this checkout's and the example in turn, so the box's load (+-50 %
on the shared 2-core CPU) hits all three alike; START steps are run first (3: the start
transient the bench times on CPU; 60: a calmer stirring phase).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import warp as wp

wp.config.quiet = True
old_dir, start, steps = Path(sys.argv[1]), int(sys.argv[2] if len(sys.argv) > 2 else 3), int(
    sys.argv[3] if len(sys.argv) > 3 else 15)

from fillsim.server.bench.reference import WarpExampleSPH  # noqa: E402
from fillsim.server.solver.builders import paper_scene, paper_tool_path  # noqa: E402
from solver_copy import old_and_new  # noqa: E402

solvers = {}
for name, mod in old_and_new(old_dir).items():
    spec, geo = paper_scene()
    s = mod.BatchedSolver(dt=4e-5, substeps=10, device="cpu")
    sid = s.add_scene(spec)
    for k in range(start):
        s.set_tool_pose(sid, paper_tool_path(geo, k), (0, 0, 0, 1))
        s.step()
    solvers[name] = (s, sid)
ex = WarpExampleSPH(len(spec.kinds), 10, "cpu")
for _ in range(3):
    ex.step()
times: dict[str, list[float]] = {name: [] for name in solvers} | {"example": []}
names = list(solvers)
for k in range(start, start + steps):
    # the solvers' order turns each step: the first after the one-thread example finds the
    # second core idle (on a VM, descheduled), which an A/A run showed costs up to ~10 %
    for name in names[k % len(names):] + names[:k % len(names)]:
        s, sid = solvers[name]
        s.set_tool_pose(sid, paper_tool_path(geo, k), (0, 0, 0, 1))
        t0 = time.perf_counter()
        s.step()
        times[name].append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    ex.step()
    times["example"].append(time.perf_counter() - t0)
ref = float(np.median(times["example"]))
for name, v in times.items():
    med = float(np.median(v))
    print(f"{name:24s} {10 / med:7.1f} steps/s  ratio to the example {ref / med:.2f}")
