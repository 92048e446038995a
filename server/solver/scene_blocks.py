# ruff: noqa: UP018  (Warp needs int(0)/float(0.0) to declare loop-mutable locals)
"""Whole steps in one launch: each scene's blocks run all substeps, phases parted by barriers.

The launch path (kernels.py, one launch per phase) pays a kernel launch, 2-3 us in a CUDA
graph, for each of ~4 phases a substep, however little work a small scene gives each:
at the paper scene's size that latency is most of the step. Here one launch steps every
scene through all substeps of a step: scene s gets `blocks` thread blocks, whose threads
share its slots and wait for each other between phases (keys, grid sort when the scene
rebuilds, density, forces, finish). Blocks of different scenes never wait for each other.

The phases call the same per-particle functions as the launch path, in the same visit
order: the grid of a scene is sorted in-block, cell by cell in slot order, as the stable
radix sort orders it, so a step gives the same bits as the launch path with one thread
per particle (the CPU's path). Only scenes of the epoch grid (<= EPOCH_GRID_MAX_SLOTS)
run here: their grids are sorted only when they rebuild.

A scene barrier across blocks needs all of the scene's blocks resident at once: the solver
gives a scene several blocks only while all blocks of the launch fit one per SM. On the
CPU a scene's blocks are the solver's host threads, one launch each (Warp runs a CPU
launch's blocks one after another), meeting at the same barrier in host memory.
"""

from __future__ import annotations

import warp as wp

from . import kernels as K
from .kernels import SceneParams

wp.set_module_options({"enable_backward": False, "fast_math": True})  # as kernels.py


