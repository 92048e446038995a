# ruff: noqa: UP018  (Warp needs int(0)/float(0.0) to declare loop-mutable locals)
"""What a launch of the tiled passes' shape costs with no neighbour work in it: N particles
(the paper scene's 2 940 by default), a 32-lane block each, against one thread each, and
what a round of the passes' tile operations adds (a scan and a sum, or the solver's
lane_place), each replayed in a CUDA graph of 20 launches (us a launch).

usage: PYTHONPATH=<warp>:. python3 tests/benchmarks/experiments/tile_floor_probe.py [--n 2940]
(with fillsim/server linked to server/, as gpu_session.sh does)
"""

from __future__ import annotations

import argparse

import warp as wp
from fillsim.server.bench.profile import _replay_us
from fillsim.server.solver.kernels import lane_place

LANES = 32


@wp.kernel
def one_thread(x: wp.array[float], y: wp.array[float]):
    i = wp.tid()
    y[i] = x[i] * 1.0001


@wp.kernel
def tiled_sum(rounds: int, x: wp.array[float], y: wp.array[float]):
    i, lane = wp.tid()
    acc = x[i] + float(lane)
    for _r in range(rounds):
        acc += float(wp.tile_sum(wp.tile(lane))[0])
    total = wp.tile_sum(wp.tile(acc))
    if lane == 0:
        y[i] = total[0]


@wp.kernel
def tiled_scan(rounds: int, x: wp.array[float], y: wp.array[float]):
    i, lane = wp.tid()
    acc = x[i]
    nb = int(0)
    for r in range(rounds):
        on = (lane + r + i) % 2
        at = nb + wp.untile(wp.tile_scan_inclusive(wp.tile(on))) - on
        acc += float(at)
        nb += wp.tile_sum(wp.tile(on))[0]
    total = wp.tile_sum(wp.tile(acc))
    if lane == 0:
        y[i] = total[0] + float(nb)


@wp.kernel
def tiled_bits(rounds: int, x: wp.array[float], y: wp.array[float]):
    i, lane = wp.tid()
    acc = x[i]
    nb = int(0)
    for r in range(rounds):
        on = (lane + r + i) % 2
        place = lane_place(on, lane)  # the solver's
        acc += float(nb + place[0])
        nb += place[1]
    total = wp.tile_sum(wp.tile(acc))
    if lane == 0:
        y[i] = total[0] + float(nb)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, default=2940)
    args = p.parse_args()
    wp.config.quiet = True
    dev = wp.get_device("cuda")
    n = args.n
    x = wp.ones(n, dtype=float, device=dev)
    y = wp.zeros(n, dtype=float, device=dev)
    cases = [("one thread a particle", lambda: wp.launch(one_thread, dim=n, inputs=[x, y],
                                                         device=dev))]
    for rounds in (0, 4, 16):
        for name, k in (("tile_sum", tiled_sum), ("scan + sum", tiled_scan),
                        ("bit-a-lane sum", tiled_bits)):
            if rounds == 0 and k is not tiled_sum:
                continue
            cases.append((f"32 lanes, {rounds} rounds of {name}",
                          lambda k=k, rounds=rounds: wp.launch(
                              k, dim=(n, LANES), inputs=[rounds, x, y], device=dev,
                              block_dim=LANES)))
    for _name, fn in cases:
        fn()  # compile and load before the graphs
    wp.synchronize_device(dev)
    print(f"N = {n}, us a launch (graph replay of 20):")
    for name, fn in cases:
        print(f"  {name:<44}{_replay_us(dev, [fn], repeats=20):8.2f}")


if __name__ == "__main__":
    main()
