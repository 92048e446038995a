"""Per-launch time of one substep, op by op with device synchronisation.

usage: python -m fillsim.server.bench.profile [--device cuda] [--cases paper,1m]
Runs the solver's recorded substep ops eagerly (no graph) so each can be timed alone; the
sum exceeds a graph replay by the launch gaps, which is itself part of the picture.
Labels: keys (tool placement, fast flags, marks of the cells near
fast particles, cell keys), sort (radix sort + cell-start scan), density, forces, finish
(integration, tool force, zeroing the cell counts and marks for the next substep).

On CUDA it also times each op inside a CUDA graph (`--graph`, on by default there): a graph
of the op repeated REPEATS times, replayed, divided by REPEATS. That is the op's share of
a replayed step, launch gap included, which the eager figures (a sync each) hide; the
radix sort and the scan are timed apart there. The figures of ops that change the state
(keys, finish) are costs of the same work, not of a valid simulation.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import numpy as np
import warp as wp

from ..warp_devices import quiet_warp

LABELS = ("keys", "sort", "density", "forces", "finish")
REPEATS = 20


def _replay_us(dev, fns: list, repeats: int = REPEATS, samples: int = 15) -> float:
    """Median us of one pass over fns inside a CUDA graph of `repeats` passes."""
    with wp.ScopedCapture(device=dev) as cap:
        for _ in range(repeats):
            for fn in fns:
                fn()
    wp.capture_launch(cap.graph)
    wp.synchronize_device(dev)
    out = []
    for _ in range(samples):
        t0 = time.perf_counter()
        wp.capture_launch(cap.graph)
        wp.synchronize_device(dev)
        out.append(time.perf_counter() - t0)
    return float(np.median(out)) / repeats * 1e6


def graph_profile(solver, dev) -> dict[str, float]:
    """Each op's cost inside a CUDA graph, and the whole substep's."""
    parity = solver._substeps_done % 2
    ops = solver._ops_for(parity, solver._step_width())
    solver._capture(parity, ops)  # loads the modules and warms the sort's scratch memory
    a, T = solver._arrays, solver._total
    by_label = dict(zip(LABELS, ops, strict=True))
    fns = {label: [op] for label, op in by_label.items() if label != "sort"}
    fns["sort:radix"] = [lambda: wp.utils.radix_sort_pairs(a["keys"], a["order"], T, 0,
                                                           solver._key_bits)]
    fns["sort:scan"] = [lambda: wp.utils.array_scan(a["counts"], a["first"], inclusive=False)]
    out = {f"graph {label}": _replay_us(dev, f) for label, f in fns.items()}
    out["graph substep"] = _replay_us(dev, ops)
    return out


def profile_case(name: str, device: str, calls: int = 30, tiled: bool | None = None,
                 warmup_steps: int = 400, graph: bool = True) -> dict[str, float]:
    from .scenes import build_case  # noqa: PLC0415

    # the launch path's ops (scene blocks are one op a step)
    case = build_case(name, device, substeps=1, tiled=tiled, scene_blocks=False)
    solver = case.solver
    dev = wp.get_device(device)
    times: dict[str, list[float]] = defaultdict(list)
    warm = max(3, warmup_steps)  # past the start transient, as `fillsim bench`
    for k in range(warm):
        case.drive(k)
        solver.step()
    for k in range(calls):
        case.drive(warm + k)
        solver._upload_poses()
        parity = solver._substeps_done % 2
        ops = solver._ops_for(parity, solver._step_width())
        assert len(ops) == len(LABELS)
        for label, op in zip(LABELS, ops, strict=True):
            wp.synchronize_device(dev)
            t0 = time.perf_counter()
            op()
            wp.synchronize_device(dev)
            times[label].append(time.perf_counter() - t0)
        solver._substeps_done += 1
        for sc in solver._scenes.values():
            sc.pose_from[:] = sc.pose_to
        solver._poses_dirty = True
    prof = {k: float(np.median(v)) * 1e6 for k, v in times.items()}
    if graph and dev.is_cuda:
        try:
            prof.update(graph_profile(solver, dev))
        except Exception as exc:  # noqa: BLE001 - the eager figures still stand
            print(f"graph profile of {name} failed: {exc!r}")
    return prof


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--device", default=None)
    p.add_argument("--cases", default="paper,1m")
    p.add_argument("--tiled", default="auto", choices=("auto", "on", "off"))
    p.add_argument("--warmup-steps", type=int, default=400)
    p.add_argument("--graph", default=True, action=argparse.BooleanOptionalAction,
                   help="CUDA: also time each op inside a graph (default on)")
    args = p.parse_args()
    quiet_warp()
    tiled = {"auto": None, "on": True, "off": False}[args.tiled]
    for name in args.cases.split(","):
        prof = profile_case(name, args.device, tiled=tiled, warmup_steps=args.warmup_steps,
                            graph=args.graph)
        print(f"profile {name} on {wp.get_device(args.device).name} tiled={args.tiled} "
              "(median us per op)")
        for kind in ("eager", "graph"):
            part = {k: v for k, v in prof.items() if k.startswith("graph ") == (kind == "graph")}
            if not part:
                continue
            print(f" {kind}:")
            for k, v in sorted(part.items(), key=lambda kv: -kv[1]):
                print(f"  {k.removeprefix('graph '):<22}{v:10.1f}")
            ops_only = {k: v for k, v in part.items() if k != "graph substep"}
            print(f"  {'sum of ops':<22}{sum(ops_only.values()):10.1f}")


if __name__ == "__main__":
    main()