def register_cap(threads: int) -> int:
    """Registers a thread that let a block of `threads` run on one SM (sm_90): the block's
    warps go round the SM's four sub-partitions, each with a quarter of the 65 536
    registers, so the one holding ceil(warps / 4) of them sets the cap (in whole 8s).
    On an H100, 320, 352 and 416 threads capped at 65 536 / threads failed to launch
    (CUDA error 701); 384 at 168 and 512 at 128 run."""
    warps = -(-threads // 32)
    warps_on_one = -(-warps // 4)
    return min(255, 16384 // (32 * warps_on_one) // 8 * 8)


# threads per block on CUDA (a CPU block is one lane unless Warp's CPU blocks). batch32 on
# an H100 (v24, 2026-12-25): 384 threads at 168 registers (56 bytes spilled a thread)
# 5 136-5 205 steps/s, 512 at 128 (224 bytes) 4 881-4 927, 288 at 168 4 395-4 487, 256 at
# 255 (none spilled) 4 354-4 378: 512's spill costs more than the quarter of the lanes
# that 384 gives up, and fewer lanes than 384 cost more than the spill they save
THREADS = 384
MAX_REGISTERS = register_cap(THREADS)


@wp.func_native("""
#if defined(__CUDA_ARCH__)
__syncthreads();
if (threadIdx.x == 0 && blocks > 1) {
    __threadfence();  // this block's writes visible before it counts as arrived
    if (atomicAdd(&arrived.data[s], 1) == blocks - 1) {
        atomicExch(&arrived.data[s], 0);
        __threadfence();
        atomicExch(&sense.data[s], 1 - phase);
    } else {
        // bounded: a block that never arrives (not resident) stalls the scene, not the GPU
        unsigned long long t0, t;
        asm volatile("mov.u64 %0, %%globaltimer;" : "=l"(t0));
        while (atomicAdd(&sense.data[s], 0) == phase) {
            if (atomicAdd(&stalled.data[s], 0) != 0) break;  // another block gave up
            asm volatile("mov.u64 %0, %%globaltimer;" : "=l"(t));
            if (t - t0 > cfg.data[2]) {
                atomicExch(&stalled.data[s], 1);
                break;
            }
        }
    }
    __threadfence();
}
__syncthreads();
#else
WP_TILE_SYNC();  // Warp's CPU blocks (fibers): the lanes of a block meet here
if (blocks > 1) {  // one-lane blocks on as many host threads, all running (the solver's pool)
    if (__atomic_fetch_add(&arrived.data[s], 1, __ATOMIC_ACQ_REL) == blocks - 1) {
        __atomic_store_n(&arrived.data[s], 0, __ATOMIC_RELAXED);
        __atomic_store_n(&sense.data[s], 1 - phase, __ATOMIC_RELEASE);
    } else {
        // spin a few tens of us, then give the core away each round: the partner may be
        // waiting for it (more runnable threads than cores). cfg: libc's sched_yield and
        // clock_gettime by address (a snippet cannot include headers), the timeout in ns.
        signed spins = 0;
        wp::int64 t0 = -1;
        while (__atomic_load_n(&sense.data[s], __ATOMIC_ACQUIRE) == phase) {
#if defined(__x86_64__)
            __builtin_ia32_pause();
#endif
            if (spins < 2000) {
                ++spins;
                continue;
            }
            if (__atomic_load_n(&stalled.data[s], __ATOMIC_ACQUIRE) != 0) {
                break;  // another thread of the scene gave up
            }
            if (cfg.data[0] != 0) {
                reinterpret_cast<signed (*)(void)>(cfg.data[0])();  // int: a macro here
            }
            if (cfg.data[1] != 0) {
                struct { wp::int64 sec; wp::int64 nsec; } now;  // struct timespec
                reinterpret_cast<signed (*)(signed, void*)>(cfg.data[1])(1, &now);  // Linux's
                // CLOCK_MONOTONIC
                wp::int64 ns = now.sec * 1000000000LL + now.nsec;
                if (t0 < 0) {
                    t0 = ns;
                } else if (ns - t0 > (wp::int64)cfg.data[2]) {
                    __atomic_store_n(&stalled.data[s], 1, __ATOMIC_RELEASE);
                    break;
                }
            }
        }
    }
}
#endif
return 1 - phase;
""")
def scene_barrier(
    arrived: wp.array[wp.int32], sense: wp.array[wp.int32], stalled: wp.array[wp.int32],
    s: int, blocks: int, phase: int, cfg: wp.array[wp.uint64],
) -> int:
    """Every thread of scene s's `blocks` blocks waits here until all have arrived (arrival
    count and sense flip in global memory, fenced); returns the next phase. On the CPU a
    block is one lane (or Warp's CPU block fibers, which switch here) and a scene's blocks
    are launches on as many host threads, meeting the same way in host memory.

    A wait longer than cfg[2] ns marks the scene stalled, and every later barrier of the
    scene passes at once: the step ends (its results void) and the solver reports the
    scene instead of hanging. cfg: (sched_yield, clock_gettime, timeout_ns), addresses 0
    on CUDA (the GPU's own timer)."""
    ...


@wp.func_native("""
#if defined(__CUDA_ARCH__)
return atomicAdd(&claimed.data[c], chunk);
#else
return __atomic_fetch_add(&claimed.data[c], chunk, __ATOMIC_RELAXED);
#endif
""")
def claim(claimed: wp.array[wp.int32], c: int, chunk: int) -> int:
    """The next `chunk` slots of a pass's work counter c: its offset before the claim (the
    scene barriers order the claims against the counter's reset)."""
    ...


@wp.func
def lead_lanes(p: SceneParams, lanes: int, chunk: int) -> int:
    # Strided shares (chunk 0: CUDA, CPU fibers): the first warps' lanes take the scene's
    # tool particles, one each, and no other slot. The tool's particles are all fast
    # while it moves: each walks the grid in the density pass, the longest chain of a
    # substep; in plain slot order the tool's run fell on lanes that also held a filling
    # slot, so the density and force phases waited for a walker and a filling particle
    # in one thread. Whole warps, so no warp mixes a walker with list sums. 0: plain
    # strides (no tool run, or too few lanes to spare; chunks claimed on host threads).
    t = p.tool_hi - p.tool_lo
    if chunk > 0 or t <= 0:
        return 0
    lead = (t + 31) // 32 * 32
    if 2 * lead > lanes:
        return 0
    return lead


@wp.func
def lane_share(p: SceneParams, lane: int, lanes: int, lead: int) -> wp.vec3i:
    # (first, end, step) of a lane's share in share order (share_slot): with lead lanes,
    # lane < lead has tool particle `lane` (if any), the others stride over the rest
    n = p.slot_end - p.slot_offset
    if lead == 0:
        return wp.vec3i(lane, n, lanes)
    t = p.tool_hi - p.tool_lo
    if lane < lead:
        return wp.vec3i(lane, t, lead)
    return wp.vec3i(t + lane - lead, n, lanes - lead)


@wp.func
def share_slot(p: SceneParams, u: int, lead: int) -> int:
    # The slot at share position u: with lead lanes the tool's run first, then the other
    # slots in slot order (neighbouring lanes, neighbouring slots); else slot order.
    t = int(0)
    if lead > 0:
        t = p.tool_hi - p.tool_lo
    if u < t:
        return p.slot_offset + p.tool_lo + u
    k = u - t
    if k >= p.tool_lo:
        k += t
    return p.slot_offset + k


@wp.func
def piece_start(claimed: wp.array[wp.int32], c: int, share: wp.vec3i, chunk: int) -> int:
    # chunk 0: the lane's share is one strided piece; else the first chunk it claims
    if chunk == 0:
        return share[0]
    return claim(claimed, c, chunk)


@wp.func
def piece_stop(start: int, share: wp.vec3i, chunk: int) -> int:
    if chunk == 0:
        return share[1]
    return wp.min(start + chunk, share[1])


@wp.func
def next_piece(claimed: wp.array[wp.int32], c: int, share: wp.vec3i, chunk: int) -> int:
    if chunk == 0:
        return share[1]
    return claim(claimed, c, chunk)


@wp.func
def carry_bonds(i: int, max_bonds: int, bonds_prev: wp.array[wp.int32],
                nbonds_prev: wp.array[wp.int32], bonds_next: wp.array[wp.int32],
                nbonds_next: wp.array[wp.int32]):
    # Slot i's new bonds copied over its previous ones: a step reads and writes the same
    # two arrays in every substep, which the launch path alternates. Swapping them inside
    # the kernel kept both pairs of array descriptors live in registers through the forces
    # pass (sm_90 at 256 threads: 216 registers against 182; at 512 threads, capped at 128,
    # 352 bytes spilled a thread against 208); a copy of the <= max_bonds entries costs less.
    # After a step both hold the same bonds, so the launch path's parity finds them too.
    n = nbonds_next[i]
    nbonds_prev[i] = n
    base = i * max_bonds
    for b in range(wp.min(n, max_bonds)):
        bonds_prev[base + b] = bonds_next[base + b]


@wp.func
def sort_scene(
    s: int,
    p: SceneParams,
    lane: int,
    lanes: int,
    blocks: int,
    phase: int,
    x: wp.array[wp.vec3],
    x_built: wp.array[wp.vec3],
    kind: wp.array[wp.int32],
    scene: wp.array[wp.int32],
    params: wp.array[SceneParams],
    stale: wp.array[wp.int32],
    nfast: wp.array[wp.int32],
    keys: wp.array[wp.int32],
    counts: wp.array[wp.int32],
    first: wp.array[wp.int32],
    order: wp.array[wp.int32],
    scan_part: wp.array[wp.int32],
    arrived: wp.array[wp.int32],
    sense: wp.array[wp.int32],
    stalled: wp.array[wp.int32],
    barrier_cfg: wp.array[wp.uint64],
) -> int:
    # Counting sort of the scene's slots into its cells, in its own range of `order`
    # (slot_offset.., non-empty slots only; first[] of the scene's end cell marks where they
    # end), each cell's run in ascending slot order as the launch path's stable sort. The
    # counts return to zero (the placement counts them down), as the next sort needs.
    # Lanes from `lanes` on only meet the barriers (the CPU's host threads: Warp's CPU
    # atomics are plain read-modify-writes, so one thread sorts).
    lo = p.slot_offset
    c0 = p.cell_offset
    nc = p.nx * p.ny * p.nz + 1  # the scene's cells and its end cell
    works = lane < lanes
    if works:
        for i in range(lo + lane, p.slot_end, lanes):
            key = K.slot_sort_key(i, x, x_built, kind, scene, params, stale, nfast)
            keys[i] = key
            if key >= 0:
                wp.atomic_add(counts, key, 1)
    phase = scene_barrier(arrived, sense, stalled, s, blocks, phase, barrier_cfg)
    # exclusive scan of the counts: each lane a contiguous chunk of cells
    chunk = (nc + lanes - 1) // lanes
    c_lo = wp.min(c0 + lane * chunk, c0 + nc)
    c_hi = wp.min(c_lo + chunk, c0 + nc)
    if works:
        total = int(0)
        for c in range(c_lo, c_hi):
            total += counts[c]
        scan_part[s * lanes + lane] = total
    phase = scene_barrier(arrived, sense, stalled, s, blocks, phase, barrier_cfg)
    if works:
        start = lo
        for k in range(lane):
            start += scan_part[s * lanes + k]
        for c in range(c_lo, c_hi):
            first[c] = start
            start += counts[c]
    phase = scene_barrier(arrived, sense, stalled, s, blocks, phase, barrier_cfg)
    # place (any order within a cell: integer atomics), then order each cell's short run
    if works:
        for i in range(lo + lane, p.slot_end, lanes):
            key = keys[i]
            if key >= 0:
                order[first[key] + wp.atomic_sub(counts, key, 1) - 1] = i
    phase = scene_barrier(arrived, sense, stalled, s, blocks, phase, barrier_cfg)
    if works:
        for c in range(c0 + lane, c0 + nc - 1, lanes):
            a = first[c]
            for q in range(a + 1, first[c + 1]):
                j = order[q]
                r = q
                while r > a:
                    if order[r - 1] < j:
                        break
                    order[r] = order[r - 1]
                    r -= 1
                order[r] = j
    return scene_barrier(arrived, sense, stalled, s, blocks, phase, barrier_cfg)


@wp.func
def scene_substep(
    s: int,
    p: SceneParams,
    lane: int,
    lanes: int,
    blocks: int,
    phase: int,
    alpha: float,
    first_substep: int,
    last_substep: int,
    dt: float,
    inv_dt: float,
    semi_implicit: int,
    weight: float,
    max_neighbours: int,
    max_bonds: int,
    overflow_row: int,
    atomic_lanes: int,
    chunk: int,
    x: wp.array[wp.vec3],
    xm: wp.array[wp.vec4],
    v: wp.array[wp.vec3],
    accel: wp.array[wp.vec3],
    x_local: wp.array[wp.vec3],
    x_built: wp.array[wp.vec3],
    kind: wp.array[wp.int32],
    mass: wp.array[float],
    rest_density: wp.array[float],
    k_pressure: wp.array[float],
    k_adhesion: wp.array[float],
    viscosity: wp.array[float],
    rho: wp.array[float],
    volume: wp.array[float],
    pressure: wp.array[float],
    static_rho: wp.array[float],
    scene: wp.array[wp.int32],
    params: wp.array[SceneParams],
    pose_from_p: wp.array[wp.vec3],
    pose_from_q: wp.array[wp.quat],
    pose_to_p: wp.array[wp.vec3],
    pose_to_q: wp.array[wp.quat],
    stale: wp.array[wp.int32],
    unsorted: wp.array[wp.int32],
    fast: wp.array[wp.int32],
    nfast: wp.array[wp.int32],
    near_fast: wp.array[wp.int32],
    fast_bits: wp.array[wp.uint32],
    sort_now: wp.array[wp.int32],
    keys: wp.array[wp.int32],
    counts: wp.array[wp.int32],
    first: wp.array[wp.int32],
    order: wp.array[wp.int32],
    scan_part: wp.array[wp.int32],
    nbr: wp.array[wp.int32],
    nnbr: wp.array[wp.int32],
    list_bonds: wp.array[wp.int32],
    bonds_prev: wp.array[wp.int32],
    nbonds_prev: wp.array[wp.int32],
    bonds_next: wp.array[wp.int32],
    nbonds_next: wp.array[wp.int32],
    overflow: wp.array[wp.int32],
    tool_f: wp.array[wp.vec3],
    flags: wp.array[wp.int32],
    tool_start: wp.array[wp.int32],
    tool_slots: wp.array[wp.int32],
    force_out: wp.array[wp.vec3],
    torque_out: wp.array[wp.vec3],
    bad: wp.array[wp.int32],
    tool_partial: wp.array[wp.vec3],
    tool_arrived: wp.array[wp.int32],
    arrived: wp.array[wp.int32],
    sense: wp.array[wp.int32],
    stalled: wp.array[wp.int32],
    barrier_cfg: wp.array[wp.uint64],
    claimed: wp.array[wp.int32],
    nstate: wp.array[K.NeighbourState],
) -> int:
    # The launch path's substep (grid_keys, sort, density, forces, finish) for scene s;
    # keys and sort (integer atomics) on the first atomic_lanes lanes only
    lo = p.slot_offset
    hi = p.slot_end
    if lane == 0 and chunk > 0:
        # the passes' work counters: every lane is past the last substep's claims
        for c in range(3):
            claimed[3 * s + c] = 0
    if lane < atomic_lanes:
        for i in range(lo + lane, hi, atomic_lanes):
            K.slot_keys(i, x, v, x_local, x_built, kind, scene, params, pose_from_p,
                        pose_from_q, pose_to_p, pose_to_q, alpha, inv_dt, max_neighbours, nnbr,
                        stale, fast, fast, nfast, near_fast, fast_bits, sort_now, 1, mass, xm,
                        1)
    phase = scene_barrier(arrived, sense, stalled, s, blocks, phase, barrier_cfg)
    # a rebuilding scene bins its current positions; after a relayout the epoch ones
    if K.scene_rebuilds(p, s, stale, nfast) == 1 or unsorted[s] == 1:
        phase = sort_scene(s, p, lane, atomic_lanes, blocks, phase, x, x_built, kind, scene,
                           params, stale, nfast, keys, counts, first, order, scan_part, arrived,
                           sense, stalled, barrier_cfg)
        if lane == 0:
            unsorted[s] = 0  # every lane read it before the sort's barriers
    # Density, forces and integration in slot order: each lane takes strided pieces
    # (chunk 0: CUDA, neighbouring threads on neighbouring slots; the tool's particles
    # first, on lanes of their own: lead_lanes) or claims runs of
    # `chunk` slots from the pass's counter (host threads: a core that runs slower, or
    # starts later, takes fewer). Slot order, not the grid's: a scene's slots are grouped
    # by kind, so a warp's threads take the same path (walls leave the forces pass at
    # once); in cell order half a warp's threads sat idle (H100, Nsight Compute: 14 of 32
    # active; batch32 1.06-1.07x in slot order). Each particle's sums are its own,
    # whoever works it: same bits.
    lead = lead_lanes(p, lanes, chunk)
    share = lane_share(p, lane, lanes, lead)
    n = share[1]  # where this lane's share ends (a tool lane's: the tool's particles)
    stride = share[2]
    if chunk > 0:
        stride = 1
    u0 = int(piece_start(claimed, 3 * s, share, chunk))
    while u0 < n:
        for u in range(u0, piece_stop(u0, share, chunk), stride):
            q = share_slot(p, u, lead)
            K.particle_density(q, x, xm, kind, mass, rest_density, k_pressure, scene,
                               params, order, first, stale, fast, nfast, near_fast,
                               fast_bits, max_neighbours, nbr, nnbr, x_built, static_rho,
                               rho, volume, pressure, v, viscosity, k_adhesion, nstate)
        u0 = next_piece(claimed, 3 * s, share, chunk)
    phase = scene_barrier(arrived, sense, stalled, s, blocks, phase, barrier_cfg)
    u0 = piece_start(claimed, 3 * s + 1, share, chunk)
    while u0 < n:
        for u in range(u0, piece_stop(u0, share, chunk), stride):
            q = share_slot(p, u, lead)
            K.particle_forces(q, x, v, kind, mass, k_adhesion, viscosity, rho, volume,
                              pressure, scene, params, order, first, stale, fast, nfast,
                              near_fast, fast_bits, max_neighbours, nbr, nnbr, list_bonds,
                              max_bonds, bonds_prev, nbonds_prev, bonds_next, nbonds_next,
                              overflow, overflow_row, accel, tool_f, flags, nstate)
        u0 = next_piece(claimed, 3 * s + 1, share, chunk)
    phase = scene_barrier(arrived, sense, stalled, s, blocks, phase, barrier_cfg)
    # finish: integrate, carry the bonds over, sum the tool force, clear the scene's
    # per-substep scratch (nobody reads it after the forces pass; the counts are zero
    # again after any sort)
    u0 = piece_start(claimed, 3 * s + 2, share, chunk)
    while u0 < n:
        for u in range(u0, piece_stop(u0, share, chunk), stride):
            i = share_slot(p, u, lead)
            K.integrate_particle(i, x, v, accel, kind, scene, params, dt, semi_implicit, bad)
            carry_bonds(i, max_bonds, bonds_prev, nbonds_prev, bonds_next, nbonds_next)
        u0 = next_piece(claimed, 3 * s + 2, share, chunk)
    c0 = p.cell_offset
    for c in range(c0 + lane, c0 + p.nx * p.ny * p.nz, lanes):
        near_fast[c] = 0
    for w in range(p.bit_offset + lane, p.bit_offset + p.bit_words, lanes):
        fast_bits[w] = wp.uint32(0)
    # the tool sum over the lanes that may share it (CUDA: real atomics; a CPU scene's
    # blocks run at once on host threads, where one lane sums)
    tool_lanes = K.tool_sum_lanes(atomic_lanes)
    if lane < tool_lanes:
        K.finish_scene(s, lane, tool_lanes, tool_start, tool_slots, x_local, tool_f,
                       pose_from_p, pose_from_q, pose_to_p, pose_to_q, alpha, weight,
                       first_substep, last_substep, force_out, torque_out, bad, tool_partial,
                       tool_arrived, stale, nfast, 8)
    return scene_barrier(arrived, sense, stalled, s, blocks, phase, barrier_cfg)


@wp.kernel(cuda_max_registers=MAX_REGISTERS)
def scene_steps(
    blocks: int,
    block0: int,
    block_step: int,
    substeps: int,
    alphas: wp.array[float],
    dt: float,
    inv_dt: float,
    weight: float,
    semi_implicit: int,
    max_neighbours: int,
    max_bonds: int,
    overflow_rows: int,
    atomic_lanes: int,
    chunk: int,
    x: wp.array[wp.vec3],
    xm: wp.array[wp.vec4],
    v: wp.array[wp.vec3],
    accel: wp.array[wp.vec3],
    x_local: wp.array[wp.vec3],
    x_built: wp.array[wp.vec3],
    kind: wp.array[wp.int32],
    mass: wp.array[float],
    rest_density: wp.array[float],
    k_pressure: wp.array[float],
    k_adhesion: wp.array[float],
    viscosity: wp.array[float],
    rho: wp.array[float],
    volume: wp.array[float],
    pressure: wp.array[float],
    static_rho: wp.array[float],
    scene: wp.array[wp.int32],
    params: wp.array[SceneParams],
    pose_from_p: wp.array[wp.vec3],
    pose_from_q: wp.array[wp.quat],
    pose_to_p: wp.array[wp.vec3],
    pose_to_q: wp.array[wp.quat],
    stale: wp.array[wp.int32],
    unsorted: wp.array[wp.int32],
    fast: wp.array[wp.int32],
    nfast: wp.array[wp.int32],
    near_fast: wp.array[wp.int32],
    fast_bits: wp.array[wp.uint32],
    sort_now: wp.array[wp.int32],
    keys: wp.array[wp.int32],
    counts: wp.array[wp.int32],
    first: wp.array[wp.int32],
    order: wp.array[wp.int32],
    scan_part: wp.array[wp.int32],
    nbr: wp.array[wp.int32],
    nnbr: wp.array[wp.int32],
    list_bonds: wp.array[wp.int32],
    bonds_prev: wp.array[wp.int32],
    nb_prev: wp.array[wp.int32],
    bonds_next: wp.array[wp.int32],
    nb_next: wp.array[wp.int32],
    overflow: wp.array[wp.int32],
    tool_f: wp.array[wp.vec3],
    flags: wp.array[wp.int32],
    tool_start: wp.array[wp.int32],
    tool_slots: wp.array[wp.int32],
    force_out: wp.array[wp.vec3],
    torque_out: wp.array[wp.vec3],
    bad: wp.array[wp.int32],
    tool_partial: wp.array[wp.vec3],
    tool_arrived: wp.array[wp.int32],
    arrived: wp.array[wp.int32],
    sense: wp.array[wp.int32],
    stalled: wp.array[wp.int32],
    barrier_cfg: wp.array[wp.uint64],
    claimed: wp.array[wp.int32],
    nstate: wp.array[K.NeighbourState],
):
    # One launch per step on CUDA: dim = scenes x blocks (block0 0, block_step 1). On the
    # CPU one launch per host thread b: dim = scenes (block0 b, block_step blocks). The
    # overflow counters have a row per scene and CPU thread (CUDA: one, real atomics).
    t, thread = wp.tid()
    g = t * block_step + block0
    s = g // blocks
    b = g % blocks
    lane = b * wp.block_dim() + thread
    lanes = blocks * wp.block_dim()
    overflow_row = s * overflow_rows + b % overflow_rows
    p = params[s]
    phase = int(0)
    phase += sense[s]  # no block of the scene can flip it before this one arrives
    for k in range(substeps):
        alpha = alphas[k]  # the host's values, as the launch path passes them
        first_substep = int(0)
        if k == 0:
            first_substep = 1
        last_substep = int(0)
        if k == substeps - 1:
            last_substep = 1
        phase = scene_substep(
            s, p, lane, lanes, blocks, phase, alpha, first_substep, last_substep, dt, inv_dt,
            semi_implicit, weight, max_neighbours, max_bonds, overflow_row, atomic_lanes, chunk,
            x, xm, v, accel, x_local, x_built, kind, mass, rest_density, k_pressure, k_adhesion,
            viscosity, rho, volume, pressure, static_rho, scene, params, pose_from_p, pose_from_q,
            pose_to_p, pose_to_q,
            stale, unsorted, fast, nfast, near_fast, fast_bits, sort_now, keys, counts, first,
            order, scan_part, nbr, nnbr, list_bonds, bonds_prev, nb_prev, bonds_next, nb_next,
            overflow, tool_f, flags, tool_start, tool_slots, force_out, torque_out, bad,
            tool_partial, tool_arrived, arrived, sense, stalled, barrier_cfg, claimed, nstate)
    if thread == 0 and stalled[s] != 0:
        bad[s] = 1  # a barrier gave up: this step's results are void (the solver says why)
