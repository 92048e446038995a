# ruff: noqa: UP018  (Warp needs int(0)/float(0.0) to declare loop-mutable locals)
"""Warp kernels of one SPH substep for many scenes at once (Tse et al. 2015, section 3).

Pipeline per substep (paper section 3.2): place tool particles from the pose, bin particles
into each scene's uniform grid (stable radix sort of cell keys), density and pressure
(eqns 6-7), forces with adhesion hysteresis (eqns 4, 5, 11-13), integration, tool force.
Every neighbour sum is gathered by the particle that owns it in the grid's sorted order,
so results are bit-for-bit reproducible and independent of the other scenes in the batch.
"""

from __future__ import annotations

import warp as wp

# forward only: no adjoints (halves the CPU compile, ~17 s on the 2-core box). fast_math is
# NVRTC's --use_fast_math (approximate division and sqrt, denormals flushed; no finite-math
# assumption, so the NaN checks stay); Warp's CPU build ignores it, so the CPU keeps its
# bits. H100: paper 1.02-1.03x, 1m 1.01x.
wp.set_module_options({"enable_backward": False, "fast_math": True})

KIND_EMPTY = wp.constant(0)
KIND_FILLING = wp.constant(1)
KIND_WALL = wp.constant(2)
KIND_TOOL = wp.constant(3)

FLAG_BONDED = wp.constant(1)
FLAG_TOUCHING_WALL = wp.constant(2)

# A bond count (nb0/nb1) holds the bonds in the list in its low bits and BOND_PARTIAL when
# the list lacks bonds its partners may still hold: it was full (bonds dropped) or reset
# by a kind change. Only then must a partner look the pair up in this list too.
BOND_PARTIAL = wp.constant(0x10000)
BOND_COUNT_MASK = wp.constant(0xFFFF)

# A neighbour-list entry is a scene-local slot (low 30 bits) and LIST_BONDED: the pair's
# bond was recorded in i's bond list the last time i's forces walked this list. While that
# holds (list_bonds[i] == 1), the force pass reads the bond from the entry instead of
# searching i's bond list, which was about a quarter of a CPU step: same bonds, same bits.
LIST_BONDED = wp.constant(0x40000000)
LIST_SLOT_MASK = wp.constant(0x3FFFFFFF)

# A scene rebuilds all its lists (new epoch) once more than 1/FAST_SHARE of its slots are
# fast: each fast particle walks the grid and makes the particles within r_search of it
# visit it, so beyond a few per cent that costs more than one rebuild (on the CPU, 1/16
# was 0.84x and 1/64 0.77x as fast). A few ballistic splashes and the tool stay below it.
FAST_SHARE = wp.constant(32)


@wp.struct
class SceneParams:
    h: float  # smoothing radius, m
    h2: float
    r_search: float  # max(h, B): neighbours visited
    r2_search: float
    r2_list: float  # (r_search + skin)^2: neighbour lists hold pairs within this, m^2
    half_skin2: float  # (skin / 2)^2: a list stays valid while no particle moved further, m^2
    # A small scene's fast particle walks the epoch grid once a substep, in its density
    # pass, to r_search + skin/2 (the forces pass takes the list it records): the grid holds
    # each particle at its epoch position (x_built), which a non-fast one is within skin/2 of.
    r_fast_s: float  # r_search + skin/2, m
    r2_fast_s: float
    adh_a: float  # A, m
    adh_b: float  # B, m
    inv_q: float  # 1/(B-A)
    epsilon: float
    zeta: float
    default_exponents: int  # 1: (zeta, epsilon) == (2, 3), evaluated without pow()
    c_poly6: float  # eqn 8 constant
    c_spiky: float  # eqn 9 constant
    c_visc: float  # eqn 10 constant
    c_adh: float  # eqn 12 constant
    gravity: wp.vec3
    origin: wp.vec3  # grid corner, m
    inv_cell: float  # 1/cell size
    nx: int
    ny: int
    nz: int
    cell_offset: int  # first global cell id of this scene
    slot_offset: int  # first global slot of this scene
    slot_end: int  # one past its last slot
    bit_offset: int  # first word of this scene's fast-particle bits (a bit per slot)
    bit_words: int
    # 1: the grid holds the epoch positions and is sorted only at rebuilds; fast particles
    # are found through the fast bits (a scan of bit_words per walker: small scenes). 0:
    # the grid is sorted at current positions whenever the scene has fast particles, and
    # they and the particles near them walk it (large scenes).
    epoch_grid: int
    contain: int  # 1: clamp FILLING into [lo, hi]
    lo: wp.vec3
    hi: wp.vec3
    # the scene's TOOL particles as scene-local slots [tool_lo, tool_hi) when they are one
    # run (a scene's slots are grouped by kind), else tool_lo == tool_hi
    tool_lo: int
    tool_hi: int


@wp.struct
class PackedRow:
    # One row per slot, then one per scene (tool force, torque, blow-up flag, overflows).
    a: wp.vec3
    b: wp.vec3
    kind: wp.int32
    tag: wp.int32
    flags: wp.int32


@wp.struct
class NeighbourState:
    # What the force pass reads of a neighbour, in one place: a neighbour costs one or two
    # cache lines (CPU) or memory sectors (GPU) instead of seven scattered loads.
    x: wp.vec3
    volume: float  # m / rho
    v: wp.vec3
    pressure: float
    viscosity: float
    k_adhesion: float
    kind: wp.int32


@wp.func
def cell_index_1d(q: float, n: int) -> int:
    # Clamping keeps far-out (or NaN) particles in edge cells: still correct, as
    # clamping never separates two particles that are within one cell of each other.
    f = wp.floor(q)
    hi = float(n - 1)
    if f > hi:
        f = hi
    if not (f >= 0.0):
        f = 0.0
    return int(f)


@wp.func
def cell_coords(p: SceneParams, x: wp.vec3) -> wp.vec3i:
    q = (x - p.origin) * p.inv_cell
    return wp.vec3i(cell_index_1d(q[0], p.nx), cell_index_1d(q[1], p.ny), cell_index_1d(q[2], p.nz))


@wp.func
def tool_pose_at(
    s: int,
    pose_from_p: wp.array[wp.vec3],
    pose_from_q: wp.array[wp.quat],
    pose_to_p: wp.array[wp.vec3],
    pose_to_q: wp.array[wp.quat],
    alpha: float,
) -> wp.transform:
    # Pose interpolated over the substeps of one step() (shortest-arc quaternion blend).
    p = wp.lerp(pose_from_p[s], pose_to_p[s], alpha)
    q0 = pose_from_q[s]
    q1 = pose_to_q[s]
    if wp.dot(q0, q1) < 0.0:
        q1 = -q1
    return wp.transform(p, wp.normalize(wp.lerp(q0, q1, alpha)))


@wp.func
def clamped_cell(q: float, origin: float, inv_cell: float, n: int) -> int:
    return cell_index_1d((q - origin) * inv_cell, n)


@wp.func
def slab_gap(q: float, k: int, n: int, origin: float, cell: float) -> float:
    # Distance from coordinate q to cell slab k; edge slabs extend to infinity because
    # particles beyond the grid are clamped into them.
    lo = origin + float(k) * cell
    hi = lo + cell
    g = float(0.0)
    if k > 0 and q < lo:
        g = lo - q
    if k < n - 1 and q > hi:
        g = q - hi
    return g


@wp.func
def row_cells(p: SceneParams, xi: wp.vec3, y: int, z: int, r2: float) -> wp.vec2i:
    # Global cell ids [c0, c1) of row (y, z) that a ball of radius sqrt(r2) around xi can
    # reach: contiguous, as keys run x-fastest; (0, 0) when the row is out of reach.
    cell = 1.0 / p.inv_cell
    gy = slab_gap(xi[1], y, p.ny, p.origin[1], cell)
    gz = slab_gap(xi[2], z, p.nz, p.origin[2], cell)
    rest = r2 - gy * gy - gz * gz
    if rest < 0.0:
        return wp.vec2i(0, 0)
    ext = wp.sqrt(rest)
    x0 = clamped_cell(xi[0] - ext, p.origin[0], p.inv_cell, p.nx)
    x1 = clamped_cell(xi[0] + ext, p.origin[0], p.inv_cell, p.nx)
    row = p.cell_offset + p.nx * (y + p.ny * z)
    return wp.vec2i(row + x0, row + x1 + 1)


@wp.func
def row_range(
    p: SceneParams, xi: wp.vec3, y: int, z: int, r2: float, first: wp.array[wp.int32]
) -> wp.vec2i:
    # Sorted positions of the particles in the cells of row (y, z) that the ball reaches.
    cells = row_cells(p, xi, y, z, r2)
    if cells[1] == 0:
        return wp.vec2i(0, 0)
    return wp.vec2i(first[cells[0]], first[cells[1]])


@wp.func
def walk_bounds(p: SceneParams, xi: wp.vec3, r: float) -> wp.vec4i:
    # (y0, y1, z0, z1) of the rows within reach r of xi
    return wp.vec4i(
        clamped_cell(xi[1] - r, p.origin[1], p.inv_cell, p.ny),
        clamped_cell(xi[1] + r, p.origin[1], p.inv_cell, p.ny),
        clamped_cell(xi[2] - r, p.origin[2], p.inv_cell, p.nz),
        clamped_cell(xi[2] + r, p.origin[2], p.inv_cell, p.nz),
    )


@wp.func
def walk_rows(wb: wp.vec4i) -> int:
    # Number of (y, z) rows of a walk; row r is y = y0 + r % ny, z = z0 + r // ny, so rows
    # taken in increasing r follow the serial walk's order (z outer, y inner).
    return (wb[1] - wb[0] + 1) * (wb[3] - wb[2] + 1)


