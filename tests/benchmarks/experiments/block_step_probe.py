# ruff: noqa: UP018  (Warp needs int(0)/float(0.0) to declare loop-mutable locals)
"""Probe of a different shape of work for small scenes: one thread block per scene runs
whole steps (all substeps) inside one kernel launch, the phases parted by block barriers.

usage: python tests/benchmarks/experiments/block_step_probe.py [--device cuda] [--scenes 1,32]
       [--blocks 1,4] [--threads 256,1024] [--check]

Why: the solver's paper step is bound by launch latency, not work (docs/solver-performance.md:
~8 dependent kernels a substep, 2-3 us each in a CUDA graph, so ~30 us a substep however
fast each kernel is, against the 33 us of the 30 000 steps/s target). A paper-sized scene
(~3 000 particles, ~40 list entries each) is ~0.2 M pair visits a substep, a few us of one
SM's time; 32 such scenes are 32 blocks on 132 SMs. If the whole substep sequence runs
inside one block, the launch latency is paid once per step of 10 substeps.

What it runs: Mueller et al. 2003 forces as Warp's example does (poly6 density, spiky
pressure, viscosity, gravity, a box), clamped-repulsive pressure as the paper, Verlet lists
rebuilt in the block by a brute-force scan (slot order: deterministic, no atomics) when a
particle moved half a skin, semi-implicit Euler. No adhesion, bonds or tool: the question
is what the shape costs, not the model. Prints steps/s per scene for each scene count and,
in the same run, Warp's example at the same N (`fillsim.server.bench.reference`).

One block's SM may be too little for one paper scene (~5 MFLOP a substep: ~10 us of one
SM at peak), so `--blocks B` gives each scene B blocks that meet at a scene barrier in
global memory (arrival count and a sense flag, thread fences); all B x scenes blocks must
be resident at once, so B x scenes <= the SM count (checked). Every particle's sums are
still taken by one thread in list order, so B does not change a bit of the result.
`--threads` sets the block size.

--check (any device): the first substep's density and acceleration against a numpy brute
force over all pairs, and no NaN after 200 steps; on CUDA also the same bits with 4 blocks
a scene as with one.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import warp as wp
from fillsim.server.solver.constants import poly6_constant, spiky_gradient_constant
from fillsim.server.solver.scene_blocks import scene_barrier  # the solver's scene blocks' own

THREADS = 256  # threads per block on CUDA by default (Warp's CPU blocks are one lane)
MAX_NBR = 64
SKIN = 0.1  # list radius (1 + SKIN) h; rebuilt once a particle moved SKIN h / 2

H = 1.0e-3  # smoothing radius, m
SPACING = 0.5 * H
REST = 1000.0  # kg/m^3
K_P = 20.0  # Pa per kg/m^3
MU = 0.1  # Pa s
DT = 4.0e-5  # s
SUBSTEPS = 10
LATTICE = (14, 14, 15)  # 2 940 particles: the paper scene's count


@wp.func
def poly6(r2: float, h2: float, c: float) -> float:
    w = wp.max(h2 - r2, 0.0)
    return c * w * w * w


@wp.kernel
def block_steps(
    x: wp.array2d[wp.vec3],
    v: wp.array2d[wp.vec3],
    a: wp.array2d[wp.vec3],
    rho: wp.array2d[float],
    pressure: wp.array2d[float],
    x_built: wp.array2d[wp.vec3],
    nbr: wp.array3d[wp.int32],
    nnbr: wp.array2d[wp.int32],
    built: wp.array[wp.int32],
    rebuilds: wp.array[wp.int32],
    partial: wp.array2d[float],
    arrived: wp.array[wp.int32],
    sense: wp.array[wp.int32],
    stalled: wp.array[wp.int32],
    barrier_cfg: wp.array[wp.uint64],
    blocks: int,
    n: int,
    substeps: int,
    dt: float,
    h: float,
    mass: float,
    rest: float,
    k_p: float,
    mu: float,
    c_poly6: float,
    c_spiky: float,
    lo: wp.vec3,
    hi: wp.vec3,
):
    g, lane = wp.tid()
    s = g // blocks
    b = g % blocks
    first = b * wp.block_dim() + lane  # this thread's first slot, then every `bd` slots
    bd = blocks * wp.block_dim()
    phase = int(0)
    phase += sense[s]  # no block can flip it before this one arrives at the first barrier
    h2 = h * h
    r2_list = (1.0 + SKIN) * (1.0 + SKIN) * h2
    half_skin2 = (0.5 * SKIN * h) * (0.5 * SKIN * h)
    gravity = wp.vec3(0.0, 0.0, -9.81)
    for _step in range(substeps):
        # lists: rebuilt when a particle left half a skin (a uniform decision: a reduction)
        moved = float(0.0)
        for i in range(first, n, bd):
            d = x[s, i] - x_built[s, i]
            moved = wp.max(moved, wp.dot(d, d))
        block_worst = wp.tile_max(wp.tile(moved))[0]
        if lane == 0:
            partial[s, b] = block_worst
        phase = scene_barrier(arrived, sense, stalled, s, blocks, phase, barrier_cfg)
        worst = float(0.0)
        for k in range(blocks):
            worst = wp.max(worst, partial[s, k])
        rebuild = worst > half_skin2 or built[s] == 0
        # built[s] read by all before anyone sets it
        phase = scene_barrier(arrived, sense, stalled, s, blocks, phase, barrier_cfg)
        if rebuild:
            for i in range(first, n, bd):
                xi = x[s, i]
                c = int(0)
                for j in range(n):
                    d = xi - x[s, j]
                    if j != i and wp.dot(d, d) < r2_list:
                        if c < MAX_NBR:
                            nbr[s, i, c] = j
                        c += 1
                nnbr[s, i] = wp.min(c, MAX_NBR)
            # every list from the same positions before they move on
            phase = scene_barrier(arrived, sense, stalled, s, blocks, phase, barrier_cfg)
            for i in range(first, n, bd):
                x_built[s, i] = x[s, i]
            if first == 0:
                built[s] = 1
                rebuilds[s] = rebuilds[s] + 1
        phase = scene_barrier(arrived, sense, stalled, s, blocks, phase, barrier_cfg)
        # density (eqn 6) and repulsive-only pressure
        for i in range(first, n, bd):
            xi = x[s, i]
            r_sum = poly6(0.0, h2, c_poly6)
            for k in range(nnbr[s, i]):
                d = xi - x[s, nbr[s, i, k]]
                r_sum += poly6(wp.dot(d, d), h2, c_poly6)
            rho[s, i] = mass * r_sum
            pressure[s, i] = wp.max(k_p * (mass * r_sum - rest), 0.0)
        phase = scene_barrier(arrived, sense, stalled, s, blocks, phase, barrier_cfg)
        # pressure (eqn 5) and viscosity (eqn 4) force densities, then a = f / rho + g
        for i in range(first, n, bd):
            xi = x[s, i]
            vi = v[s, i]
            pi = pressure[s, i]
            f = wp.vec3(0.0)
            for k in range(nnbr[s, i]):
                j = nbr[s, i, k]
                d = xi - x[s, j]
                r2 = wp.dot(d, d)
                r = wp.sqrt(r2)
                hr = wp.max(h - r, 0.0)
                vol_j = mass / rho[s, j]
                e = d * (1.0 / wp.max(r, 1.0e-12))
                f += (0.5 * (pi + pressure[s, j]) * vol_j * c_spiky * hr * hr) * e
                # viscosity Laplacian constant = the spiky gradient's in 3-D (constants.py)
                f += (mu * vol_j * c_spiky * hr) * (v[s, j] - vi)
            a[s, i] = f / rho[s, i] + gravity
        phase = scene_barrier(arrived, sense, stalled, s, blocks, phase, barrier_cfg)
        # semi-implicit Euler inside the box (velocity into a wall dropped)
        for i in range(first, n, bd):
            vi = v[s, i] + dt * a[s, i]
            xi = x[s, i] + dt * vi
            for c in range(3):
                if xi[c] < lo[c]:
                    xi[c] = lo[c]
                    vi[c] = wp.max(vi[c], 0.0)
                if xi[c] > hi[c]:
                    xi[c] = hi[c]
                    vi[c] = wp.min(vi[c], 0.0)
            v[s, i] = vi
            x[s, i] = xi
        phase = scene_barrier(arrived, sense, stalled, s, blocks, phase, barrier_cfg)


class BlockProbe:
    """`scenes` copies of a settled-lattice scene, stepped by one launch per step, `blocks`
    blocks of `threads` threads a scene."""

    def __init__(self, scenes: int, device: str, blocks: int = 1, threads: int = THREADS) -> None:
        self.device = wp.get_device(device)
        if blocks > 1 and not self.device.is_cuda:
            raise ValueError("several blocks a scene need CUDA (CPU blocks run one by one)")
        if blocks > 1 and scenes * blocks > self.device.sm_count:
            raise ValueError(
                f"{scenes} x {blocks} blocks cannot all be resident on "
                f"{self.device.sm_count} SMs: a scene barrier would deadlock"
            )
        self.blocks, self.threads = blocks, threads
        nx, ny, nz = LATTICE
        grid = np.stack(np.meshgrid(*[np.arange(k) for k in LATTICE], indexing="ij"), -1)
        pos = (grid.reshape(-1, 3) + 0.5) * SPACING
        self.n = len(pos)
        self.mass = REST * SPACING**3
        self.lo = wp.vec3(0.0, 0.0, 0.0)
        self.hi = wp.vec3(nx * SPACING, ny * SPACING, 2.0 * nz * SPACING)
        shape = (scenes, self.n)
        with wp.ScopedDevice(self.device):
            self.x = wp.array(np.broadcast_to(pos, (*shape, 3)).astype(np.float32), dtype=wp.vec3)
            self.v = wp.zeros(shape, dtype=wp.vec3)
            self.a = wp.zeros(shape, dtype=wp.vec3)
            self.rho = wp.zeros(shape, dtype=float)
            self.pressure = wp.zeros(shape, dtype=float)
            self.x_built = wp.zeros(shape, dtype=wp.vec3)
            self.nbr = wp.zeros((*shape, MAX_NBR), dtype=wp.int32)
            self.nnbr = wp.zeros(shape, dtype=wp.int32)
            self.built = wp.zeros(scenes, dtype=wp.int32)
            self.rebuilds = wp.zeros(scenes, dtype=wp.int32)
            self.partial = wp.zeros((scenes, blocks), dtype=float)
            self.arrived = wp.zeros(scenes, dtype=wp.int32)
            self.sense = wp.zeros(scenes, dtype=wp.int32)
            self.stalled = wp.zeros(scenes, dtype=wp.int32)
            # no host functions (spins only), 2 s before a barrier gives up
            self.barrier_cfg = wp.array(np.array([0, 0, 2_000_000_000], np.uint64),
                                        dtype=wp.uint64)
        self.scenes = scenes

    def step(self, substeps: int = SUBSTEPS) -> None:
        wp.launch_tiled(
            block_steps,
            dim=[self.scenes * self.blocks],
            block_dim=self.threads,
            device=self.device,
            inputs=[
                self.x,
                self.v,
                self.a,
                self.rho,
                self.pressure,
                self.x_built,
                self.nbr,
                self.nnbr,
                self.built,
                self.rebuilds,
                self.partial,
                self.arrived,
                self.sense,
                self.stalled,
                self.barrier_cfg,
                self.blocks,
                self.n,
                substeps,
                DT,
                H,
                self.mass,
                REST,
                K_P,
                MU,
                poly6_constant(H),
                spiky_gradient_constant(H),
                self.lo,
                self.hi,
            ],
        )


def numpy_first_substep(pos: np.ndarray, mass: float) -> tuple[np.ndarray, np.ndarray]:
    """Density and acceleration of a resting scene by brute force over all pairs (float64)."""
    d = pos[:, None, :] - pos[None, :, :]
    r2 = (d**2).sum(-1)
    c6 = poly6_constant(H)
    rho = mass * (c6 * np.maximum(H * H - r2, 0.0) ** 3).sum(1)
    p = np.maximum(K_P * (rho - REST), 0.0)
    r = np.sqrt(r2)
    np.fill_diagonal(r, np.inf)
    hr = np.maximum(H - r, 0.0)
    cs = spiky_gradient_constant(H)
    e = d / r[..., None]
    mag = 0.5 * (p[:, None] + p[None, :]) * (mass / rho[None, :]) * cs * hr * hr
    acc = (mag[..., None] * e).sum(1) / rho[:, None] + np.array([0.0, 0.0, -9.81])
    return rho, acc


def check(device: str) -> None:
    probe = BlockProbe(2, device)
    pos = probe.x.numpy()[0].astype(np.float64)
    probe.step(1)
    rho_ref, acc_ref = numpy_first_substep(pos, probe.mass)
    rho = probe.rho.numpy().copy()  # on the CPU a view of the live array
    acc = probe.a.numpy().copy()
    assert np.allclose(rho[0], rho_ref, rtol=1e-4), np.abs(rho[0] / rho_ref - 1).max()
    scale = np.abs(acc_ref).max()
    assert np.abs(acc[0] - acc_ref).max() <= 1e-3 * scale, np.abs(acc[0] - acc_ref).max()
    assert np.array_equal(probe.x.numpy()[0], probe.x.numpy()[1]), "scenes differ"
    for _ in range(200):
        probe.step()
    x = probe.x.numpy()
    assert np.isfinite(x).all(), "blew up"
    same = "n/a (CPU)"
    if wp.get_device(device).is_cuda:  # 4 blocks a scene: the same bits as one
        multi = BlockProbe(2, device, blocks=4)
        for _ in range(201):
            multi.step(1 if _ == 0 else SUBSTEPS)
        same = bool(np.array_equal(multi.x.numpy(), x))
        assert same, "4 blocks a scene changed the result"
    print(
        f"check on {device}: 4 blocks a scene give the same bits: {same}; density and "
        f"acceleration match numpy (max density error "
        f"{np.abs(rho[0] / rho_ref - 1).max():.1e}); 2 000 substeps finite, "
        f"{int(probe.rebuilds.numpy()[0])} list rebuilds, both scenes identical: "
        f"{np.array_equal(x[0], x[1])}"
    )


def timed(fn, device, calls: int, samples: int) -> float:
    """Median seconds of one call over `samples` batches of `calls`."""
    out = []
    for _ in range(samples):
        wp.synchronize_device(device)
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        wp.synchronize_device(device)
        out.append((time.perf_counter() - t0) / calls)
    return float(np.median(out))


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--device", default=None)
    p.add_argument("--scenes", default="1,32")
    p.add_argument("--blocks", default="1", help="blocks a scene, e.g. 1,2,4")
    p.add_argument("--threads", default=str(THREADS), help="threads a block, e.g. 256,1024")
    p.add_argument("--check", action="store_true")
    args = p.parse_args()
    wp.config.quiet = True
    wp.init()
    device = wp.get_device(args.device)
    if args.check:
        check(device.alias)
        return
    from fillsim.server.bench.reference import WarpExampleSPH  # noqa: PLC0415

    calls = 50 if device.is_cuda else 2
    ex_sec = None
    for scenes in (int(k) for k in args.scenes.split(",")):
        for blocks in (int(k) for k in args.blocks.split(",")):
            for threads in (int(k) for k in args.threads.split(",")):
                if blocks > 1 and (not device.is_cuda or scenes * blocks > device.sm_count):
                    continue
                probe = BlockProbe(scenes, device.alias, blocks, threads)
                for _ in range(40):  # compile, first lists, settle the start
                    probe.step()
                sec = timed(probe.step, device, calls, 9)
                line = (
                    f"block probe {scenes} x {probe.n}, {blocks} x {threads} threads a "
                    f"scene, on {device.name}: {SUBSTEPS / sec:9.0f} steps/s per scene"
                )
                if scenes == 1:
                    if ex_sec is None:
                        ex = WarpExampleSPH(probe.n, SUBSTEPS, device.alias)
                        for _ in range(40):
                            ex.step()
                        ex_sec = timed(ex.step, device, calls, 9)
                    line += f"; Warp's example {SUBSTEPS / ex_sec:9.0f} ({ex_sec / sec:.2f}x)"
                print(line, f"; list rebuilds {int(probe.rebuilds.numpy().max())}", flush=True)


if __name__ == "__main__":
    main()