@wp.func
def mark_cells_near(p: SceneParams, xi: wp.vec3, near_fast: wp.array[wp.int32], lane: int,
                    lanes: int):
    # A fast particle marks every cell its search ball reaches: a particle there may have
    # it within r_search without having it in its list, so it visits the scene's fast bits
    # this substep (in a large scene: walks the grid). The ball's rows are shared by
    # `lanes` threads (lane: this one's share, every lanes-th row): on the GPU one thread's
    # ~25 rows of serial arithmetic were the tail of the keys kernel (the tool's
    # particles are always fast). The same cells in any split.
    wb = walk_bounds(p, xi, p.r_search)
    ny = wb[1] - wb[0] + 1
    for r in range(lane, walk_rows(wb), lanes):
        cells = row_cells(p, xi, wb[0] + r % ny, wb[2] + r // ny, p.r2_search)
        for c in range(cells[0], cells[1]):
            near_fast[c] = 1  # idempotent store: the same in any order


@wp.func
def tool_place(i: int, s: int, x_local: wp.array[wp.vec3], pose_from_p: wp.array[wp.vec3],
               pose_from_q: wp.array[wp.quat], pose_to_p: wp.array[wp.vec3],
               pose_to_q: wp.array[wp.quat], alpha: float) -> wp.vec3:
    # Where TOOL particle i of scene s is this substep: its body-frame point at the pose
    pose = tool_pose_at(s, pose_from_p, pose_from_q, pose_to_p, pose_to_q, alpha)
    return wp.transform_point(pose, x_local[i])


@wp.func
def moves_fast(p: SceneParams, i: int, xi: wp.vec3, x_built: wp.array[wp.vec3],
               fast: wp.array[wp.int32]) -> int:
    # 1: slot i at xi is fast this substep (it was, or it moved more than half the skin
    # since its scene's lists were built)
    d = xi - x_built[i]
    if fast[i] == 1 or wp.dot(d, d) > p.half_skin2:
        return 1
    return 0


@wp.func
def slot_keys(
    i: int,
    x: wp.array[wp.vec3],
    v: wp.array[wp.vec3],
    x_local: wp.array[wp.vec3],
    x_built: wp.array[wp.vec3],
    kind: wp.array[wp.int32],
    scene: wp.array[wp.int32],
    params: wp.array[SceneParams],
    pose_from_p: wp.array[wp.vec3],
    pose_from_q: wp.array[wp.quat],
    pose_to_p: wp.array[wp.vec3],
    pose_to_q: wp.array[wp.quat],
    alpha: float,
    inv_dt: float,
    max_neighbours: int,
    nnbr: wp.array[wp.int32],
    stale: wp.array[wp.int32],
    fast: wp.array[wp.int32],
    fast_out: wp.array[wp.int32],
    nfast: wp.array[wp.int32],
    near_fast: wp.array[wp.int32],
    fast_bits: wp.array[wp.uint32],
    sort_now: wp.array[wp.int32],
    mark_lanes: int,
    mass: wp.array[float],
    xm: wp.array[wp.vec4],
    records_xm: int,
):
    # First of a substep, per slot (next_keys, scene blocks): place TOOL particles
    # from the pose; flag the particle FAST once it has moved more than half the skin since its
    # scene's lists were built, and keep it fast until the next epoch (a skipped list entry's bond
    # bit is then never read again). A fast particle sets its bit in the scene's fast bits (how the
    # others find it: the grid holds epoch positions) and marks the cells its search ball reaches (a
    # particle there may have it within r_search without having it in its list); a scene whose list
    # overflowed is flagged stale. A scene that will rebuild (stale, or too many fast) asks for the
    # grid sort (sort_now). Integer atomics and idempotent stores give the same result in any thread
    # order: deterministic. fast: the flags as the substep before left them; fast_out: this
    # substep's (the same array, or the other of two when the forces pass runs the keys of
    # the next substep while other blocks still read the flags: forces_tiled's then_keys).
    ki = kind[i]
    if ki == KIND_EMPTY:
        fast_out[i] = 0
        return
    s = scene[i]
    p = params[s]
    xi = x[i]
    if ki == KIND_TOOL:
        # rigid tool: its particle velocity is the finite difference of placements (eqn 4)
        xn = tool_place(i, s, x_local, pose_from_p, pose_from_q, pose_to_p, pose_to_q, alpha)
        v[i] = (xn - xi) * inv_dt
        xi = xn
        x[i] = xn
    if records_xm == 1:  # the one-thread density pass's (x, m) record (position_mass)
        xm[i] = wp.vec4(xi[0], xi[1], xi[2], mass[i])
    fast_now = moves_fast(p, i, xi, x_built, fast)
    fast_out[i] = fast_now
    if fast_now == 1:
        if p.epoch_grid == 1:
            local = i - p.slot_offset
            wp.atomic_or(fast_bits, p.bit_offset + local // 32,
                         wp.uint32(1) << wp.uint32(local % 32))
        else:
            sort_now[0] = 1  # its walkers need the grid at current positions
        if (wp.atomic_add(nfast, s, 1) + 1) * FAST_SHARE > p.slot_end - p.slot_offset:
            sort_now[0] = 1
        if mark_lanes == 1:  # else grid_keys' lanes mark its cells
            mark_cells_near(p, xi, near_fast, 0, 1)
    if nnbr[i] > max_neighbours:
        stale[s] = 1
    if stale[s] == 1:
        sort_now[0] = 1


@wp.kernel
def grid_keys(
    x: wp.array[wp.vec3],
    v: wp.array[wp.vec3],
    x_local: wp.array[wp.vec3],
    kind: wp.array[wp.int32],
    scene: wp.array[wp.int32],
    params: wp.array[SceneParams],
    pose_from_p: wp.array[wp.vec3],
    pose_from_q: wp.array[wp.quat],
    pose_to_p: wp.array[wp.vec3],
    pose_to_q: wp.array[wp.quat],
    alpha: float,
    inv_dt: float,
    max_neighbours: int,
    nnbr: wp.array[wp.int32],
    x_built: wp.array[wp.vec3],
    fast: wp.array[wp.int32],
    fast_out: wp.array[wp.int32],
    stale: wp.array[wp.int32],
    nfast: wp.array[wp.int32],
    near_fast: wp.array[wp.int32],
    fast_bits: wp.array[wp.uint32],
    sort_now: wp.array[wp.int32],
    mark_lanes: int,
    mass: wp.array[float],
    xm: wp.array[wp.vec4],
    records_xm: int,
):
    # dim (slots, mark_lanes): lane 0 runs the slot's keys; with more lanes, all of them
    # then mark a fast particle's cells together (lane 0 skips that part)
    i, lane = wp.tid()
    next_keys(i, lane, mark_lanes, x[i], x, v, x_local, x_built, kind, scene, params,
              pose_from_p, pose_from_q, pose_to_p, pose_to_q, alpha, inv_dt, max_neighbours,
              nnbr, fast, fast_out, stale, nfast, near_fast, fast_bits, sort_now, mass, xm,
              records_xm)


@wp.func
def mark_if_fast(
    i: int,
    lane: int,
    lanes: int,
    x_now: wp.vec3,
    x_local: wp.array[wp.vec3],
    x_built: wp.array[wp.vec3],
    kind: wp.array[wp.int32],
    scene: wp.array[wp.int32],
    params: wp.array[SceneParams],
    pose_from_p: wp.array[wp.vec3],
    pose_from_q: wp.array[wp.quat],
    pose_to_p: wp.array[wp.vec3],
    pose_to_q: wp.array[wp.quat],
    alpha: float,
    fast: wp.array[wp.int32],
    near_fast: wp.array[wp.int32],
):
    # slot_keys' fast test for slot i, taken again by each lane: x_now, its position this
    # substep (a TOOL particle's is placed from the pose: lane 0 may be writing x[i]),
    # fast[i] as before or after lane 0 sets it (it sets 1 only when the test holds):
    # every lane decides as lane 0 does
    ki = kind[i]
    if ki == KIND_EMPTY:
        return
    s = scene[i]
    p = params[s]
    xi = x_now
    if ki == KIND_TOOL:
        xi = tool_place(i, s, x_local, pose_from_p, pose_from_q, pose_to_p, pose_to_q, alpha)
    if moves_fast(p, i, xi, x_built, fast) == 1:
        mark_cells_near(p, xi, near_fast, lane, lanes)


@wp.func
def scene_rebuilds(p: SceneParams, s: int, stale: wp.array[wp.int32],
                   nfast: wp.array[wp.int32]) -> int:
    # New epoch for the whole scene: flagged stale, or too many fast particles.
    if stale[s] == 1 or nfast[s] * FAST_SHARE > p.slot_end - p.slot_offset:
        return 1
    return 0


@wp.func
def near_fast_cell(p: SceneParams, xi: wp.vec3, near_fast: wp.array[wp.int32]) -> int:
    # 1: a fast particle's search ball reaches this particle's cell (marked by grid_keys)
    c = cell_coords(p, xi)
    return near_fast[p.cell_offset + c[0] + p.nx * (c[1] + p.ny * c[2])]


@wp.func
def visit_mode(p: SceneParams, i: int, xi: wp.vec3, rebuilding: int, fast: wp.array[wp.int32],
               near_fast: wp.array[wp.int32]) -> wp.vec3i:
    # Outside a rebuild: (walks the grid, near a fast particle, visits the fast bits).
    # Small scenes (epoch grid): a fast particle walks, then visits the fast bits; one near
    # a fast particle takes its list without the fast entries, then the fast bits. Large
    # scenes: both walk the current grid.
    if rebuilding == 1:
        return wp.vec3i(0, 0, 0)
    fast_i = fast[i]
    near = int(0)
    if fast_i == 0:
        near = near_fast_cell(p, xi, near_fast)
    if p.epoch_grid == 1:
        return wp.vec3i(fast_i, near, wp.max(fast_i, near))
    return wp.vec3i(wp.max(fast_i, near), 0, 0)


@wp.func
def other_fast_bits(p: SceneParams, ki: int, w: int, bits: wp.uint32) -> wp.uint32:
    # Fast-bits word w as a forces pass visits it: a TOOL particle's without the scene's
    # tool particles, which exert no force on each other (pair_interacts) and are fast
    # whenever the tool moves: each of them sat through all of its tool's state loads.
    if ki != KIND_TOOL or p.tool_hi <= p.tool_lo:
        return bits
    lo = wp.clamp(p.tool_lo - 32 * w, 0, 32)
    hi = wp.clamp(p.tool_hi - 32 * w, 0, 32)
    if hi <= lo:
        return bits
    run = wp.uint32(0xFFFFFFFF)
    if hi - lo < 32:
        run = ((wp.uint32(1) << wp.uint32(hi - lo)) - wp.uint32(1)) << wp.uint32(lo)
    return bits & ~run


@wp.func
def fast_slot(p: SceneParams, w: int, low: wp.uint32) -> int:
    # The slot of the lowest set bit `low` of fast-bits word w
    return p.slot_offset + w * 32 + wp.bit_count(low - wp.uint32(1))


@wp.func
def slot_sort_key(
    i: int,
    x: wp.array[wp.vec3],
    x_built: wp.array[wp.vec3],
    kind: wp.array[wp.int32],
    scene: wp.array[wp.int32],
    params: wp.array[SceneParams],
    stale: wp.array[wp.int32],
    nfast: wp.array[wp.int32],
) -> int:
    # The global cell of slot i in a grid sort (-1: EMPTY, not binned)
    if kind[i] == KIND_EMPTY:
        return -1
    s = scene[i]
    p = params[s]
    xi = x_built[i]
    if p.epoch_grid == 0 or scene_rebuilds(p, s, stale, nfast) == 1:
        xi = x[i]
    c = cell_coords(p, xi)
    return p.cell_offset + c[0] + p.nx * (c[1] + p.ny * c[2])


@wp.kernel
def sort_keys(
    x: wp.array[wp.vec3],
    x_built: wp.array[wp.vec3],
    kind: wp.array[wp.int32],
    scene: wp.array[wp.int32],
    params: wp.array[SceneParams],
    stale: wp.array[wp.int32],
    nfast: wp.array[wp.int32],
    sentinel: int,
    keys: wp.array[wp.int32],
    vals: wp.array[wp.int32],
    counts: wp.array[wp.int32],
):
    # Cell keys of a grid sort, which runs only when some scene rebuilds or a large scene
    # has fast particles: a rebuilding or large scene is binned at its current positions,
    # the other small scenes at their epoch positions, so their grid stays what it was
    # whenever the sort runs (their walks visit the same particles in the same order
    # whether they run alone or batched). EMPTY: sentinel, sorts last.
    i = wp.tid()
    vals[i] = i
    key = slot_sort_key(i, x, x_built, kind, scene, params, stale, nfast)
    if key < 0:
        keys[i] = sentinel
        return
    keys[i] = key
    wp.atomic_add(counts, key, 1)


@wp.func
def walk_density(
    xi: wp.vec3,
    p: SceneParams,
    xm: wp.array[wp.vec4],
    order: wp.array[wp.int32],
    first: wp.array[wp.int32],
) -> float:
    # Eqn 6 over a large scene's walker's walk of the current grid (reach h, self
    # included); a small scene's fast particle walks the epoch grid and records its
    # neighbours on the way (rebuild_neighbours' walk).
    r = p.h
    r2 = p.h2
    wb = walk_bounds(p, xi, r)
    acc = float(0.0)
    for z in range(wb[2], wb[3] + 1):
        for y in range(wb[0], wb[1] + 1):
            rng = row_range(p, xi, y, z, r2, first)
            for q in range(rng[0], rng[1]):
                xj, mj = position_mass(xm, order[q])
                d = xi - xj
                r2j = wp.dot(d, d)
                if r2j < p.h2:
                    w = p.h2 - r2j
                    acc += mj * w * w * w
    return acc


@wp.func
def walker_count(count: int, max_neighbours: int) -> int:
    # nnbr of a fast particle's walk list: -1 when it overflowed (the forces pass walks
    # the grid; not an epoch list's overflow, which makes the scene rebuild)
    if count > max_neighbours:
        return -1
    return count


@wp.func
def takes_list(p: SceneParams, walks: int, count: int, max_neighbours: int) -> bool:
    # The forces pass visits slot i's list: its epoch list, or a small scene's fast
    # particle's walk list (recorded by this substep's density pass), if complete
    return (walks == 0 or p.epoch_grid == 1) and count >= 0 and count <= max_neighbours


@wp.func
def next_fast(p: SceneParams, w: int, bits: wp.uint32):
    # (the slot of fast-bits word w's lowest set bit, or -1 when none; the word without it)
    j = int(-1)
    rest = bits
    if bits != wp.uint32(0):
        low = bits & (wp.uint32(0) - bits)
        j = fast_slot(p, w, low)
        rest = bits ^ low
    return j, rest


@wp.func
def fast_bits_density(xi: wp.vec3, p: SceneParams, x: wp.array[wp.vec3],
                      mass: wp.array[float], fast_bits: wp.array[wp.uint32], w0: int,
                      w_step: int, start: float) -> float:
    # Eqn 6 terms of the scene's fast particles in slot order (words w0, w0 + w_step, ...):
    # self included when this particle is fast. Four of a word's particles at a time, their
    # loads in flight together (a word of the tool's 32 particles one at a time was a chain
    # of 32 dependent loads: reduce_tool's reason); added in slot order: the same bits.
    acc = start
    for w in range(w0, p.bit_words, w_step):
        bits = fast_bits[p.bit_offset + w]
        while bits != wp.uint32(0):
            j0, bits = next_fast(p, w, bits)
            j1, bits = next_fast(p, w, bits)
            j2, bits = next_fast(p, w, bits)
            j3, bits = next_fast(p, w, bits)
            c0 = list_poly6(p, xi, x, mass, j0)
            c1 = list_poly6(p, xi, x, mass, wp.max(j1, j0))  # j0 stands in for none
            c2 = list_poly6(p, xi, x, mass, wp.max(j2, j0))
            c3 = list_poly6(p, xi, x, mass, wp.max(j3, j0))
            acc += c0
            if j1 >= 0:
                acc += c1
            if j2 >= 0:
                acc += c2
            if j3 >= 0:
                acc += c3
    return acc


@wp.func
def rebuild_neighbours(
    i: int,
    xi: wp.vec3,
    p: SceneParams,
    xm: wp.array[wp.vec4],
    order: wp.array[wp.int32],
    first: wp.array[wp.int32],
    max_neighbours: int,
    nbr: wp.array[wp.int32],
    kind: wp.array[wp.int32],
    is_wall: int,
    r_reach: float,
    r2_reach: float,
    fast: wp.array[wp.int32],
    skip_fast: int,
):
    # Walks the grid: records every other particle within r_reach in walk order
    # (scene-local slots, so a relayout copies lists bit for bit) and sums eqn 6 on the way
    # (self included). An epoch's walk (reach: the list radius): a WALL particle records no
    # WALL neighbours: walls never move, so their share of its density is summed here once
    # per epoch (static_sum) and its list holds only what moves. A small scene's fast
    # particle's walk of the epoch grid (skip_fast 1, reach r_search + skin/2: the forces
    # pass's): the fast ones skipped (they come from the fast bits, self among them); the
    # forces pass takes what it records instead of walking again (it is not read after:
    # fast until the next epoch). Returns (density sum, entries, static_sum), unnormalised.
    wb = walk_bounds(p, xi, r_reach)
    base = i * max_neighbours
    count = int(0)
    acc = float(0.0)
    static_sum = float(0.0)
    # A row's candidates two at a time, their loads in flight together: a candidate's
    # position waits on its slot, so one at a time a walk was a chain of two dependent
    # loads a candidate, the longest thread of a substep where one thread walks (scene
    # blocks: batch32 1.02-1.03x, H200). Visited in walk order: the same bits. (The tiled
    # pass's rows stay one at a time: pairs there cost 16 registers and measured nothing.)
    for z in range(wb[2], wb[3] + 1):
        for y in range(wb[0], wb[1] + 1):
            rng = row_range(p, xi, y, z, r2_reach, first)
            for q in range(rng[0], rng[1], 2):
                j0 = order[q]
                j1 = order[wp.min(q + 1, rng[1] - 1)]  # j0 again past the row's end
                x0, m0 = position_mass(xm, j0)
                x1, m1 = position_mass(xm, j1)
                acc, count, static_sum = walk_candidate(
                    i, j0, xi, x0, m0, p, nbr, base, max_neighbours, kind, is_wall,
                    r2_reach, fast, skip_fast, acc, count, static_sum)
                if q + 1 < rng[1]:
                    acc, count, static_sum = walk_candidate(
                        i, j1, xi, x1, m1, p, nbr, base, max_neighbours, kind, is_wall,
                        r2_reach, fast, skip_fast, acc, count, static_sum)
    return acc, count, static_sum


@wp.func
def walk_candidate(
    i: int,
    j: int,
    xi: wp.vec3,
    xj: wp.vec3,
    mj: float,
    p: SceneParams,
    nbr: wp.array[wp.int32],
    base: int,
    max_neighbours: int,
    kind: wp.array[wp.int32],
    is_wall: int,
    r2_reach: float,
    fast: wp.array[wp.int32],
    skip_fast: int,
    acc: float,
    count: int,
    static_sum: float,
):
    # A walk's step for one candidate j (position and mass loaded): its eqn 6 term, and
    # its list entry when within reach
    if skip_fast == 1 and fast[j] != 0:
        return acc, count, static_sum
    d = xi - xj
    r2 = wp.dot(d, d)
    static_pair = is_wall == 1 and kind[j] == KIND_WALL
    if r2 < p.h2:
        w = p.h2 - r2
        c = mj * w * w * w
        acc += c
        if static_pair:
            static_sum += c
    if r2 < r2_reach and j != i and not static_pair:
        if count < max_neighbours:
            nbr[base + count] = j - p.slot_offset
        count += 1
    return acc, count, static_sum


@wp.func_native("""
#if defined(__CUDA_ARCH__)
return 0;
#else
return 1;
#endif
""")
def on_host() -> int:
    """1 in the CPU build of a kernel, 0 in the GPU's (a constant each compiler folds)."""
    ...


@wp.func
def list_poly6(p: SceneParams, xi: wp.vec3, x: wp.array[wp.vec3], mass: wp.array[float],
               j: int) -> float:
    # One list entry's eqn 6 term (unnormalised), branch-free: about a quarter of a list's
    # entries lie past h, a coin toss per entry for a branch. Shared by the serial and the
    # tiled pass, so their sums stay the same bits.
    return poly6_term(p, xi, x[j], mass[j])


@wp.func
def position_mass(xm: wp.array[wp.vec4], j: int):
    # A neighbour's position and mass from its (x, m) record (slot_keys writes it every
    # substep of a layout without the tiled pass): one memory sector, where x and mass from
    # their own arrays were two or three (a vec3 of 12 bytes straddles sectors); 1m's
    # density pass was bound by these gathers in L2 (Nsight Compute: 86 % of its sectors
    # excessive)
    q = xm[j]
    return wp.vec3(q[0], q[1], q[2]), q[3]


@wp.func
def poly6_term(p: SceneParams, xi: wp.vec3, xj: wp.vec3, mj: float) -> float:
    # list_poly6's arithmetic on a neighbour's loaded position and mass (the serial list
    # loop loads them an entry ahead): one expression for every list sum, the same bits
    d = xi - xj
    w = wp.max(p.h2 - wp.dot(d, d), 0.0)
    return mj * w * w * w


@wp.func
def list_density(
    i: int,
    xi: wp.vec3,
    p: SceneParams,
    xm: wp.array[wp.vec4],
    max_neighbours: int,
    nbr: wp.array[wp.int32],
    count: int,
    start: float,
    fast: wp.array[wp.int32],
    skip_fast: int,
) -> float:
    # Eqn 6 over a valid epoch list: start (self, or a wall's static sum), then the list
    # in its recorded order; near a fast particle without the fast entries (those come
    # from the fast bits, wherever they are now).
    # On the CPU software pipelined: the next entry's position and mass and the entry
    # after it are loaded while this term is summed; a GPU thread loads each in turn (as
    # particle_forces' list loop). Same terms in the same order.
    ahead = on_host()
    acc = start
    base = i * max_neighbours
    last = p.slot_end - p.slot_offset - 1  # past the count an entry may be anything
    top = max_neighbours - 1
    e = nbr[base]
    e_next = e
    xj = wp.vec3(0.0)
    mj = float(0.0)
    if ahead == 1:
        e_next = nbr[base + wp.min(1, top)]
        j0 = p.slot_offset + wp.min(e & LIST_SLOT_MASK, last)
        xj, mj = position_mass(xm, j0)
    for k in range(count):
        j = p.slot_offset + (e & LIST_SLOT_MASK)
        e_after = e
        xj_next = xj
        mj_next = mj
        if ahead == 1:
            e_after = nbr[base + wp.min(k + 2, top)]
            j_next = p.slot_offset + wp.min(e_next & LIST_SLOT_MASK, last)
            xj_next, mj_next = position_mass(xm, j_next)
        else:
            xj, mj = position_mass(xm, j)
            e_next = nbr[base + wp.min(k + 1, top)]
        if skip_fast == 0:  # fast[j] read only near a fast particle
            acc += poly6_term(p, xi, xj, mj)
        elif fast[j] == 0:
            acc += poly6_term(p, xi, xj, mj)
        e = e_next
        e_next = e_after
        xj = xj_next
        mj = mj_next
    return acc


@wp.func
def list_start(i: int, p: SceneParams, kind: wp.array[wp.int32], mass: wp.array[float],
               static_rho: wp.array[float]) -> float:
    # What a list sum starts from: a wall's epoch sum over walls (self included), else self.
    if kind[i] == KIND_WALL:
        return static_rho[i]
    return mass[i] * p.h2 * p.h2 * p.h2


@wp.func
def store_density(
    i: int, r: float, mass: wp.array[float], rest_density: wp.array[float],
    k_pressure: wp.array[float], rho: wp.array[float], volume: wp.array[float],
    pressure: wp.array[float], x: wp.array[wp.vec3], v: wp.array[wp.vec3],
    kind: wp.array[wp.int32], viscosity: wp.array[float], k_adhesion: wp.array[float],
    nstate: wp.array[NeighbourState],
):
    rho[i] = r
    vol = mass[i] / r  # m/rho of eqns 4, 5, 11, once per particle instead of per pair
    pr = wp.max(k_pressure[i] * (r - rest_density[i]), 0.0)
    volume[i] = vol
    pressure[i] = pr
    ns = NeighbourState()
    ns.x = x[i]
    ns.volume = vol
    ns.v = v[i]
    ns.pressure = pr
    ns.viscosity = viscosity[i]
    ns.k_adhesion = k_adhesion[i]
    ns.kind = kind[i]
    nstate[i] = ns


@wp.func
def particle_density(
    i: int,
    x: wp.array[wp.vec3],
    xm: wp.array[wp.vec4],
    kind: wp.array[wp.int32],
    mass: wp.array[float],
    rest_density: wp.array[float],
    k_pressure: wp.array[float],
    scene: wp.array[wp.int32],
    params: wp.array[SceneParams],
    order: wp.array[wp.int32],
    first: wp.array[wp.int32],
    stale: wp.array[wp.int32],
    fast: wp.array[wp.int32],
    nfast: wp.array[wp.int32],
    near_fast: wp.array[wp.int32],
    fast_bits: wp.array[wp.uint32],
    max_neighbours: int,
    nbr: wp.array[wp.int32],
    nnbr: wp.array[wp.int32],
    x_built: wp.array[wp.vec3],
    static_rho: wp.array[float],
    rho: wp.array[float],
    volume: wp.array[float],
    pressure: wp.array[float],
    v: wp.array[wp.vec3],
    viscosity: wp.array[float],
    k_adhesion: wp.array[float],
    nstate: wp.array[NeighbourState],
):
    # Eqn 6 (poly6, all kinds, self included) and eqn 7 clamped to be repulsive only.
    # Verlet lists with a skin, valid for several substeps: a scene starting an epoch walks
    # the freshly sorted grid and records them; later the others sum over their lists, and
    # fast particles walk the grid (visit_mode). A non-fast pair within h is in both lists
    # (each moved under skin/2 since the epoch), and a fast particle within h of i marked
    # i's cell, so i adds it from the fast bits: every pair r < h is summed once.
    if kind[i] == KIND_EMPTY:
        return
    s = scene[i]
    p = params[s]
    xi = x[i]
    acc = float(0.0)
    if scene_rebuilds(p, s, stale, nfast) == 1:
        is_wall = int(0)
        if kind[i] == KIND_WALL:
            is_wall = 1
        acc, count, static_sum = rebuild_neighbours(
            i, xi, p, xm, order, first, max_neighbours, nbr, kind, is_wall,
            wp.sqrt(p.r2_list), p.r2_list, fast, 0)
        static_rho[i] = static_sum
        nnbr[i] = count  # > max_neighbours: overflowed, forces walk the grid
        x_built[i] = xi  # a fast particle stays fast until the next epoch
        fast[i] = 0  # a new epoch: moved nowhere since
    else:
        mode = visit_mode(p, i, xi, 0, fast, near_fast)
        if mode[0] == 1:
            if p.epoch_grid == 1:
                acc, count, _ = rebuild_neighbours(i, xi, p, xm, order, first,
                                                   max_neighbours, nbr, kind, 0, p.r_fast_s,
                                                   p.r2_fast_s, fast, 1)
                nnbr[i] = walker_count(count, max_neighbours)
            else:
                acc = walk_density(xi, p, xm, order, first)
        else:
            acc = list_density(i, xi, p, xm, max_neighbours, nbr, nnbr[i],
                               list_start(i, p, kind, mass, static_rho), fast, mode[1])
        if mode[2] == 1:
            acc = fast_bits_density(xi, p, x, mass, fast_bits, 0, 1, acc)
    store_density(i, acc * p.c_poly6, mass, rest_density, k_pressure, rho, volume, pressure,
                  x, v, kind, viscosity, k_adhesion, nstate)


@wp.kernel
def density_pressure(
    thread: int,
    threads: int,
    x: wp.array[wp.vec3],
    xm: wp.array[wp.vec4],
    kind: wp.array[wp.int32],
    mass: wp.array[float],
    rest_density: wp.array[float],
    k_pressure: wp.array[float],
    scene: wp.array[wp.int32],
    params: wp.array[SceneParams],
    order: wp.array[wp.int32],
    first: wp.array[wp.int32],
    stale: wp.array[wp.int32],
    fast: wp.array[wp.int32],
    nfast: wp.array[wp.int32],
    near_fast: wp.array[wp.int32],
    fast_bits: wp.array[wp.uint32],
    max_neighbours: int,
    nbr: wp.array[wp.int32],
    nnbr: wp.array[wp.int32],
    x_built: wp.array[wp.vec3],
    static_rho: wp.array[float],
    rho: wp.array[float],
    volume: wp.array[float],
    pressure: wp.array[float],
    v: wp.array[wp.vec3],
    viscosity: wp.array[float],
    k_adhesion: wp.array[float],
    nstate: wp.array[NeighbourState],
):
    # CPU: `threads` launches share the sorted slots, interleaved (thread, thread + threads,
    # ...), each on its own host thread; CUDA: one launch (0, 1).
    particle_density(order[thread + threads * wp.tid()], x, xm, kind, mass, rest_density,
        k_pressure, scene, params, order, first, stale, fast, nfast, near_fast, fast_bits,
        max_neighbours, nbr, nnbr, x_built, static_rho, rho, volume, pressure, v, viscosity,
        k_adhesion, nstate)



@wp.func
def bond_list_has(
    ids: wp.array[wp.int32], n: wp.array[wp.int32], i: int, max_bonds: int, other: int
):
    base = i * max_bonds
    found = int(0)
    for b in range(n[i] & BOND_COUNT_MASK):
        if ids[base + b] == other:
            found = 1
            break
    return found


@wp.func
def adhesion_shape(u: float, zeta: float, epsilon: float, default_exponents: int) -> float:
    # u^zeta - u^epsilon of eqn 12; the default exponents (2, 3) by multiplication, as two
    # pow() calls per bonded pair were a large share of the CPU force pass.
    if default_exponents == 1:
        u2 = u * u
        return u2 - u2 * u
    return wp.pow(u, zeta) - wp.pow(u, epsilon)


@wp.func
def pair_interacts(ki: int, kj: int, r2: float, p: SceneParams) -> int:
    # Pairs that exert force on each other: within the search radius, not the same point,
    # not two rigid tool particles.
    if r2 < p.r2_search and r2 > 0.0 and not (ki == KIND_TOOL and kj == KIND_TOOL):
        return 1
    return 0


@wp.func
def pair_bonded(
    i: int,
    j: int,
    ki: int,
    kj: int,
    r: float,
    local_i: int,
    p: SceneParams,
    max_bonds: int,
    bonds_prev: wp.array[wp.int32],
    nbonds_prev: wp.array[wp.int32],
    known: int,
) -> int:
    # Adhesion hysteresis (Fig. 2): on below A, kept while r <= B, off beyond B.
    # No adhesion between tool and wall. known: whether i's bond list holds j, from the
    # list entry (0 or 1), or -1: search the bond list.
    # Branch-light: where a list entry lies against A and B is a coin toss per entry;
    # the bond list searches below are rare (grid walks, partial lists).
    near = wp.where(r <= p.adh_b and not (ki == KIND_TOOL and kj == KIND_WALL), 1, 0)
    below = wp.where(r < p.adh_a, 1, 0)
    held = known
    if known < 0 and near == 1 and below == 0:
        held = bond_list_has(bonds_prev, nbonds_prev, i, max_bonds, j - p.slot_offset)
    # Both ends must hold the bond (wall ends keep no list): the pair agrees. Two
    # complete lists agree by themselves (both ends decide from the same distance and
    # the same previous bonds), so j's list is searched only when partial.
    if near == 1 and below == 0 and held == 1 and kj != KIND_WALL:
        if nbonds_prev[j] >= BOND_PARTIAL:
            held = bond_list_has(bonds_prev, nbonds_prev, j, max_bonds, local_i)
    on = near * wp.max(below, wp.where(held == 1, 1, 0))
    return on


@wp.func
def pair_terms(
    nj: NeighbourState,
    i: int,
    j: int,
    ki: int,
    xi: wp.vec3,
    vi: wp.vec3,
    pi: float,
    mui: float,
    kai: float,
    local_i: int,
    p: SceneParams,
    max_bonds: int,
    bonds_prev: wp.array[wp.int32],
    nbonds_prev: wp.array[wp.int32],
    known: int,
):
    # Force density on i from j, whose state nj is (eqns 4, 5, 11-13); returns (force,
    # touches wall, bonded). known: as pair_bonded.
    f = wp.vec3(0.0)
    touch = int(0)
    on = int(0)
    kj = nj.kind
    d = xi - nj.x
    r2 = wp.dot(d, d)
    if pair_interacts(ki, kj, r2, p) == 1:
        r = wp.sqrt(r2)
        e = d * (1.0 / r)  # unit vector from j to i
        vol_j = nj.volume
        # branch-free (hr = 0 past h): whether an entry lies within h is a coin toss
        hr = wp.max(p.h - r, 0.0)
        # eqn 5, repulsive along e
        f += (0.5 * (pi + nj.pressure) * vol_j * p.c_spiky * hr * hr) * e
        # eqn 4
        f += (0.5 * (mui + nj.viscosity) * vol_j * p.c_visc * hr) * (nj.v - vi)
        if kj == KIND_WALL and hr > 0.0:
            touch = 1
        on = pair_bonded(i, j, ki, kj, r, local_i, p, max_bonds, bonds_prev, nbonds_prev,
                         known)
        if on == 1 and r >= p.adh_a:
            u = (r - p.adh_a) * p.inv_q
            mag = p.c_adh * adhesion_shape(u, p.zeta, p.epsilon, p.default_exponents)
            # eqns 11-12: attractive, towards j
            f -= (0.5 * (kai + nj.k_adhesion) * vol_j * mag) * e
    return f, touch, on


@wp.func
def entry_bond(e: int, cached: bool) -> int:
    # The bond state a list entry remembers, or -1 when i's entries are not current.
    if cached:
        if (e & LIST_BONDED) != 0:
            return 1
        return 0
    return -1


@wp.func
def update_entry(nbr: wp.array[wp.int32], at: int, e: int, recorded: bool):
    # Remember in the entry whether this visit recorded the pair's bond (written on change).
    n = e & LIST_SLOT_MASK
    if recorded:
        n = n | LIST_BONDED
    if n != e:
        nbr[at] = n


@wp.func
def record_bond(
    j: int, on: int, p: SceneParams, base: int, max_bonds: int, nb: int, dropped: int,
    bonds_next: wp.array[wp.int32],
):
    # Appends an active bond to i's list in visit order; returns (nb, dropped).
    if on == 1:
        if nb < max_bonds:
            bonds_next[base + nb] = j - p.slot_offset
            nb += 1
        else:
            dropped += 1
    return nb, dropped


@wp.func
def store_forces(
    i: int, ki: int, s: int, p: SceneParams, a: wp.vec3, touching: int, nb: int, dropped: int,
    mass: wp.array[float], nbonds_next: wp.array[wp.int32],
    overflow: wp.array[wp.int32], overflow_row: int, accel: wp.array[wp.vec3],
    tool_force: wp.array[wp.vec3], flags: wp.array[wp.int32],
):
    # a: particle_accel's, which the tiled pass's then_keys integrates with (the same
    # value, not a second evaluation that the compiler may contract otherwise)
    nbonds_next[i] = nb
    if dropped > 0:
        nbonds_next[i] = nb | BOND_PARTIAL
        # overflow has one row per scene and CPU thread (Warp's CPU atomics are plain
        # read-modify-writes): threads never add to the same counter
        wp.atomic_add(overflow, overflow_row, dropped)
    fl = int(0)
    if nb > 0:
        fl = fl | FLAG_BONDED
    if touching != 0:
        fl = fl | FLAG_TOUCHING_WALL
    flags[i] = fl
    accel[i] = a
    if ki == KIND_TOOL:
        tool_force[i] = mass[i] * a


@wp.func
def particle_accel(ki: int, p: SceneParams, f: wp.vec3, rho_i: float) -> wp.vec3:
    # eqns 4, 5, 11 are force densities: a = F / rho, particle force = m a; gravity moves
    # the material (a TOOL particle's is its share of the tool force)
    a = f / rho_i
    if ki == KIND_TOOL:
        return a
    return a + p.gravity


@wp.func
def particle_forces(
    i: int,
    x: wp.array[wp.vec3],
    v: wp.array[wp.vec3],
    kind: wp.array[wp.int32],
    mass: wp.array[float],
    k_adhesion: wp.array[float],
    viscosity: wp.array[float],
    rho: wp.array[float],
    volume: wp.array[float],
    pressure: wp.array[float],
    scene: wp.array[wp.int32],
    params: wp.array[SceneParams],
    order: wp.array[wp.int32],
    first: wp.array[wp.int32],
    stale: wp.array[wp.int32],
    fast: wp.array[wp.int32],
    nfast: wp.array[wp.int32],
    near_fast: wp.array[wp.int32],
    fast_bits: wp.array[wp.uint32],
    max_neighbours: int,
    nbr: wp.array[wp.int32],
    nnbr: wp.array[wp.int32],
    list_bonds: wp.array[wp.int32],
    max_bonds: int,
    bonds_prev: wp.array[wp.int32],
    nbonds_prev: wp.array[wp.int32],
    bonds_next: wp.array[wp.int32],
    nbonds_next: wp.array[wp.int32],
    overflow: wp.array[wp.int32],
    overflow_row: int,
    accel: wp.array[wp.vec3],
    tool_force: wp.array[wp.vec3],
    flags: wp.array[wp.int32],
    nstate: wp.array[NeighbourState],
):
    # Visits neighbours as the density pass does: a rebuilding scene its new lists (the grid
    # where a list overflowed); a fast particle the non-fast ones in the epoch grid and the
    # fast ones from the fast bits; the others their lists, near a fast particle without
    # the fast entries and with the fast bits. Bonds are recorded in visit order.
    ki = kind[i]
    if ki != KIND_FILLING and ki != KIND_TOOL:
        return
    s = scene[i]
    p = params[s]
    xi = x[i]
    vi = v[i]
    pi = pressure[i]
    mui = viscosity[i]
    kai = k_adhesion[i]
    local_i = i - p.slot_offset
    f = wp.vec3(0.0)
    touching = int(0)
    nb = int(0)
    dropped = int(0)
    base = i * max_bonds
    count = nnbr[i]
    rebuilding = scene_rebuilds(p, s, stale, nfast)
    mode = visit_mode(p, i, xi, rebuilding, fast, near_fast)
    near = mode[1]
    use_list = takes_list(p, mode[0], count, max_neighbours)
    # a walk list's entries remember no bonds
    cached = list_bonds[i] == 1 and use_list and rebuilding == 0 and mode[0] == 0
    if use_list:
        nbase = i * max_neighbours
        # on the CPU software pipelined: the next entry's neighbour state and the entry
        # after it are loaded while this pair's terms are computed (1.03-1.12x there); a
        # GPU thread, with fewer registers to hold them, loads each entry's state in turn
        # (scene blocks at batch32 1.03x faster so, H200). Same pairs in the same order.
        ahead = on_host()
        last = p.slot_end - p.slot_offset - 1  # past the count an entry may be anything
        top = max_neighbours - 1
        e = nbr[nbase]
        e_next = e
        ns = NeighbourState()
        if ahead == 1:
            e_next = nbr[nbase + wp.min(1, top)]
            ns = nstate[p.slot_offset + wp.min(e & LIST_SLOT_MASK, last)]
        for k in range(count):
            j = p.slot_offset + (e & LIST_SLOT_MASK)
            e_after = e
            ns_next = ns
            if ahead == 1:
                e_after = nbr[nbase + wp.min(k + 2, top)]
                ns_next = nstate[p.slot_offset + wp.min(e_next & LIST_SLOT_MASK, last)]
            else:
                ns = nstate[j]
                e_next = nbr[nbase + wp.min(k + 1, top)]
            if near == 0 or fast[j] == 0:
                df, touch, on = pair_terms(
                    ns, i, j, ki, xi, vi, pi, mui, kai, local_i, p, max_bonds, bonds_prev,
                    nbonds_prev, entry_bond(e, cached))
                f += df
                touching = touching | touch
                update_entry(nbr, nbase + k, e, on == 1 and nb < max_bonds)
                nb, dropped = record_bond(j, on, p, base, max_bonds, nb, dropped, bonds_next)
            e = e_next
            e_next = e_after
            ns = ns_next
        list_bonds[i] = 1
    else:
        list_bonds[i] = 0
        # grid walk: a small scene's fast particle (epoch grid, reach r_search + skin/2,
        # fast ones skipped), a large scene's walker, or a list that overflowed in a
        # rebuilding scene (current grid)
        skip = mode[0] * p.epoch_grid
        r_walk = p.r_search
        r2_walk = p.r2_search
        if skip == 1:
            r_walk = p.r_fast_s
            r2_walk = p.r2_fast_s
        wb = walk_bounds(p, xi, r_walk)
        for z in range(wb[2], wb[3] + 1):
            for y in range(wb[0], wb[1] + 1):
                rng = row_range(p, xi, y, z, r2_walk, first)
                for q in range(rng[0], rng[1]):
                    j = order[q]
                    if j != i and (skip == 0 or fast[j] == 0):
                        df, touch, on = pair_terms(
                            nstate[j], i, j, ki, xi, vi, pi, mui, kai, local_i, p, max_bonds,
                            bonds_prev, nbonds_prev, -1)
                        f += df
                        touching = touching | touch
                        nb, dropped = record_bond(j, on, p, base, max_bonds, nb, dropped,
                                                  bonds_next)
    if mode[2] == 1:
        # the fast particles in slot order (self among them when fast: no force)
        for w in range(p.bit_words):
            bits = other_fast_bits(p, ki, w, fast_bits[p.bit_offset + w])
            while bits != wp.uint32(0):
                low = bits & (wp.uint32(0) - bits)
                bits = bits ^ low
                j = fast_slot(p, w, low)
                df, touch, on = pair_terms(
                    nstate[j], i, j, ki, xi, vi, pi, mui, kai, local_i, p, max_bonds, bonds_prev,
                    nbonds_prev, -1)
                f += df
                touching = touching | touch
                nb, dropped = record_bond(j, on, p, base, max_bonds, nb, dropped, bonds_next)
    store_forces(i, ki, s, p, particle_accel(ki, p, f, rho[i]), touching, nb, dropped, mass,
                 nbonds_next, overflow, overflow_row, accel, tool_force, flags)


@wp.kernel
def forces(
    thread: int,
    threads: int,
    overflow_rows: int,
    x: wp.array[wp.vec3],
    v: wp.array[wp.vec3],
    kind: wp.array[wp.int32],
    mass: wp.array[float],
    k_adhesion: wp.array[float],
    viscosity: wp.array[float],
    rho: wp.array[float],
    volume: wp.array[float],
    pressure: wp.array[float],
    scene: wp.array[wp.int32],
    params: wp.array[SceneParams],
    order: wp.array[wp.int32],
    first: wp.array[wp.int32],
    stale: wp.array[wp.int32],
    fast: wp.array[wp.int32],
    nfast: wp.array[wp.int32],
    near_fast: wp.array[wp.int32],
    fast_bits: wp.array[wp.uint32],
    max_neighbours: int,
    nbr: wp.array[wp.int32],
    nnbr: wp.array[wp.int32],
    list_bonds: wp.array[wp.int32],
    max_bonds: int,
    bonds_prev: wp.array[wp.int32],
    nbonds_prev: wp.array[wp.int32],
    bonds_next: wp.array[wp.int32],
    nbonds_next: wp.array[wp.int32],
    overflow: wp.array[wp.int32],
    accel: wp.array[wp.vec3],
    tool_force: wp.array[wp.vec3],
    flags: wp.array[wp.int32],
    nstate: wp.array[NeighbourState],
):
    i = order[thread + threads * wp.tid()]
    particle_forces(i, x, v, kind, mass, k_adhesion, viscosity, rho, volume, pressure, scene,
        params, order, first, stale, fast, nfast, near_fast, fast_bits, max_neighbours, nbr,
        nnbr, list_bonds, max_bonds, bonds_prev, nbonds_prev, bonds_next, nbonds_next, overflow,
        scene[i] * overflow_rows + thread, accel, tool_force, flags, nstate)



# CUDA: lanes per particle in the tiled passes (one warp). A small scene has only a few
# thousand particles, too few threads to hide memory latency with one thread each. The
# kernels take the lane count as an argument: 1 on CPU (Warp's CPU tiles are one lane
# wide), where a tiled pass is the serial pass in the same order, bit for bit.
TILE_LANES = 32
TILE_LANES_MAX = 32  # lane_place: a bit a lane in a 32-bit word
# grid_keys on CUDA: threads sharing a fast particle's cell marks, in layouts of up to
# MARK_LANES_MAX_SLOTS slots (H100: keys 12.0 -> 8.4 us at paper, 2 940 slots, and batch8,
# 23 520, 1.03x a step; at batch32's 94 080 slots on the launch path 17.3 -> 21.3 us, the
# extra threads cost more than the tail they cut)
MARK_LANES = 8
MARK_LANES_MAX_SLOTS = 32768
# the most threads a scene's tool force is summed over (finish_scene): partial sums a
# scene in tool_partial
TOOL_LANES_MAX = wp.constant(8)


@wp.func
def walk_row(p: SceneParams, xi: wp.vec3, wb: wp.vec4i, r: int, n_rows: int, r2: float,
             first: wp.array[wp.int32]) -> wp.vec2i:
    # Sorted-position range of walk row r (empty past the last row: lanes of a last round).
    if r >= n_rows:
        return wp.vec2i(0, 0)
    ny = wb[1] - wb[0] + 1
    return row_range(p, xi, wb[0] + r % ny, wb[2] + r // ny, r2, first)


@wp.func
def lane_place(on: int, lane: int) -> wp.vec2i:
    # (how many lanes below this one are on, how many are on) in a round: one tile_sum of
    # a bit a lane (a warp's shuffles; distinct bits, no carries) instead of a scan
    # through shared memory and a second reduction (H200, tile_floor_probe.py: a round
    # 0.2 us against 0.6). Lanes <= 32.
    mask = wp.tile_sum(wp.tile(wp.uint32(on) << wp.uint32(lane)))[0]
    below = mask & ((wp.uint32(1) << wp.uint32(lane)) - wp.uint32(1))
    return wp.vec2i(wp.bit_count(below), wp.bit_count(mask))


@wp.kernel
def density_pressure_tiled(
    lanes: int,
    x: wp.array[wp.vec3],
    xm: wp.array[wp.vec4],  # the serial pass's inputs; the lanes here read x and mass
    kind: wp.array[wp.int32],
    mass: wp.array[float],
    rest_density: wp.array[float],
    k_pressure: wp.array[float],
    scene: wp.array[wp.int32],
    params: wp.array[SceneParams],
    order: wp.array[wp.int32],
    first: wp.array[wp.int32],
    stale: wp.array[wp.int32],
    fast: wp.array[wp.int32],
    nfast: wp.array[wp.int32],
    near_fast: wp.array[wp.int32],
    fast_bits: wp.array[wp.uint32],
    max_neighbours: int,
    nbr: wp.array[wp.int32],
    nnbr: wp.array[wp.int32],
    x_built: wp.array[wp.vec3],
    static_rho: wp.array[float],
    rho: wp.array[float],
    volume: wp.array[float],
    pressure: wp.array[float],
    v: wp.array[wp.vec3],
    viscosity: wp.array[float],
    k_adhesion: wp.array[float],
    nstate: wp.array[NeighbourState],
    # the end of the substep before, whose forces pass ran its particles' integration and
    # this substep's keys (forces_tiled's then_keys): a row of blocks a scene before the
    # slots sums its tool force (finish_prev 1; the step's first substep has none to
    # finish), and all threads clear the scratch set it used, which the forces pass below
    # fills for the next substep, and the cell counts the sort took (finish_then_keys'
    # part, without its integration and keys)
    finish_rows: int,
    finish_prev: int,
    n_threads: int,
    counts: wp.array[wp.int32],
    near_fast_done: wp.array[wp.int32],
    fast_bits_done: wp.array[wp.uint32],
    sort_now_done: wp.array[wp.int32],
    stale_done: wp.array[wp.int32],
    nfast_done: wp.array[wp.int32],
    tool_start: wp.array[wp.int32],
    tool_slots: wp.array[wp.int32],
    x_local: wp.array[wp.vec3],
    tool_force: wp.array[wp.vec3],
    pose_from_p: wp.array[wp.vec3],
    pose_from_q: wp.array[wp.quat],
    pose_to_p: wp.array[wp.vec3],
    pose_to_q: wp.array[wp.quat],
    alpha_done: float,
    weight: float,
    first_substep: int,
    force_out: wp.array[wp.vec3],
    torque_out: wp.array[wp.vec3],
    bad: wp.array[wp.int32],
    tool_partial: wp.array[wp.vec3],
    tool_arrived: wp.array[wp.int32],
):
    # density_pressure with a block of lanes per particle: lanes share the list entries, or
    # the rows of a grid walk; tile_sum (a fixed shuffle tree, no atomics) reduces. An epoch
    # records the list in the serial walk order: each lane counts its row's entries, an
    # inclusive scan over the lanes gives where its row starts, a second pass writes them.
    # Every branch depends on the particle only, so all lanes of a block take it together.
    t, lane = wp.tid()
    clear_substep_scratch(t * lanes + lane, n_threads, counts, near_fast_done,
                          fast_bits_done, sort_now_done)
    if t < finish_rows:
        if finish_prev == 1 and lane < tool_sum_lanes(lanes):
            finish_scene(t, lane, tool_sum_lanes(lanes), tool_start, tool_slots, x_local,
                         tool_force, pose_from_p, pose_from_q, pose_to_p, pose_to_q,
                         alpha_done, weight, first_substep, 0, force_out, torque_out, bad,
                         tool_partial, tool_arrived, stale_done, nfast_done, 1)
        return
    i = t - finish_rows  # slot order: consecutive blocks read consecutive slots' own arrays
    # the slot's own loads together, before any branch, so they are in flight at once
    ki = kind[i]
    s = scene[i]
    xi = x[i]
    count_i = nnbr[i]
    e_next = nbr[i * max_neighbours + wp.min(lane, max_neighbours - 1)]
    if ki == KIND_EMPTY:
        return
    p = params[s]
    acc = float(0.0)
    rebuild = scene_rebuilds(p, s, stale, nfast)
    mode = visit_mode(p, i, xi, rebuild, fast, near_fast)
    skip = mode[0] * p.epoch_grid  # a small scene's fast particle (rebuild_neighbours' walk)
    if rebuild == 1 or mode[0] == 1:
        # an epoch's walk of the fresh grid, or a walker's (a small scene's records its
        # walk list, as rebuild_neighbours; the fast bits below)
        listing = rebuild == 1 or skip == 1
        r2_walk = p.h2
        r_walk = p.h
        if skip == 1:
            r2_walk = p.r2_fast_s
            r_walk = p.r_fast_s
        if rebuild == 1:
            r2_walk = p.r2_list
            r_walk = wp.sqrt(p.r2_list)
        wb = walk_bounds(p, xi, r_walk)
        n_rows = walk_rows(wb)
        base = i * max_neighbours
        is_wall = int(0)  # an epoch leaves WALL neighbours out of a wall's list (serial pass)
        if rebuild == 1 and kind[i] == KIND_WALL:
            is_wall = 1
        static_sum = float(0.0)
        count = int(0)  # list entries of the rows before this round, all lanes agree
        for r0 in range(0, n_rows, lanes):
            rng = walk_row(p, xi, wb, r0 + lane, n_rows, r2_walk, first)
            mine = int(0)
            for q in range(rng[0], rng[1]):
                j = order[q]
                if skip == 0 or fast[j] == 0:
                    d = xi - x[j]
                    r2 = wp.dot(d, d)
                    static_pair = is_wall == 1 and kind[j] == KIND_WALL
                    if r2 < p.h2:  # self included, in walk order as the serial pass
                        w = p.h2 - r2
                        c = mass[j] * w * w * w
                        acc += c
                        if static_pair:
                            static_sum += c
                    if listing and r2 < r2_walk and j != i and not static_pair:
                        mine += 1
            if listing:
                at = count + wp.untile(wp.tile_scan_inclusive(wp.tile(mine))) - mine
                if mine > 0:
                    for q in range(rng[0], rng[1]):
                        j = order[q]
                        if j != i and not (is_wall == 1 and kind[j] == KIND_WALL) and (
                                skip == 0 or fast[j] == 0):
                            d = xi - x[j]
                            if wp.dot(d, d) < r2_walk:
                                if at < max_neighbours:
                                    nbr[base + at] = j - p.slot_offset
                                at += 1
                count += wp.tile_sum(wp.tile(mine))[0]
        if rebuild == 1:
            static_total = wp.tile_sum(wp.tile(static_sum))
            if lane == 0:
                nnbr[i] = count  # > max_neighbours: overflowed, forces walk the grid
                x_built[i] = xi  # a fast particle stays fast until the next epoch
                static_rho[i] = static_total[0]
                fast[i] = 0  # a new epoch: moved nowhere since
        elif skip == 1 and lane == 0:
            nnbr[i] = walker_count(count, max_neighbours)
    else:
        near = mode[1]
        base = i * max_neighbours
        if lane == 0:
            acc = list_start(i, p, kind, mass, static_rho)  # as list_density
        k = lane
        while k < count_i:
            j = p.slot_offset + (e_next & LIST_SLOT_MASK)
            k = k + lanes
            e_next = nbr[base + wp.min(k, max_neighbours - 1)]  # the next round's entry
            if near == 0 or fast[j] == 0:
                acc += list_poly6(p, xi, x, mass, j)
    if mode[2] == 1:
        acc = fast_bits_density(xi, p, x, mass, fast_bits, lane, lanes, acc)
    total = wp.tile_sum(wp.tile(acc))
    if lane == 0:
        store_density(i, total[0] * p.c_poly6, mass, rest_density, k_pressure, rho, volume,
                      pressure, x, v, kind, viscosity, k_adhesion, nstate)


# capped: the then_keys tail took ptxas to 135 registers a thread (15 one-warp blocks an SM
# against 16); at 128 it spills nothing (cubin_resources.py)
@wp.kernel(cuda_max_registers=128)
def forces_tiled(
    lanes: int,
    x: wp.array[wp.vec3],
    v: wp.array[wp.vec3],
    kind: wp.array[wp.int32],
    mass: wp.array[float],
    k_adhesion: wp.array[float],
    viscosity: wp.array[float],
    rho: wp.array[float],
    volume: wp.array[float],
    pressure: wp.array[float],
    scene: wp.array[wp.int32],
    params: wp.array[SceneParams],
    order: wp.array[wp.int32],
    first: wp.array[wp.int32],
    stale: wp.array[wp.int32],
    fast: wp.array[wp.int32],
    nfast: wp.array[wp.int32],
    near_fast: wp.array[wp.int32],
    fast_bits: wp.array[wp.uint32],
    max_neighbours: int,
    nbr: wp.array[wp.int32],
    nnbr: wp.array[wp.int32],
    list_bonds: wp.array[wp.int32],
    max_bonds: int,
    bonds_prev: wp.array[wp.int32],
    nbonds_prev: wp.array[wp.int32],
    bonds_next: wp.array[wp.int32],
    nbonds_next: wp.array[wp.int32],
    overflow: wp.array[wp.int32],
    accel: wp.array[wp.vec3],
    tool_force: wp.array[wp.vec3],
    flags: wp.array[wp.int32],
    nstate: wp.array[NeighbourState],
    # then_keys 1: this block then integrates its particle and runs its keys of the next
    # substep (finish_then_keys' work, a launch a substep fewer), with what follows
    then_keys: int,
    dt: float,
    semi_implicit: int,
    bad: wp.array[wp.int32],
    x_local: wp.array[wp.vec3],
    pose_from_p: wp.array[wp.vec3],
    pose_from_q: wp.array[wp.quat],
    pose_to_p: wp.array[wp.vec3],
    pose_to_q: wp.array[wp.quat],
    alpha_next: float,
    inv_dt: float,
    x_built: wp.array[wp.vec3],
    fast_next: wp.array[wp.int32],
    stale_next: wp.array[wp.int32],
    nfast_next: wp.array[wp.int32],
    near_fast_next: wp.array[wp.int32],
    fast_bits_next: wp.array[wp.uint32],
    sort_now_next: wp.array[wp.int32],
    xm: wp.array[wp.vec4],
):
    # forces with a block of lanes per particle: lanes take list entries in rounds, or the
    # rows of a grid walk; a round's active bonds are placed in visit order by an inclusive
    # scan (a walk re-checks only the bond rule of its row in a second pass), so bond lists
    # match the serial pass; force by tile_sum.
    t, lane = wp.tid()
    i = t  # slot order: consecutive blocks read consecutive slots' own arrays
    # the slot's own loads together, before any branch, so they are in flight at once
    ki = kind[i]
    s = scene[i]
    xi = x[i]
    count = nnbr[i]
    vi = v[i]
    pi = pressure[i]
    mui = viscosity[i]
    kai = k_adhesion[i]
    listed = list_bonds[i]
    e_next = nbr[i * max_neighbours + wp.min(lane, max_neighbours - 1)]
    if ki != KIND_FILLING and ki != KIND_TOOL:
        if then_keys == 1 and lane == 0:
            # a wall's or an empty slot's keys of the next substep (slot_keys' outcome for
            # them without its loads: 11 200 wall blocks of batch8 running all of it cost
            # its forces pass 43 -> 61 us, H200): not fast (walls never move, and a new
            # wall's scene rebuilds, which clears the flag, before any forces pass), and a
            # wall's overflowed list makes its scene rebuild
            fast_next[i] = 0
            if ki == KIND_WALL and count > max_neighbours:
                stale_next[s] = 1
                sort_now_next[0] = 1
        return
    p = params[s]
    rebuilding = scene_rebuilds(p, s, stale, nfast)
    mode = visit_mode(p, i, xi, rebuilding, fast, near_fast)
    near = mode[1]
    skip = mode[0] * p.epoch_grid  # a small scene's fast particle skips the fast ones
    use_list = takes_list(p, mode[0], count, max_neighbours)
    local_i = i - p.slot_offset
    f = wp.vec3(0.0)
    touching = int(0)
    nb = int(0)  # bonds found so far, all lanes agree
    base = i * max_bonds
    cached = listed == 1 and use_list and rebuilding == 0 and mode[0] == 0
    if use_list:
        nbase = i * max_neighbours
        for r0 in range(0, count, lanes):
            k = r0 + lane
            on = int(0)
            j = int(0)
            e = int(0)
            e_now = e_next
            e_next = nbr[nbase + wp.min(k + lanes, max_neighbours - 1)]  # the next round's
            if k < count:
                e = e_now
                j = p.slot_offset + (e & LIST_SLOT_MASK)
            if k < count and (near == 0 or fast[j] == 0):
                df, touch, on_k = pair_terms(
                    nstate[j], i, j, ki, xi, vi, pi, mui, kai, local_i, p, max_bonds, bonds_prev,
                    nbonds_prev, entry_bond(e, cached))
                f += df
                touching = touching | touch
                on = on_k
            place = lane_place(on, lane)
            at = nb + place[0]
            if k < count and (near == 0 or fast[j] == 0):
                update_entry(nbr, nbase + k, e, on == 1 and at < max_bonds)
            if on == 1 and at < max_bonds:
                bonds_next[base + at] = j - p.slot_offset
            nb += place[1]
        if lane == 0:
            list_bonds[i] = 1
    else:
        if lane == 0:
            list_bonds[i] = 0
        # grid walk, as the serial pass: a small scene's fast particle (epoch grid, fast
        # ones skipped), a large scene's walker, or a list that overflowed in a rebuilding
        # scene (current grid)
        r_walk = p.r_search
        r2_walk = p.r2_search
        if skip == 1:
            r_walk = p.r_fast_s
            r2_walk = p.r2_fast_s
        wb = walk_bounds(p, xi, r_walk)
        n_rows = walk_rows(wb)
        for r0 in range(0, n_rows, lanes):
            rng = walk_row(p, xi, wb, r0 + lane, n_rows, r2_walk, first)
            mine = int(0)
            # bit k: the row's k-th candidate bonded, so that the pass writing the bonds in
            # visit order runs no second bond search for the first 64 candidates of a row
            # (more only under strong compression: those are re-checked)
            seen = wp.uint64(0)
            for q in range(rng[0], rng[1]):
                j = order[q]
                if j != i and (skip == 0 or fast[j] == 0):
                    df, touch, on = pair_terms(
                        nstate[j], i, j, ki, xi, vi, pi, mui, kai, local_i, p, max_bonds,
                        bonds_prev, nbonds_prev, -1)
                    f += df
                    touching = touching | touch
                    mine += on
                    if on == 1 and q - rng[0] < 64:
                        seen = seen | (wp.uint64(1) << wp.uint64(q - rng[0]))
            at = nb + wp.untile(wp.tile_scan_inclusive(wp.tile(mine))) - mine
            if mine > 0:
                for q in range(rng[0], rng[1]):
                    j = order[q]
                    bonded = int(0)
                    if q - rng[0] < 64:
                        if ((seen >> wp.uint64(q - rng[0])) & wp.uint64(1)) != wp.uint64(0):
                            bonded = 1
                    elif j != i and (skip == 0 or fast[j] == 0):
                        kj = kind[j]
                        d = xi - nstate[j].x  # x[j] itself may be moving (then_keys)
                        r2 = wp.dot(d, d)
                        if pair_interacts(ki, kj, r2, p) == 1:
                            bonded = pair_bonded(i, j, ki, kj, wp.sqrt(r2), local_i, p,
                                                 max_bonds, bonds_prev, nbonds_prev, -1)
                    if bonded == 1:
                        if at < max_bonds:
                            bonds_next[base + at] = j - p.slot_offset
                        at += 1
            nb += wp.tile_sum(wp.tile(mine))[0]
    if mode[2] == 1:
        # the fast particles in slot order, a word of bits per lane and round; a lane
        # remembers (held) which of its word's particles bonded, then writes them in scan order
        for w0 in range(0, p.bit_words, lanes):
            w = w0 + lane
            word = wp.uint32(0)
            if w < p.bit_words:
                word = other_fast_bits(p, ki, w, fast_bits[p.bit_offset + w])
            bits = word
            held = wp.uint32(0)
            mine = int(0)
            while bits != wp.uint32(0):
                # two of the word's particles at a time, their states in flight together
                # (as fast_bits_density), their terms in slot order: the same bits
                j0, bits = next_fast(p, w, bits)
                j1, bits = next_fast(p, w, bits)
                n0 = nstate[j0]
                n1 = nstate[wp.max(j1, j0)]  # j0 stands in for none
                df, touch, on = pair_terms(n0, i, j0, ki, xi, vi, pi, mui, kai, local_i, p,
                                              max_bonds, bonds_prev, nbonds_prev, -1)
                f += df
                touching = touching | touch
                mine += on
                if on == 1:
                    held = held | (wp.uint32(1) << wp.uint32(j0 - p.slot_offset - w * 32))
                if j1 >= 0:
                    df, touch, on = pair_terms(n1, i, j1, ki, xi, vi, pi, mui, kai, local_i,
                                                  p, max_bonds, bonds_prev, nbonds_prev, -1)
                    f += df
                    touching = touching | touch
                    mine += on
                    if on == 1:
                        held = held | (wp.uint32(1) << wp.uint32(j1 - p.slot_offset - w * 32))
            at = nb + wp.untile(wp.tile_scan_inclusive(wp.tile(mine))) - mine
            while held != wp.uint32(0):
                low = held & (wp.uint32(0) - held)
                held = held ^ low
                if at < max_bonds:
                    bonds_next[base + at] = fast_slot(p, w, low) - p.slot_offset
                at += 1
            nb += wp.tile_sum(wp.tile(mine))[0]
    f_total = wp.tile_sum(wp.tile(f, preserve_type=True))[0]
    touch_total = wp.tile_sum(wp.tile(touching))[0]
    a_i = particle_accel(ki, p, f_total, rho[i])  # every lane: then_keys integrates it
    if lane == 0:
        dropped = int(0)
        if nb > max_bonds:
            dropped = nb - max_bonds
            nb = max_bonds
        store_forces(i, ki, s, p, a_i, touch_total, nb, dropped, mass, nbonds_next,
                     overflow, s, accel, tool_force, flags)
    if then_keys == 1:
        # every lane integrates from the same inputs as lane 0 stores (a FILLING particle's
        # position is what its cell marks need); only this block reads or writes slot i's
        # x, v and fast flags here: the others read their neighbours' state from nstate
        # and the flags of this substep (fast, not fast_next)
        x_now = xi
        if ki == KIND_FILLING:
            vn = wp.vec3(0.0)
            pe = params[s]  # loaded again: p's fields kept live to here cost 10-25 registers
            x_now, vn = integrated_motion(pe, xi, vi, a_i, dt, semi_implicit)
            if lane == 0:
                store_motion(i, s, x_now, vn, x, v, bad)
        next_keys(i, lane, lanes, x_now, x, v, x_local, x_built, kind, scene, params,
                  pose_from_p, pose_from_q, pose_to_p, pose_to_q, alpha_next, inv_dt,
                  max_neighbours, nnbr, fast, fast_next, stale_next, nfast_next,
                  near_fast_next, fast_bits_next, sort_now_next, mass, xm, 0)


@wp.func
def next_keys(
    i: int,
    lane: int,
    lanes: int,
    x_now: wp.vec3,
    x: wp.array[wp.vec3],
    v: wp.array[wp.vec3],
    x_local: wp.array[wp.vec3],
    x_built: wp.array[wp.vec3],
    kind: wp.array[wp.int32],
    scene: wp.array[wp.int32],
    params: wp.array[SceneParams],
    pose_from_p: wp.array[wp.vec3],
    pose_from_q: wp.array[wp.quat],
    pose_to_p: wp.array[wp.vec3],
    pose_to_q: wp.array[wp.quat],
    alpha: float,
    inv_dt: float,
    max_neighbours: int,
    nnbr: wp.array[wp.int32],
    fast: wp.array[wp.int32],
    fast_out: wp.array[wp.int32],
    stale: wp.array[wp.int32],
    nfast: wp.array[wp.int32],
    near_fast: wp.array[wp.int32],
    fast_bits: wp.array[wp.uint32],
    sort_now: wp.array[wp.int32],
    mass: wp.array[float],
    xm: wp.array[wp.vec4],
    records_xm: int,
):
    # Slot i's keys of a substep by `lanes` threads (grid_keys, finish_then_keys,
    # forces_tiled's then_keys): lane 0 the slot's keys, every lane its share of the cell
    # marks if it is fast. x_now: its position this substep (a FILLING particle's as
    # integrated; a TOOL particle's is placed from the pose by each lane).
    if lane == 0:
        slot_keys(i, x, v, x_local, x_built, kind, scene, params, pose_from_p, pose_from_q,
                  pose_to_p, pose_to_q, alpha, inv_dt, max_neighbours, nnbr, stale, fast,
                  fast_out, nfast, near_fast, fast_bits, sort_now, lanes, mass, xm,
                  records_xm)
    if lanes > 1:
        mark_if_fast(i, lane, lanes, x_now, x_local, x_built, kind, scene, params,
                     pose_from_p, pose_from_q, pose_to_p, pose_to_q, alpha, fast, near_fast)



@wp.func
def finite3(a: wp.vec3):
    s = a[0] + a[1] + a[2]
    return not (wp.isnan(s) or wp.isinf(s))


@wp.func_native("""
#if defined(__CUDA_ARCH__)
return __fmaf_rn(a, b, c);
#else
return fmaf(a, b, c);
#endif
""")
def fma_rn(a: float, b: float, c: float) -> float:
    """a * b + c rounded once. A plain multiply and add reach ptxas as mul.ftz/add.ftz
    without a rounding mode (fast_math), which it may fuse in one kernel and not in
    another: the integration runs in forces_tiled and in finish_substep, whose results
    must agree to the bit (a step of S substeps against S steps of one)."""
    ...


@wp.func
def step_vec3(x: wp.vec3, rate: wp.vec3, dt: float) -> wp.vec3:
    # x + rate * dt, each component rounded once (fma_rn)
    return wp.vec3(fma_rn(rate[0], dt, x[0]), fma_rn(rate[1], dt, x[1]),
                   fma_rn(rate[2], dt, x[2]))


@wp.func
def integrated_motion(p: SceneParams, xi: wp.vec3, vi: wp.vec3, a: wp.vec3, dt: float,
                      semi_implicit: int):
    # One FILLING particle's position and velocity after dt (containment included); pure,
    # so the lanes of finish_then_keys and of forces_tiled's then_keys can each take it
    # from the same inputs
    if semi_implicit == 1:
        vi = step_vec3(vi, a, dt)
        xi = step_vec3(xi, vi, dt)
    else:  # the paper's explicit Euler
        xi = step_vec3(xi, vi, dt)
        vi = step_vec3(vi, a, dt)
    if p.contain == 1:
        for k in range(3):
            if xi[k] < p.lo[k]:
                xi[k] = p.lo[k]
                vi[k] = wp.max(vi[k], 0.0)
            if xi[k] > p.hi[k]:
                xi[k] = p.hi[k]
                vi[k] = wp.min(vi[k], 0.0)
    return xi, vi


@wp.func
def store_motion(i: int, s: int, xi: wp.vec3, vi: wp.vec3, x: wp.array[wp.vec3],
                 v: wp.array[wp.vec3], bad: wp.array[wp.int32]):
    if not (finite3(xi) and finite3(vi)):
        bad[s] = 1
    x[i] = xi
    v[i] = vi


@wp.func
def integrate_particle(
    i: int,
    x: wp.array[wp.vec3],
    v: wp.array[wp.vec3],
    accel: wp.array[wp.vec3],
    kind: wp.array[wp.int32],
    scene: wp.array[wp.int32],
    params: wp.array[SceneParams],
    dt: float,
    semi_implicit: int,
    bad: wp.array[wp.int32],
):
    if kind[i] != KIND_FILLING:
        return
    s = scene[i]
    xi, vi = integrated_motion(params[s], x[i], v[i], accel[i], dt, semi_implicit)
    store_motion(i, s, xi, vi, x, v, bad)


@wp.func_native("""
#if defined(__CUDA_ARCH__)
__threadfence();
#endif
""")
def fence_writes():
    """CUDA: this thread's writes before it are seen by every thread before its writes
    after it (a no-op on the CPU, where the lanes of a launch run one after another)."""
    ...


@wp.func_native("""
#if defined(__CUDA_ARCH__)
const float* at = reinterpret_cast<const float*>(&a.data[i]);
return wp::vec3(__ldcg(at), __ldcg(at + 1), __ldcg(at + 2));
#else
return a.data[i];
#endif
""")
def load_shared_vec3(a: wp.array[wp.vec3], i: int) -> wp.vec3:
    """a[i] as the GPU's L2 holds it (not an SM's L1 copy): another thread's write."""
    ...


@wp.func
def tool_group_sum(
    s: int,
    group: int,
    groups: int,
    tool_start: wp.array[wp.int32],
    tool_slots: wp.array[wp.int32],
    x_local: wp.array[wp.vec3],
    tool_force: wp.array[wp.vec3],
    pose: wp.transform,
    origin: wp.vec3,
    loads: int,
):
    # (force, torque) of scene s's tool particles group, group + groups, ... in order,
    # `loads` (1-8) at a time in straight-line code (the constant range unrolls; callers
    # pass a literal, which folds k < loads), so that their loads are in flight together:
    # 8 in the finish kernels (80 registers; a variable range was not unrolled: 48), 1 in
    # the density pass's scene rows, whose kernel has few to spare (109 with 8, else 80).
    # A tool particle's position is its placement at this pose (tool_place's arithmetic,
    # so x[i]'s bits): the keys of the next substep may be moving x[i] in the same launch.
    fs = wp.vec3(0.0)
    ts = wp.vec3(0.0)
    end = tool_start[s + 1]
    t = tool_start[s] + group
    while t < end:
        for k in range(8):
            c = t + k * groups
            if k < loads and c < end:
                i = tool_slots[c]
                fi = tool_force[i]
                fs += fi
                ts += wp.cross(wp.transform_point(pose, x_local[i]) - origin, fi)
        t += loads * groups
    return fs, ts


@wp.func
def tool_sum_lanes(lanes: int) -> int:
    # the threads of a scene's row that share its tool sum
    return wp.min(lanes, TOOL_LANES_MAX)


@wp.func
def reduce_tool(
    s: int,
    lane: int,
    lanes: int,
    tool_start: wp.array[wp.int32],
    tool_slots: wp.array[wp.int32],
    x_local: wp.array[wp.vec3],
    tool_force: wp.array[wp.vec3],
    pose_from_p: wp.array[wp.vec3],
    pose_from_q: wp.array[wp.quat],
    pose_to_p: wp.array[wp.vec3],
    pose_to_q: wp.array[wp.quat],
    alpha: float,
    weight: float,
    first_substep: int,
    last_substep: int,
    force_out: wp.array[wp.vec3],
    torque_out: wp.array[wp.vec3],
    bad: wp.array[wp.int32],
    tool_partial: wp.array[wp.vec3],
    tool_arrived: wp.array[wp.int32],
    loads: int,
) -> int:
    # Scene s's tool force and torque in TOOL_LANES_MAX partial sums (partial g: the tool
    # particles g, g + TOOL_LANES_MAX, ...), shared by `lanes` threads (<= TOOL_LANES_MAX).
    # Each partial adds up its substeps' weighted sums; in the step's last substep the last
    # thread to arrive adds the partials in order. The same sums in the same order however
    # many threads share them, whichever comes last: the same bits (one thread's serial sum
    # of the 42 tool particles of the paper scene was ~5 us of a 48 us substep on an H100;
    # the fenced arrival once a step, not once a substep). Returns 1 in the thread that
    # finished the scene.
    pose = tool_pose_at(s, pose_from_p, pose_from_q, pose_to_p, pose_to_q, alpha)
    origin = wp.lerp(pose_from_p[s], pose_to_p[s], alpha)
    at = 2 * s * TOOL_LANES_MAX
    for g in range(lane, TOOL_LANES_MAX, lanes):
        fg, tg = tool_group_sum(s, g, TOOL_LANES_MAX, tool_start, tool_slots, x_local,
                                tool_force, pose, origin, loads)
        fg = fg * weight
        tg = tg * weight
        if first_substep == 0:  # this thread's own writes of the substeps before
            fg = tool_partial[at + 2 * g] + fg
            tg = tool_partial[at + 2 * g + 1] + tg
        tool_partial[at + 2 * g] = fg
        tool_partial[at + 2 * g + 1] = tg
        if not (finite3(fg) and finite3(tg)):
            bad[s] = 1
    if last_substep == 0:
        if lane == 0:
            return 1
        return 0
    fence_writes()  # the partials out before the arrival that lets a thread read them
    if wp.atomic_add(tool_arrived, s, 1) != lanes - 1:
        return 0
    fence_writes()
    tool_arrived[s] = 0  # for the next step (its threads start after this launch)
    fs = load_shared_vec3(tool_partial, at)
    ts = load_shared_vec3(tool_partial, at + 1)
    for k in range(1, TOOL_LANES_MAX):  # unrolled: the partials' loads together
        fs += load_shared_vec3(tool_partial, at + 2 * k)
        ts += load_shared_vec3(tool_partial, at + 2 * k + 1)
    force_out[s] = fs
    torque_out[s] = ts
    return 1


@wp.func
def finish_scene(
    s: int,
    lane: int,
    lanes: int,
    tool_start: wp.array[wp.int32],
    tool_slots: wp.array[wp.int32],
    x_local: wp.array[wp.vec3],
    tool_force: wp.array[wp.vec3],
    pose_from_p: wp.array[wp.vec3],
    pose_from_q: wp.array[wp.quat],
    pose_to_p: wp.array[wp.vec3],
    pose_to_q: wp.array[wp.quat],
    alpha: float,
    weight: float,
    first_substep: int,
    last_substep: int,
    force_out: wp.array[wp.vec3],
    torque_out: wp.array[wp.vec3],
    bad: wp.array[wp.int32],
    tool_partial: wp.array[wp.vec3],
    tool_arrived: wp.array[wp.int32],
    stale: wp.array[wp.int32],
    nfast: wp.array[wp.int32],
    loads: int,
):
    # A scene's end of substep, by `lanes` of its threads: its tool force, and its stale
    # flag and fast count cleared (any rebuild they asked for happened in this substep's
    # density pass)
    if reduce_tool(s, lane, lanes, tool_start, tool_slots, x_local, tool_force, pose_from_p,
                   pose_from_q, pose_to_p, pose_to_q, alpha, weight, first_substep,
                   last_substep, force_out, torque_out, bad, tool_partial,
                   tool_arrived, loads) == 1:
        stale[s] = 0
        nfast[s] = 0


@wp.func
def clear_substep_scratch(t: int, n_threads: int, counts: wp.array[wp.int32],
                          near_fast: wp.array[wp.int32], fast_bits: wp.array[wp.uint32],
                          sort_now: wp.array[wp.int32]):
    # The per-cell counts, near-fast marks and fast bits zeroed for a later substep
    # (nothing reads them after the forces pass), and the sort request: graph nodes fewer
    # than separate memsets
    for c in range(t, counts.shape[0], n_threads):
        counts[c] = 0
        near_fast[c] = 0
    for c in range(t, fast_bits.shape[0], n_threads):
        fast_bits[c] = wp.uint32(0)
    if t == 0:
        sort_now[0] = 0


@wp.kernel
def finish_substep(
    n_slots: int,
    x: wp.array[wp.vec3],
    v: wp.array[wp.vec3],
    accel: wp.array[wp.vec3],
    kind: wp.array[wp.int32],
    scene: wp.array[wp.int32],
    params: wp.array[SceneParams],
    dt: float,
    semi_implicit: int,
    tool_start: wp.array[wp.int32],
    tool_slots: wp.array[wp.int32],
    tool_force: wp.array[wp.vec3],
    x_local: wp.array[wp.vec3],
    pose_from_p: wp.array[wp.vec3],
    pose_from_q: wp.array[wp.quat],
    pose_to_p: wp.array[wp.vec3],
    pose_to_q: wp.array[wp.quat],
    alpha: float,
    weight: float,
    first_substep: int,
    force_out: wp.array[wp.vec3],
    torque_out: wp.array[wp.vec3],
    bad: wp.array[wp.int32],
    tool_partial: wp.array[wp.vec3],
    tool_arrived: wp.array[wp.int32],
    counts: wp.array[wp.int32],
    stale: wp.array[wp.int32],
    nfast: wp.array[wp.int32],
    near_fast: wp.array[wp.int32],
    fast_bits: wp.array[wp.uint32],
    sort_now: wp.array[wp.int32],
    lanes: int,
    n_threads: int,
):
    # Last launch of a step (one launch fewer than two: the small scene is latency bound):
    # dim (slots + scenes, lanes). Lane 0 of a slot integrates FILLING; the rows after
    # the slots finish one scene each (finish_scene, up to TOOL_LANES_MAX lanes). All
    # threads zero this substep's scratch.
    i, lane = wp.tid()
    clear_substep_scratch(i * lanes + lane, n_threads, counts, near_fast, fast_bits,
                          sort_now)
    if i < n_slots:
        if lane == 0:
            integrate_particle(i, x, v, accel, kind, scene, params, dt, semi_implicit, bad)
    elif lane < tool_sum_lanes(lanes):
        finish_scene(i - n_slots, lane, tool_sum_lanes(lanes), tool_start, tool_slots,
                     x_local, tool_force, pose_from_p, pose_from_q, pose_to_p, pose_to_q,
                     alpha, weight, first_substep, 1, force_out, torque_out, bad, tool_partial,
                     tool_arrived, stale, nfast, 8)


@wp.kernel
def finish_then_keys(
    n_slots: int,
    x: wp.array[wp.vec3],
    v: wp.array[wp.vec3],
    accel: wp.array[wp.vec3],
    kind: wp.array[wp.int32],
    scene: wp.array[wp.int32],
    params: wp.array[SceneParams],
    dt: float,
    semi_implicit: int,
    tool_start: wp.array[wp.int32],
    tool_slots: wp.array[wp.int32],
    tool_force: wp.array[wp.vec3],
    x_local: wp.array[wp.vec3],
    pose_from_p: wp.array[wp.vec3],
    pose_from_q: wp.array[wp.quat],
    pose_to_p: wp.array[wp.vec3],
    pose_to_q: wp.array[wp.quat],
    alpha_done: float,
    weight: float,
    first_substep: int,
    force_out: wp.array[wp.vec3],
    torque_out: wp.array[wp.vec3],
    bad: wp.array[wp.int32],
    tool_partial: wp.array[wp.vec3],
    tool_arrived: wp.array[wp.int32],
    counts: wp.array[wp.int32],
    stale_done: wp.array[wp.int32],
    nfast_done: wp.array[wp.int32],
    near_fast_done: wp.array[wp.int32],
    fast_bits_done: wp.array[wp.uint32],
    sort_now_done: wp.array[wp.int32],
    nstate: wp.array[NeighbourState],
    alpha: float,
    inv_dt: float,
    max_neighbours: int,
    nnbr: wp.array[wp.int32],
    x_built: wp.array[wp.vec3],
    fast: wp.array[wp.int32],
    fast_out: wp.array[wp.int32],
    stale: wp.array[wp.int32],
    nfast: wp.array[wp.int32],
    near_fast: wp.array[wp.int32],
    fast_bits: wp.array[wp.uint32],
    sort_now: wp.array[wp.int32],
    mark_lanes: int,
    mass: wp.array[float],
    xm: wp.array[wp.vec4],
    records_xm: int,
    n_threads: int,
):
    # finish_substep of one substep and grid_keys of the next in one launch (a launch a
    # substep fewer; the paper scene is latency bound). dim (slots + scenes, mark_lanes).
    # The two substeps' scratch (stale flags, fast counts, near-fast marks, fast bits, sort
    # request) are separate sets, by substep parity: the finish clears the set it used
    # (*_done) while the keys fill the other, which the finish before cleared. Each lane
    # takes a FILLING particle's integrated position from its density pass's copy of x
    # and v (nstate: not written here; equal to x[i], v[i] because nothing moves a particle
    # between the density pass and here), so the lanes marking its cells need not wait
    # for lane 0's store; the tool's sum places its particles from the pose (reduce_tool).
    i, lane = wp.tid()
    clear_substep_scratch(i * mark_lanes + lane, n_threads, counts, near_fast_done,
                          fast_bits_done, sort_now_done)
    if i >= n_slots:
        if lane < tool_sum_lanes(mark_lanes):
            finish_scene(i - n_slots, lane, tool_sum_lanes(mark_lanes), tool_start,
                         tool_slots, x_local, tool_force, pose_from_p, pose_from_q,
                         pose_to_p, pose_to_q, alpha_done, weight, first_substep, 0, force_out,
                         torque_out, bad, tool_partial, tool_arrived, stale_done, nfast_done,
                         8)
        return
    ki = kind[i]
    xi = wp.vec3(0.0)  # a TOOL particle's is placed from the pose by each lane
    if ki == KIND_FILLING:
        s = scene[i]
        ns = nstate[i]
        vi = wp.vec3(0.0)
        xi, vi = integrated_motion(params[s], ns.x, ns.v, accel[i], dt, semi_implicit)
        if lane == 0:
            store_motion(i, s, xi, vi, x, v, bad)
    elif ki == KIND_WALL:
        xi = x[i]
    next_keys(i, lane, mark_lanes, xi, x, v, x_local, x_built, kind, scene, params,
              pose_from_p, pose_from_q, pose_to_p, pose_to_q, alpha, inv_dt, max_neighbours,
              nnbr, fast, fast_out, stale, nfast, near_fast, fast_bits, sort_now, mass, xm,
              records_xm)


@wp.kernel
def pack_rows(
    x: wp.array[wp.vec3],
    v: wp.array[wp.vec3],
    kind: wp.array[wp.int32],
    tag: wp.array[wp.int32],
    flags: wp.array[wp.int32],
    rows: wp.array[PackedRow],
):
    i = wp.tid()
    r = PackedRow()
    r.a = x[i]
    r.b = v[i]
    r.kind = kind[i]
    r.tag = tag[i]
    fl = int(0)
    if kind[i] == KIND_FILLING or kind[i] == KIND_TOOL:
        fl = flags[i]
    r.flags = fl
    rows[i] = r


@wp.kernel
def pack_scene_rows(
    force_out: wp.array[wp.vec3],
    torque_out: wp.array[wp.vec3],
    bad: wp.array[wp.int32],
    overflow: wp.array[wp.int32],
    overflow_rows: int,
    offset: int,
    rows: wp.array[PackedRow],
):
    s = wp.tid()
    r = PackedRow()
    r.a = force_out[s]
    r.b = torque_out[s]
    r.kind = bad[s]
    dropped = int(0)
    for k in range(overflow_rows):  # one row per CPU thread
        dropped += overflow[s * overflow_rows + k]
    r.tag = dropped
    r.flags = 0
    rows[offset + s] = r


@wp.kernel
def scatter_vec3(idx: wp.array[wp.int32], src: wp.array[wp.vec3], dst: wp.array[wp.vec3]):
    t = wp.tid()
    dst[idx[t]] = src[t]


@wp.kernel
def scatter_float(idx: wp.array[wp.int32], src: wp.array[float], dst: wp.array[float]):
    t = wp.tid()
    dst[idx[t]] = src[t]


@wp.kernel
def scatter_int(idx: wp.array[wp.int32], src: wp.array[wp.int32], dst: wp.array[wp.int32]):
    t = wp.tid()
    dst[idx[t]] = src[t]
