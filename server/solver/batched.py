"""BatchedSolver: K independent SPH scenes stepped by one sequence of Warp launches.

All scenes live in one set of flat per-slot arrays, each scene a contiguous slot range,
each with its own uniform grid (a range of global cell ids). A step runs as one launch per
phase of each substep (kernels.py) or as scene blocks, one launch for the whole step
(scene_blocks.py; the CPU's default). On CUDA a step() is one CUDA graph replay, captured
once per layout. Adding or removing a scene copies the other
scenes' slot ranges device-to-device, bit for bit, and re-captures.
"""

from __future__ import annotations

import ctypes
import math
import os
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from . import kernels as K
from . import prefix_sum as P
from . import scene_blocks as B
from .constants import CUDA_SCENE_BLOCKS_SKIN, NEIGHBOUR_SKIN, KernelConstants
from .host_threads import HostThreadChooser
from .stability import stability_bounds
from .types import BudgetExceeded, Kind, SceneSpec, SceneState, SolverBlowup, StabilityReport

# Per-slot device arrays: name -> (dtype, components per slot).
_SLOT_ARRAYS: dict[str, type] = {
    "x": wp.vec3,  # position, m (TOOL: world, placed from x_local and the pose)
    "v": wp.vec3,  # velocity, m/s
    "accel": wp.vec3,  # m/s^2
    "x_local": wp.vec3,  # TOOL rows: position in the tool frame
    "tool_f": wp.vec3,  # TOOL rows: force of the material on this particle, N
    "rho": wp.float32,
    "volume": wp.float32,  # m/rho, m^3
    "pressure": wp.float32,
    "mass": wp.float32,
    "rest_density": wp.float32,
    "k_pressure": wp.float32,
    "k_adhesion": wp.float32,
    "viscosity": wp.float32,
    "kind": wp.int32,
    "tag": wp.int32,
    "flags": wp.int32,
    "nb0": wp.int32,
    "nb1": wp.int32,
    # Verlet neighbour lists (state: valid for several substeps, copied on relayout)
    "x_built": wp.vec3,  # position when this slot's list was built, m
    "static_rho": wp.float32,  # WALL rows: the epoch's poly6 sum over walls (unnormalised)
    "nnbr": wp.int32,  # entries in the list (> max_neighbours: overflowed)
    "list_bonds": wp.int32,  # 1: the list's entries hold the last bond states (LIST_BONDED)
    "fast": wp.int32,  # 1: moved over skin/2 since the epoch (until the next: state too)
    # the tiled launch path's flags of odd substeps (its forces pass sets the next
    # substep's while other blocks read this one's; the other shapes keep one array)
    "fast_odd": wp.int32,
}
_BOND_ARRAYS = ("bonds0", "bonds1")
_BOND_COUNTS = ("nb0", "nb1")  # entries of each, per slot
# A substep's scratch, two sets by substep parity: the launch that finishes one substep
# clears its set while it starts the next substep in the other (finish_then_keys); the
# odd substeps' arrays are these names with ODD_SET appended. Scene blocks use the even set.
_SCRATCH_ARRAYS = ("stale", "nfast", "near_fast", "fast_bits", "sort_now")
ODD_SET = "_odd"


def _libc_address(name: str) -> int:
    """A libc function's address for the CPU scene barrier (0 where there is none):
    sched_yield gives the core away while it waits, clock_gettime bounds the wait."""
    try:
        return int(ctypes.cast(getattr(ctypes.CDLL(None), name), ctypes.c_void_p).value or 0)
    except (OSError, AttributeError, TypeError):
        return 0


_SCHED_YIELD = _libc_address("sched_yield")
_CLOCK_GETTIME = _libc_address("clock_gettime")

_IDENTITY_Q = np.array([0.0, 0.0, 0.0, 1.0], dtype=np.float32)

# On CUDA, layouts up to this many slots run the density and force passes with a 32-lane
# block per particle (latency bound: too few particles to fill the GPU one thread each);
# larger ones keep one thread per particle, which already fills it.
TILED_MAX_SLOTS = 65_536

# Scenes up to this many slots keep their grid at epoch positions, sorted only when they
# rebuild, and find fast particles through a bit per slot: each walker scans the scene's
# bits (capacity / 32 words), cheap for a paper scene (92 words), not for a million slots,
# whose walkers walk a grid sorted every substep that the scene has fast particles.
EPOCH_GRID_MAX_SLOTS = 8192

# CPU: a pass is split over host threads only when each gets at least this many slots; a
# hand-off to a sleeping thread costs ~0.1-0.25 ms on the 2-core VM, more than a small
# scene's whole pass.
MIN_SLOTS_PER_THREAD = 1024
# CUDA steps this many scenes or more as scene blocks (H200 and H100, 2026-12-21, paper
# scenes: 32 as blocks 1.24-1.28x the launch path, 8 0.98x, 1 0.46x)
CUDA_SCENE_BLOCKS_MIN_SCENES = 16
# Scene blocks on host threads: slots a thread claims at a time from a pass's counter
BLOCK_CHUNK_SLOTS = 64


def block_threads_for(requested: int | None, cuda: bool,
                      scene_blocks_choice: bool | None) -> int:
    """Threads a scene block: CUDA THREADS (at most that: the scene-steps kernel's
    registers are capped to fit THREADS, more fail to launch, CUDA error 701); CPU one lane,
    or Warp's CPU blocks (fibers) to check the lanes' shares, the in-block sort and the
    barriers as CUDA runs them."""
    if requested is None:
        return B.THREADS if cuda else 1
    most = B.THREADS if cuda else 1024
    if scene_blocks_choice is False or not 1 <= requested <= most:
        raise ValueError(f"block_threads needs scene blocks (not scene_blocks=False) and is "
                         f"1-{most} on {'CUDA' if cuda else 'the CPU'}, not {requested}")
    if requested > 1 and not cuda and not wp.config.enable_cpu_blocks:
        raise ValueError("block_threads > 1 on CPU needs wp.config.enable_cpu_blocks = True")
    return int(requested)


def default_scene_blocks(cuda: bool, tiled_choice: bool | None,
                         capacities: list[int]) -> bool:
    """Whether a layout of scenes of these capacities steps as scene blocks unless told:
    all scenes small enough for them, no tiled passes asked for, and on CUDA many scenes
    (one or a few scenes' blocks fill too few SMs)."""
    if tiled_choice is not None or not all(c <= EPOCH_GRID_MAX_SLOTS for c in capacities):
        return False
    return not cuda or len(capacities) >= CUDA_SCENE_BLOCKS_MIN_SCENES


@dataclass
class _Scene:
    sid: int
    capacity: int
    h: float
    a: float
    b: float
    epsilon: float
    zeta: float
    gravity: tuple[float, float, float]
    consts: KernelConstants
    origin: np.ndarray
    cell: float
    dims: tuple[int, int, int]
    contain: bool
    lo: np.ndarray
    hi: np.ndarray
    kinds: np.ndarray  # host mirror of kinds, (capacity,)
    pose_from: np.ndarray = field(default_factory=lambda: np.zeros(7, np.float32))
    pose_to: np.ndarray = field(default_factory=lambda: np.zeros(7, np.float32))
    time: float = 0.0
    offset: int = 0  # first global slot
    cell_offset: int = 0

    @property
    def ncells(self) -> int:
        return self.dims[0] * self.dims[1] * self.dims[2]


def _bit_words(capacity: int) -> int:
    """32-bit words of a scene's fast bits."""
    return (capacity + 31) // 32


def _as(a, shape, dtype, name: str) -> np.ndarray:
    arr = np.ascontiguousarray(np.asarray(a, dtype=dtype))
    if arr.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
    return arr


def neighbour_skin_fraction(value) -> float:
    """The lists' radius margin as a fraction of r_search, checked: in (0, 1].

    A trade (fewer rebuilds against longer lists) whose best value depends on the device,
    hence a parameter of the solver and of `fillsim bench --skin`.
    """
    try:
        skin = float(value)
    except (TypeError, ValueError):
        skin = math.nan
    if not 0.0 < skin <= 1.0:  # NaN fails too
        raise ValueError(f"neighbour_skin must be in (0, 1], not {value!r}")
    return skin


def default_neighbour_skin(cuda: bool, scene_blocks: bool) -> float:
    """The lists' skin of a layout unless told (constants.py: each shape's best)."""
    return CUDA_SCENE_BLOCKS_SKIN if cuda and scene_blocks else NEIGHBOUR_SKIN


class BatchedSolver:
    """Steps many scenes together; see docs/architecture.md (solver core)."""

    # Scene blocks: how long a barrier waits for the scene's other blocks (host threads on
    # the CPU) before it gives the step up and the scene is reported; phases take us to ms.
    # Read when a layout is built.
    barrier_timeout_s: float = 2.0

    def __init__(
        self,
        dt: float,
        substeps: int = 1,
        device: str | None = None,
        integrator: str = "semi_implicit",
        max_bonds: int = 16,
        blowup_check_every: int = 16,
        max_neighbours: int = 128,
        use_graph: bool = True,
        tiled: bool | None = None,
        cpu_threads: int | None = None,
        tile_lanes: int | None = None,
        neighbour_skin: float | None = None,
        scene_blocks: bool | None = None,
        blocks_per_scene: int | None = None,
        block_threads: int | None = None,
    ) -> None:
        if dt <= 0.0 or substeps < 1:
            raise ValueError("dt must be > 0 and substeps >= 1")
        # None: by the layout's shape (default_neighbour_skin)
        skin = None if neighbour_skin is None else neighbour_skin_fraction(neighbour_skin)
        if integrator not in ("semi_implicit", "explicit"):
            raise ValueError(f"integrator: 'semi_implicit' or 'explicit', not {integrator!r}")
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.integrator = integrator
        self.max_bonds = int(max_bonds)
        self._skin_choice = skin
        self._lists_skin: float | None = None  # the skin the kept scenes' lists were built for
        self.max_neighbours = int(max_neighbours)
        self.blowup_check_every = max(1, int(blowup_check_every))
        self.device = wp.get_device(device)
        self.device_name = self.device.alias
        self.use_graph = use_graph and self.device.is_cuda
        self._tiled_choice = tiled  # None: CUDA by layout size (TILED_MAX_SLOTS), CPU serial
        # whole steps in one launch, each scene's blocks through all phases (scene_blocks.py).
        # None: whenever every scene fits them and no tiled choice was made, on CUDA from
        # CUDA_SCENE_BLOCKS_MIN_SCENES scenes (default_scene_blocks; the figures behind it
        # are in docs/solver-performance.md).
        self._scene_blocks_choice = scene_blocks
        if blocks_per_scene is not None and not (
                scene_blocks is True and self.device.is_cuda and blocks_per_scene >= 1):
            raise ValueError("blocks_per_scene needs scene_blocks=True on CUDA and is >= 1")
        self._blocks_choice = blocks_per_scene
        self._block_threads = self._block_threads_for(block_threads)
        self._threads = self._host_threads(cpu_threads)
        # unless told how many: one thread or all, whichever steps faster now
        self._chooser = (HostThreadChooser(self._threads)
                         if cpu_threads is None and self._threads > 1 else None)
        self._lanes = self._lanes_for(tile_lanes)
        self._mark_lanes_choice: int | None = None  # grid_keys' lanes a slot (tests: CPU)
        self._pool = (ThreadPoolExecutor(self._threads - 1, thread_name_prefix="sph")
                      if self._threads > 1 else None)
        self._scenes: dict[int, _Scene] = {}  # in slot order
        self._next_id = 0
        self._substeps_done = 0
        self._steps_since_check = 0
        self._graphs: dict[int, object] = {}
        # the grid sort as a conditional graph node: CUDA 12.4+ driver and toolkit
        self._conditional_sort = self.device.is_cuda and wp.is_conditional_graph_supported()
        self._total = 0
        self._arrays: dict[str, wp.array] = {}
        self._alloc_layout([])

    # ----------------------------------------------------------------- layout
    def _alloc_layout(self, order: list[_Scene]) -> None:
        """(Re)build all device arrays for the scenes in `order`, copying kept scenes' slots."""
        dev = self.device
        old = self._arrays
        old_offsets = {sc.sid: sc.offset for sc in order if sc.sid in self._scenes}
        # which of the two arrays of fast flags holds them now (the tiled launch path's by
        # parity): both get them, whichever path the new layout takes
        flags_at = "fast_odd" if old and self._fast(self._substeps_done - 1) is old.get(
            "fast_odd") else "fast"
        total = sum(sc.capacity for sc in order)
        mb = self.max_bonds
        new: dict[str, wp.array] = {}
        n = max(total, 1)
        for name, dtype in _SLOT_ARRAYS.items():
            new[name] = wp.zeros(n, dtype=dtype, device=dev)
        for name in _BOND_ARRAYS:
            new[name] = wp.zeros(n * mb, dtype=wp.int32, device=dev)
        mn = self.max_neighbours
        new["nbr"] = wp.zeros(n * mn, dtype=wp.int32, device=dev)
        # written by every density pass before the force pass reads it: nothing to copy
        new["nstate"] = wp.zeros(n, dtype=K.NeighbourState, device=dev)
        # each slot's (x, m) for the one-thread density pass, written by every substep's keys
        # first (not read by the tiled pass)
        new["xm"] = wp.zeros(n, dtype=wp.vec4, device=dev)
        offset = 0
        cell_offset = 0
        for sc in order:
            if sc.sid in old_offsets and old:
                src = old_offsets[sc.sid]
                for name in _SLOT_ARRAYS:
                    wp.copy(new[name], old[name], offset, src, sc.capacity)
                for name in _BOND_ARRAYS:
                    wp.copy(new[name], old[name], offset * mb, src * mb, sc.capacity * mb)
                wp.copy(new["nbr"], old["nbr"], offset * mn, src * mn, sc.capacity * mn)
            sc.offset = offset
            sc.cell_offset = cell_offset
            offset += sc.capacity
            # and an end cell of its own: first[] there marks the end of the scene's sorted
            # slots (scene blocks sort each scene in its own range of `order`)
            cell_offset += sc.ncells + 1
        wp.copy(new["fast_odd" if flags_at == "fast" else "fast"], new[flags_at])
        self._total = total
        self._sentinel = cell_offset  # key of EMPTY slots, sorts last
        self._key_bits = max(1, int(self._sentinel).bit_length())
        new["scene"] = wp.array(
            np.repeat(np.arange(len(order), dtype=np.int32), [sc.capacity for sc in order])
            if order
            else np.zeros(1, np.int32),
            dtype=wp.int32,
            device=dev,
        )
        # fast particles (scratch, every substep): a bit per slot, and the cells within
        # r_search of one, whose particles also visit the fast ones
        words = sum(_bit_words(sc.capacity) for sc in order)  # (used by small scenes)
        new["fast_bits"] = wp.zeros(max(words, 1), dtype=wp.uint32, device=dev)
        # 1: the substep sorts the grid (some scene rebuilds); a new layout's grid is empty,
        # so its next substep sorts (the kept scenes at their epoch positions; set below)
        new["sort_now"] = wp.zeros(1, dtype=wp.int32, device=dev)
        new["keys"] = wp.zeros(2 * n, dtype=wp.int32, device=dev)
        new["order"] = wp.zeros(2 * n, dtype=wp.int32, device=dev)
        # first[c]: sorted position of cell c's first particle = exclusive scan of counts
        new["counts"] = wp.zeros(cell_offset + 2, dtype=wp.int32, device=dev)
        new["first"] = wp.zeros(cell_offset + 2, dtype=wp.int32, device=dev)
        # CUDA: a scan that allocates nothing as it runs (it sits in a conditional graph
        # node's body); the CPU keeps Warp's host scan
        self._cell_scan = P.ExclusiveScan(cell_offset + 2, dev) if dev.is_cuda else None
        new["near_fast"] = wp.zeros(cell_offset + 2, dtype=wp.int32, device=dev)
        nsc = max(len(order), 1)
        # per-scene values that outlive a relayout go through the host (a few bytes each)
        keep = {}
        if old and self._scenes:
            index_old = {sid: k for k, sid in enumerate(self._scenes)}
            f_o = old["force_out"].numpy()
            t_o = old["torque_out"].numpy()
            b_o = old["bad"].numpy()
            o_o = old["overflow"].numpy().reshape(-1, self._threads).sum(axis=1)
            s_o = old["stale"].numpy() | old["stale" + ODD_SET].numpy()
            st_o = old["stalled"].numpy()
            for sid, k in index_old.items():
                keep[sid] = (f_o[k], t_o[k], b_o[k], o_o[k], s_o[k], st_o[k])
        f_n = np.zeros((nsc, 3), np.float32)
        t_n = np.zeros((nsc, 3), np.float32)
        b_n = np.zeros(nsc, np.int32)
        o_n = np.zeros(nsc, np.int32)
        s_n = np.ones(nsc, np.int32)  # a new scene builds its lists in its first substep
        st_n = np.zeros(nsc, np.int32)  # a stalled scene stays void (and says why) until removed
        for k, sc in enumerate(order):
            if sc.sid in keep:
                f_n[k], t_n[k], b_n[k], o_n[k], s_n[k], st_n[k] = keep[sc.sid]
        new["force_out"] = wp.array(f_n, dtype=wp.vec3, device=dev)
        new["torque_out"] = wp.array(t_n, dtype=wp.vec3, device=dev)
        new["bad"] = wp.array(b_n, dtype=wp.int32, device=dev)
        # bond overflows: one counter per scene and host thread (summed when read)
        o_rows = np.zeros((nsc, self._threads), np.int32)
        o_rows[:, 0] = o_n
        new["overflow"] = wp.array(o_rows.reshape(-1), dtype=wp.int32, device=dev)
        new["stale"] = wp.zeros(nsc, dtype=wp.int32, device=dev)  # 1: rebuild the lists
        new["nfast"] = wp.zeros(nsc, dtype=wp.int32, device=dev)  # fast particles per scene
        for name in _SCRATCH_ARRAYS:
            new[name + ODD_SET] = wp.zeros_like(new[name])
        # scene blocks: 1 until the scene's grid is sorted in this layout; barrier state
        new["unsorted"] = wp.ones(nsc, dtype=wp.int32, device=dev)
        new["arrived"] = wp.zeros(nsc, dtype=wp.int32, device=dev)
        new["sense"] = wp.zeros(nsc, dtype=wp.int32, device=dev)
        new["claimed"] = wp.zeros(3 * nsc, dtype=wp.int32, device=dev)  # scene blocks' work
        new["stalled"] = wp.array(st_n, dtype=wp.int32, device=dev)  # 1: a barrier gave up
        host = (0, 0) if dev.is_cuda else (_SCHED_YIELD, _CLOCK_GETTIME)
        new["barrier_cfg"] = wp.array(
            np.array([*host, int(self.barrier_timeout_s * 1e9)], np.uint64), dtype=wp.uint64,
            device=dev)
        self._arrays = new
        self._scenes = {sc.sid: sc for sc in order}
        skin = self.neighbour_skin
        if skin != self._lists_skin:
            # a shape of another skin (CUDA's 16th scene): lists built for one radius and
            # checked against another skin's half would miss pairs, so every scene rebuilds
            s_n[:] = 1
            self._lists_skin = skin
        self._scratch_next("stale").assign(s_n)
        self._scratch_next("sort_now").fill_(1)
        self._rebuild_scene_tables()

    def _rebuild_scene_tables(self) -> None:
        """Scene parameters, tool slot lists and pose buffers (host-built, small)."""
        dev = self.device
        order = list(self._scenes.values())
        params = []
        tool_start = [0]
        tool_slots: list[np.ndarray] = []
        bit_offset = 0
        for sc in order:
            p = K.SceneParams()
            p.h = sc.h
            p.h2 = sc.h * sc.h
            r_s = max(sc.h, sc.b)
            p.r_search = r_s
            p.r2_search = r_s * r_s
            skin = self.neighbour_skin * r_s
            p.r2_list = (r_s + skin) ** 2
            p.half_skin2 = (0.5 * skin) ** 2
            p.r_fast_s = r_s + 0.5 * skin
            p.r2_fast_s = p.r_fast_s ** 2
            p.adh_a = sc.a
            p.adh_b = sc.b
            p.inv_q = 1.0 / (sc.b - sc.a)
            p.epsilon = sc.epsilon
            p.zeta = sc.zeta
            p.default_exponents = 1 if (sc.zeta, sc.epsilon) == (2.0, 3.0) else 0
            p.c_poly6 = sc.consts.poly6
            p.c_spiky = sc.consts.spiky_grad
            p.c_visc = sc.consts.visc_lap
            p.c_adh = sc.consts.adhesion
            p.gravity = wp.vec3(*sc.gravity)
            p.origin = wp.vec3(*sc.origin.tolist())
            p.inv_cell = 1.0 / sc.cell
            p.nx, p.ny, p.nz = sc.dims
            p.cell_offset = sc.cell_offset
            p.slot_offset = sc.offset
            p.slot_end = sc.offset + sc.capacity
            p.bit_offset = bit_offset
            p.bit_words = _bit_words(sc.capacity)
            p.epoch_grid = 1 if sc.capacity <= EPOCH_GRID_MAX_SLOTS else 0
            bit_offset += p.bit_words
            p.contain = 1 if sc.contain else 0
            p.lo = wp.vec3(*sc.lo.tolist())
            p.hi = wp.vec3(*sc.hi.tolist())
            local_tools = np.nonzero(sc.kinds == Kind.TOOL)[0]
            if len(local_tools) and local_tools[-1] - local_tools[0] + 1 == len(local_tools):
                p.tool_lo, p.tool_hi = int(local_tools[0]), int(local_tools[-1]) + 1
            params.append(p)
            tools = local_tools.astype(np.int32) + sc.offset
            tool_slots.append(tools)
            tool_start.append(tool_start[-1] + len(tools))
        if not params:
            params = [K.SceneParams()]
        a = self._arrays
        a["params"] = wp.array(params, dtype=K.SceneParams, device=dev)
        slots = np.concatenate(tool_slots) if tool_slots else np.zeros(0, np.int32)
        self._n_tools = int(len(slots))
        a["tool_slots"] = wp.array(
            slots if len(slots) else np.zeros(1, np.int32), dtype=wp.int32, device=dev
        )
        a["tool_start"] = wp.array(np.asarray(tool_start, np.int32), dtype=wp.int32, device=dev)
        nsc = max(len(order), 1)
        # a scene's tool sum split over threads: their partial sums, and who has arrived
        a["tool_partial"] = wp.zeros(2 * K.TOOL_LANES_MAX * nsc, dtype=wp.vec3, device=dev)
        a["tool_arrived"] = wp.zeros(nsc, dtype=wp.int32, device=dev)
        self._alloc_poses(nsc)
        rows = self._total + nsc
        a["rows"] = wp.zeros(rows, dtype=K.PackedRow, device=dev)
        self._rows_host = wp.zeros(
            rows, dtype=K.PackedRow, device="cpu", pinned=self.device.is_cuda
        )
        self._graphs.clear()
        self._ops: dict[tuple[int, int], list] = {}  # launches per (bond parity, width)
        # whether this layout's steps time one host thread against all (once a layout, not
        # a step: small layouts run on one thread at any width)
        self._choosing = (self._chooser is not None and bool(self._scenes)
                          and self._host_share(self._threads) > 1)
        if self._chooser is not None:
            self._chooser.restart()
        self._sort_views = (None if dev.is_cuda else
                            [self._scratch("sort_now", g).numpy() for g in (0, 1)])
        self._poses_dirty = True
        self._upload_poses()

    def _alloc_poses(self, nsc: int) -> None:
        """The kernels' four pose arrays (from and to, position and rotation, a scene
        each) as views of one buffer, so that a step uploads them in one copy. On CUDA
        from one of two pinned host buffers in turn, each reused only once the copy that
        read it has run: the copy is queued behind the steps before it and the host goes
        on (four copies from pageable memory were ~0.1-0.2 ms of Python and driver time
        a step, about a paper step's GPU time on a slow host)."""
        dev = self.device
        for event in getattr(self, "_pose_events", ()):  # the old buffers' last copies
            wp.synchronize_event(event)
        a = self._arrays
        a["poses"] = buf = wp.zeros(14 * nsc, dtype=wp.float32, device=dev)
        parts = (("pose_from_p", wp.vec3, 0), ("pose_from_q", wp.quat, 3 * nsc),
                 ("pose_to_p", wp.vec3, 7 * nsc), ("pose_to_q", wp.quat, 10 * nsc))
        for name, dtype, at in parts:
            a[name] = wp.array(ptr=buf.ptr + 4 * at, dtype=dtype, shape=nsc, device=dev,
                               copy=False)
        hosts = [wp.zeros(14 * nsc, dtype=wp.float32, device="cpu", pinned=True)
                 for _ in range(2)] if dev.is_cuda else [buf]
        self._pose_hosts = [(h, h.numpy()) for h in hosts]
        self._pose_events = [wp.Event(dev) for _ in hosts] if dev.is_cuda else []
        self._pose_turn = 0

    def _upload_poses(self) -> None:
        if not self._poses_dirty:
            return
        order = list(self._scenes.values())
        if order:
            n = len(order)
            turn = self._pose_turn
            self._pose_turn = (turn + 1) % len(self._pose_hosts)
            host, view = self._pose_hosts[turn]
            if self._pose_events:
                wp.synchronize_event(self._pose_events[turn])  # its last copy has run
            pf = np.stack([sc.pose_from for sc in order])
            pt = np.stack([sc.pose_to for sc in order])
            view[: 3 * n] = pf[:, :3].ravel()
            view[3 * n : 7 * n] = pf[:, 3:].ravel()
            view[7 * n : 10 * n] = pt[:, :3].ravel()
            view[10 * n : 14 * n] = pt[:, 3:].ravel()
            if self._pose_events:  # CPU: the view is the kernels' buffer itself
                wp.copy(self._arrays["poses"], host, count=14 * n)
                self.device.stream.record_event(self._pose_events[turn])
        self._poses_dirty = False

    # ------------------------------------------------------------- scene API
    def add_scene(self, spec: SceneSpec) -> int:
        n = len(np.asarray(spec.kinds))
        cap = n if spec.capacity is None else int(spec.capacity)
        if cap < n or cap < 1:
            raise BudgetExceeded(f"capacity {cap} < {n} particles")
        if self._scene_blocks_choice is True and cap > EPOCH_GRID_MAX_SLOTS:
            raise ValueError(f"scene_blocks steps scenes of up to {EPOCH_GRID_MAX_SLOTS} "
                             f"slots, not {cap}: use the launch path (scene_blocks=False)")
        if not (0.0 < spec.adhesion_a < spec.adhesion_b):
            raise ValueError("need 0 < adhesion_a < adhesion_b")
        if spec.adhesion_a >= spec.h:
            raise ValueError("need adhesion_a < h")
        pos = _as(spec.positions, (n, 3), np.float32, "positions")
        kinds = _as(spec.kinds, (n,), np.int32, "kinds")
        if np.any((kinds < 0) | (kinds > 3)):
            raise ValueError("kinds must be Kind values")
        props = {
            name: _as(getattr(spec, name), (n,), np.float32, name)
            for name in ("mass", "rest_density", "k_pressure", "k_adhesion", "viscosity")
        }
        if np.any(props["mass"][kinds != Kind.EMPTY] <= 0.0):
            raise ValueError("mass must be > 0 for particles that are not EMPTY")
        tags = (
            np.zeros(n, np.int32) if spec.tags is None else _as(spec.tags, (n,), np.int32, "tags")
        )
        vel = (
            np.zeros((n, 3), np.float32)
            if spec.velocities is None
            else _as(spec.velocities, (n, 3), np.float32, "velocities")
        )
        h = float(spec.h)
        r_s = max(h, float(spec.adhesion_b))
        if spec.bounds is not None:
            lo = np.asarray(spec.bounds[0], np.float64)
            hi = np.asarray(spec.bounds[1], np.float64)
            contain = True
        else:
            world = pos[(kinds != Kind.TOOL) & (kinds != Kind.EMPTY)]
            if len(world) == 0:
                world = np.zeros((1, 3))
            lo0, hi0 = world.min(axis=0).astype(np.float64), world.max(axis=0).astype(np.float64)
            # room for the material to move; beyond it particles share the edge cells
            pad = 2.0 * r_s + 0.1 * (hi0 - lo0)
            lo, hi = lo0 - pad, hi0 + pad
            contain = False
        extent = np.maximum(hi - lo, r_s)
        # cells of half the search radius: the ball walk then visits ~2.5x fewer candidates
        cell = 0.5 * r_s
        max_cells = max(32768, 4 * cap)
        while np.prod(np.ceil(extent / cell)) > max_cells:
            cell *= 1.25
        dims = tuple(int(d) for d in np.maximum(np.ceil(extent / cell), 1))
        full_kinds = np.zeros(cap, np.int32)
        full_kinds[:n] = kinds
        sc = _Scene(
            sid=self._next_id,
            capacity=cap,
            h=h,
            a=float(spec.adhesion_a),
            b=float(spec.adhesion_b),
            epsilon=float(spec.epsilon),
            zeta=float(spec.zeta),
            gravity=tuple(float(g) for g in spec.gravity),
            consts=KernelConstants.for_scene(
                h, spec.adhesion_a, spec.adhesion_b, spec.epsilon, spec.zeta
            ),
            origin=lo.astype(np.float32),
            cell=float(cell),
            dims=dims,
            contain=contain,
            lo=lo.astype(np.float32),
            hi=hi.astype(np.float32),
            kinds=full_kinds,
        )
        sc.pose_from[6] = 1.0
        sc.pose_to[6] = 1.0
        self._next_id += 1
        self._alloc_layout([*self._scenes.values(), sc])
        # fill the new scene's slots
        o = sc.offset
        a = self._arrays

        def put(name: str, values: np.ndarray) -> None:
            pad = np.zeros((cap, *values.shape[1:]), values.dtype)
            pad[:n] = values
            a[name][o : o + cap].assign(pad)

        tool = kinds == Kind.TOOL
        world_pos = pos.copy()
        put("x", world_pos)  # TOOL rows are replaced by placement below
        put("x_local", np.where(tool[:, None], pos, 0.0).astype(np.float32))
        put("v", np.where((kinds == Kind.FILLING)[:, None], vel, 0.0).astype(np.float32))
        for name, values in props.items():
            put(name, values)
        put("kind", kinds)
        put("tag", tags)
        if tool.any():
            self._place_tool_now(sc)
        self._warn_if_unstable(sc.sid)
        return sc.sid

    def _place_tool_now(self, sc: _Scene) -> None:
        """Put TOOL particles at the current pose with zero velocity (no step taken)."""
        a = self._arrays
        o = sc.offset
        kinds = sc.kinds
        tool = np.nonzero(kinds == Kind.TOOL)[0]
        xl = a["x_local"][o : o + sc.capacity].numpy()[tool].astype(np.float64)
        p = sc.pose_to[:3].astype(np.float64)
        qx, qy, qz, qw = sc.pose_to[3:].astype(np.float64)
        rot = np.array(
            [
                [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
                [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
                [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)],
            ]
        )
        xw = (xl @ rot.T + p).astype(np.float32)
        idx = wp.array((tool + o).astype(np.int32), dtype=wp.int32, device=self.device)
        src = wp.array(xw, dtype=wp.vec3, device=self.device)
        wp.launch(K.scatter_vec3, dim=len(tool), inputs=[idx, src, a["x"]], device=self.device)
        zero = wp.zeros(len(tool), dtype=wp.vec3, device=self.device)
        wp.launch(K.scatter_vec3, dim=len(tool), inputs=[idx, zero, a["v"]], device=self.device)

    def remove_scene(self, scene_id: int) -> None:
        self._get(scene_id)
        self._alloc_layout([sc for sid, sc in self._scenes.items() if sid != scene_id])

    def scene_ids(self) -> list[int]:
        return list(self._scenes)

    def _get(self, scene_id: int) -> _Scene:
        try:
            return self._scenes[scene_id]
        except KeyError:
            raise KeyError(f"no scene {scene_id}") from None

    def set_tool_pose(self, scene_id: int, position, quaternion) -> None:
        """Target pose (xyzw) reached at the end of the next step(); interpolated over substeps."""
        sc = self._get(scene_id)
        q = np.asarray(quaternion, np.float64).reshape(4)
        norm = float(np.linalg.norm(q))
        if not math.isfinite(norm) or norm < 1e-6:
            raise ValueError("tool quaternion must be a finite non-zero xyzw")
        p = np.asarray(position, np.float64).reshape(3)
        if not np.all(np.isfinite(p)):
            raise ValueError("tool position must be finite")
        sc.pose_to[:3] = p
        sc.pose_to[3:] = q / norm
        self._poses_dirty = True

    def place_tool(self, scene_id: int, position, quaternion) -> None:
        """Put the tool at a pose now, at rest: no sweep from the old pose over the next
        step (which would drag it through the material at the speed of a jump)."""
        self.set_tool_pose(scene_id, position, quaternion)
        sc = self._scenes[scene_id]
        sc.pose_from[:] = sc.pose_to
        if (sc.kinds == Kind.TOOL).any():
            self._place_tool_now(sc)

    def add_particles(
        self,
        scene_id: int,
        positions,
        *,
        kind,
        mass,
        rest_density,
        k_pressure,
        k_adhesion,
        viscosity,
        tags=None,
        velocities=None,
    ) -> np.ndarray:
        """Fill EMPTY slots (lowest first) with FILLING or WALL particles; returns slot indices."""
        sc = self._get(scene_id)
        pos = np.asarray(positions, np.float32).reshape(-1, 3)
        n = len(pos)
        free = np.nonzero(sc.kinds == Kind.EMPTY)[0]
        if n > len(free):
            raise BudgetExceeded(f"scene {scene_id}: {n} particles asked, {len(free)} slots free")
        slots = free[:n].astype(np.int32)
        if n == 0:
            return slots

        def full(value, dtype, shape=()):
            arr = np.asarray(value, dtype)
            return np.ascontiguousarray(np.broadcast_to(arr, (n, *shape)))

        kinds = full(kind, np.int32)
        if np.any((kinds < 1) | (kinds > 3)):
            raise ValueError("add_particles: kind must be FILLING, WALL or TOOL")
        vel = (
            np.zeros((n, 3), np.float32)
            if velocities is None
            else full(velocities, np.float32, (3,)).copy()
        )
        vel[kinds != Kind.FILLING] = 0.0
        tags_a = np.zeros(n, np.int32) if tags is None else full(tags, np.int32)
        dev = self.device
        a = self._arrays
        idx = wp.array(slots + sc.offset, dtype=wp.int32, device=dev)
        tool = kinds == Kind.TOOL
        if tool.any():
            raise ValueError("add_particles: TOOL particles are given with the scene, not added")

        def sc_f(name, value):
            src = wp.array(full(value, np.float32), dtype=wp.float32, device=dev)
            wp.launch(K.scatter_float, dim=n, inputs=[idx, src, a[name]], device=dev)

        def sc_i(name, value):
            src = wp.array(full(value, np.int32), dtype=wp.int32, device=dev)
            wp.launch(K.scatter_int, dim=n, inputs=[idx, src, a[name]], device=dev)

        def sc_v(name, value):
            src = wp.array(np.ascontiguousarray(value, np.float32), dtype=wp.vec3, device=dev)
            wp.launch(K.scatter_vec3, dim=n, inputs=[idx, src, a[name]], device=dev)

        sc_v("x", pos)
        sc_v("v", vel)
        sc_v("accel", np.zeros((n, 3), np.float32))
        sc_f("mass", mass)
        sc_f("rest_density", rest_density)
        sc_f("k_pressure", k_pressure)
        sc_f("k_adhesion", k_adhesion)
        sc_f("viscosity", viscosity)
        sc_i("tag", tags_a)
        sc_i("nb0", 0)
        sc_i("nb1", 0)
        sc_i("kind", kinds)
        sc.kinds[slots] = kinds
        self._mark_stale(sc)
        return slots

    def set_particle_properties(
        self, scene_id: int, indices, *, kind=None, k_pressure=None, viscosity=None, k_adhesion=None
    ) -> None:
        """Curing/hardening: change gains, or turn FILLING into WALL (frozen where it is)."""
        sc = self._get(scene_id)
        idx_h = np.asarray(indices, np.int32).reshape(-1)
        n = len(idx_h)
        if n == 0:
            return
        if np.any((idx_h < 0) | (idx_h >= sc.capacity)):
            raise IndexError("slot index out of range")
        cur = sc.kinds[idx_h]
        if np.any((cur == Kind.EMPTY) | (cur == Kind.TOOL)):
            raise ValueError("set_particle_properties: only FILLING and WALL slots can change")
        dev = self.device
        a = self._arrays
        idx = wp.array(idx_h + sc.offset, dtype=wp.int32, device=dev)
        for name, value in (("k_pressure", k_pressure), ("viscosity", viscosity),
                            ("k_adhesion", k_adhesion)):
            if value is not None:
                src = wp.array(
                    np.ascontiguousarray(np.broadcast_to(np.asarray(value, np.float32), (n,))),
                    dtype=wp.float32, device=dev,
                )
                wp.launch(K.scatter_float, dim=n, inputs=[idx, src, a[name]], device=dev)
        if kind is not None:
            kinds = np.ascontiguousarray(np.broadcast_to(np.asarray(kind, np.int32), (n,)))
            if np.any((kinds != Kind.FILLING) & (kinds != Kind.WALL)):
                raise ValueError("set_particle_properties: kind may be FILLING or WALL only")
            changed = kinds != cur
            src = wp.array(kinds, dtype=wp.int32, device=dev)
            wp.launch(K.scatter_int, dim=n, inputs=[idx, src, a["kind"]], device=dev)
            if changed.any():
                cidx = wp.array(idx_h[changed] + sc.offset, dtype=wp.int32, device=dev)
                m = int(changed.sum())
                # a kind change starts with no bonds of its own (marked partial: partners
                # drop theirs with it) and, as WALL, no velocity
                zi = wp.array(np.full(m, int(K.BOND_PARTIAL), np.int32), dtype=wp.int32,
                              device=dev)
                zv = wp.zeros(m, dtype=wp.vec3, device=dev)
                for name in _BOND_COUNTS:
                    wp.launch(K.scatter_int, dim=m, inputs=[cidx, zi, a[name]], device=dev)
                wp.launch(K.scatter_vec3, dim=m, inputs=[cidx, zv, a["v"]], device=dev)
            sc.kinds[idx_h] = kinds
            self._mark_stale(sc)

    # ------------------------------------------------------------------ step
    def _ops_for(self, parity: int, width: int) -> list:
        key = (parity, width)
        ops = self._ops.get(key)
        if ops is None:
            ops = self._ops[key] = self._substep_ops(parity, width)
        return ops

    def _substep_ops(self, parity: int, width: int) -> list:
        """The launches of one step (all substeps) as recorded commands, replayed cheaply.

        A substep is keys, the grid sort (only when a scene rebuilds), density and forces;
        each substep after the first starts with the launch that also finishes the one
        before (finish_then_keys), and the step ends with finish_substep. The tiled passes
        take finish_then_keys' work themselves: the forces pass integrates and runs the
        next substep's keys, the next density pass sums the tool force and clears.

        Each op is a callable; kernels are Warp `Launch` records, so a CPU step pays no
        per-launch argument packing (~70 us a launch on the 2-core box, more than the small
        kernels themselves). The same ops are captured into the CUDA graph. width: the host
        threads the passes are split over (CPU).
        """
        if self.scene_blocks:
            return [self._scene_steps_launch(parity, width)]
        a = self._arrays
        dev = self.device
        T = self._total
        nsc = len(self._scenes)
        dt = self.dt
        semi = 1 if self.integrator == "semi_implicit" else 0
        mn = self.max_neighbours
        finish_threads = T + nsc  # slots, then one per scene (its launch dim and grid stride)
        # threads marking a fast particle's cells (CUDA, small layouts: its serial rows were
        # the keys kernel's tail; the CPU and a million slots keep one)
        mark_lanes = self._mark_lanes_choice or (
            K.MARK_LANES if dev.is_cuda and T <= K.MARK_LANES_MAX_SLOTS else 1)
        ops: list = []

        def rec(kernel, dim, inputs):
            return wp.launch(kernel, dim=dim, inputs=inputs, device=dev, record_cmd=True).launch

        def rec_pass(serial, inputs, rows=()):
            # a serial pass over the host threads; rows: the forces pass's overflow counters
            # per scene (one per host thread)
            nt = self._host_share(width)
            return self._parallel([
                rec(serial, (T - w + nt - 1) // nt, [w, nt, *rows, *inputs])
                for w in range(nt)])

        def sort_grid_of(g: int):
            # the grid sort of substep g only when some scene rebuilds (sort_now, set by the
            # keys): on CUDA a conditional graph node, on CPU a look at the flag in host memory
            sort_keys = rec(K.sort_keys, T, [
                a["x"], a["x_built"], a["kind"], a["scene"], a["params"],
                self._scratch("stale", g), self._scratch("nfast", g), self._sentinel,
                a["keys"], a["order"], a["counts"]])

            def sort_body() -> None:
                sort_keys()
                wp.utils.radix_sort_pairs(a["keys"], a["order"], T, 0, self._key_bits)
                if self._cell_scan is not None:
                    self._cell_scan(a["counts"], a["first"])
                else:
                    wp.utils.array_scan(a["counts"], a["first"], inclusive=False)

            def sort_grid() -> None:
                if dev.is_cuda:
                    if self._conditional_sort:
                        wp.capture_if(self._scratch("sort_now", g), on_true=sort_body)
                    else:
                        sort_body()
                elif self._sort_views[g % 2][0]:
                    sort_body()
            return sort_grid

        def finish_inputs(g: int, alpha: float, first: int) -> list:
            # finish_substep's and finish_then_keys' first inputs: substep g's integration,
            # tool force (at its pose, alpha) and its scratch set, cleared
            sc = [self._scratch(name, g) for name in _SCRATCH_ARRAYS]
            return [T, a["x"], a["v"], a["accel"], a["kind"], a["scene"], a["params"], dt,
                    semi, a["tool_start"], a["tool_slots"], a["tool_f"], a["x_local"],
                    a["pose_from_p"], a["pose_from_q"], a["pose_to_p"], a["pose_to_q"],
                    alpha, 1.0 / self.substeps, first, a["force_out"], a["torque_out"],
                    a["bad"], a["tool_partial"], a["tool_arrived"], a["counts"], *sc]

        # the (x, m) records only for the one-thread density pass: the tiled pass's lanes read
        # x and mass (with the records, paper's step ran 0.97-0.99x on an H100)
        records_xm = 0 if self._tiled() else 1

        def keys_inputs(g: int, alpha: float) -> list:
            # grid_keys' inputs after the pose arrays (finish_then_keys' last ones)
            return [alpha, 1.0 / dt, mn, a["nnbr"], a["x_built"], self._fast(g - 1),
                    self._fast(g), *(self._scratch(name, g) for name in _SCRATCH_ARRAYS),
                    mark_lanes, a["mass"], a["xm"], records_xm]

        poses = [a["pose_from_p"], a["pose_from_q"], a["pose_to_p"], a["pose_to_q"]]
        tiled = self._tiled()
        for k in range(self.substeps):
            g = parity + k
            bp, np_, bn, nn = self._bonds_of(g)
            alpha = (k + 1) / self.substeps
            stale, nfast, near_fast, fast_bits, _ = (
                self._scratch(name, g) for name in _SCRATCH_ARRAYS)
            fast = self._fast(g)
            if k == 0:
                ops.append(rec(K.grid_keys, (T, mark_lanes), [
                    a["x"], a["v"], a["x_local"], a["kind"], a["scene"], a["params"], *poses,
                    *keys_inputs(g, alpha)]))
            elif not tiled:  # the last substep's finish and this one's keys in one launch
                ops.append(rec(K.finish_then_keys, (finish_threads, mark_lanes), [
                    *finish_inputs(g - 1, k / self.substeps, 1 if k == 1 else 0),
                    a["nstate"], *keys_inputs(g, alpha), finish_threads * mark_lanes]))
            ops.append(sort_grid_of(g))
            density_inputs = [
                a["x"], a["xm"], a["kind"], a["mass"], a["rest_density"], a["k_pressure"],
                a["scene"], a["params"], a["order"], a["first"], stale, fast, nfast,
                near_fast, fast_bits, mn, a["nbr"], a["nnbr"], a["x_built"],
                a["static_rho"], a["rho"], a["volume"], a["pressure"], a["v"], a["viscosity"],
                a["k_adhesion"], a["nstate"]]
            forces_inputs = [
                a["x"], a["v"], a["kind"], a["mass"], a["k_adhesion"], a["viscosity"], a["rho"],
                a["volume"], a["pressure"], a["scene"], a["params"], a["order"], a["first"],
                stale, fast, nfast, near_fast, fast_bits, mn, a["nbr"],
                a["nnbr"], a["list_bonds"], self.max_bonds, bp, np_, bn, nn, a["overflow"],
                a["accel"], a["tool_f"], a["flags"], a["nstate"]]
            if not tiled:
                ops.append(rec_pass(K.density_pressure, density_inputs))
                ops.append(rec_pass(K.forces, forces_inputs, rows=(self._threads,)))
                continue
            # the tiled passes take the finish and the keys between them (a launch a
            # substep fewer): the density pass sums the tool force of the substep before
            # and clears its scratch, the forces pass integrates and runs the next keys
            lanes = self._tile_lanes()
            rows = nsc
            ops.append(wp.launch(K.density_pressure_tiled, dim=(rows + T, lanes), inputs=[
                lanes, *density_inputs, rows, 0 if k == 0 else 1, (rows + T) * lanes,
                a["counts"], *(self._scratch(name, g - 1) for name in (
                    "near_fast", "fast_bits", "sort_now", "stale", "nfast")),
                a["tool_start"], a["tool_slots"], a["x_local"], a["tool_f"], *poses,
                k / self.substeps, 1.0 / self.substeps, 1 if k == 1 else 0, a["force_out"],
                a["torque_out"], a["bad"], a["tool_partial"], a["tool_arrived"]],
                device=dev, block_dim=lanes, record_cmd=True).launch)
            then_keys = 1 if k + 1 < self.substeps else 0
            g_next = g + then_keys  # the last substep's forces run no keys (finish_substep)
            ops.append(wp.launch(K.forces_tiled, dim=(T, lanes), inputs=[
                lanes, *forces_inputs, then_keys, dt, semi, a["bad"], a["x_local"], *poses,
                (k + 2) / self.substeps, 1.0 / dt, a["x_built"], self._fast(g_next),
                *(self._scratch(name, g_next) for name in _SCRATCH_ARRAYS), a["xm"]],
                device=dev, block_dim=lanes, record_cmd=True).launch)
        last = parity + self.substeps - 1
        ops.append(rec(K.finish_substep, (finish_threads, mark_lanes), [
            *finish_inputs(last, 1.0, 1 if self.substeps == 1 else 0), mark_lanes,
            finish_threads * mark_lanes]))
        return ops

    def _bonds_of(self, g: int) -> list:
        """(bonds, counts) substep g reads, then those it writes: the two sets alternate
        by substep parity on the launch path (scene blocks keep one order a step)."""
        a = self._arrays
        read, write = g % 2, (g + 1) % 2
        return [a[_BOND_ARRAYS[read]], a[_BOND_COUNTS[read]],
                a[_BOND_ARRAYS[write]], a[_BOND_COUNTS[write]]]

    @property
    def neighbour_skin(self) -> float:
        """The lists' skin in this layout, a fraction of r_search: the one asked for, else
        the shape's (default_neighbour_skin)."""
        if self._skin_choice is not None:
            return self._skin_choice
        return default_neighbour_skin(self.device.is_cuda, self.scene_blocks)

    @property
    def scene_blocks(self) -> bool:
        """Whether this layout steps as scene blocks (else one launch per phase)."""
        choice = self._scene_blocks_choice
        if choice is not None:
            return choice
        return default_scene_blocks(self.device.is_cuda, self._tiled_choice,
                                    [sc.capacity for sc in self._scenes.values()])

    def _blocks_per_scene(self, width: int) -> int:
        """Scene blocks: blocks a scene, several only while all fit one per SM (a scene
        barrier waits for blocks that must be running), at most one slot a thread.
        width: the host threads (CPU)."""
        nsc = len(self._scenes)
        widest = max(sc.capacity for sc in self._scenes.values())
        if not self.device.is_cuda:
            # one-lane blocks on the host threads, each with enough slots to pay its wait
            # at the barriers (a few us on an idle core, far less than a pool hand-off);
            # with a scene for every thread, each thread steps whole scenes: no barrier
            if self._block_threads > 1 or nsc >= width:
                return 1
            return max(1, min(width, widest // MIN_SLOTS_PER_THREAD))
        sms = self.device.sm_count
        if self._blocks_choice is not None:
            if self._blocks_choice > 1 and self._blocks_choice * nsc > sms:
                raise ValueError(f"{nsc} scenes x {self._blocks_choice} blocks exceed the "
                                 f"{sms} SMs a scene barrier needs resident")
            return self._blocks_choice
        return max(1, min(sms // nsc, -(-widest // self._block_threads)))

    def _block_threads_for(self, requested: int | None) -> int:
        return block_threads_for(requested, self.device.is_cuda, self._scene_blocks_choice)

    def _scene_steps_launch(self, parity: int, width: int):
        """Scene blocks: the whole step (all substeps) as one recorded launch."""
        a = self._arrays
        dev = self.device
        blocks = self._blocks_per_scene(width)
        threads = self._block_threads
        nsc = len(self._scenes)
        lanes = blocks * threads
        if "scan_part" not in a:  # once a layout (all widths' and parities' launches)
            a["scan_part"] = wp.zeros(nsc * self._blocks_per_scene(self._threads) * threads,
                                      dtype=wp.int32, device=dev)
            # the float32 values the launch path passes, bit for bit
            alphas = [(k + 1) / self.substeps for k in range(self.substeps)]
            a["alphas"] = wp.array(np.array(alphas, np.float32), dtype=float, device=dev)
        semi = 1 if self.integrator == "semi_implicit" else 0
        # CUDA: one launch of scenes x blocks. CPU: one launch a host thread, each running
        # its block of every scene (integer atomics only on the first: plain RMWs there),
        # or, one block a scene, its share of the scenes (thread k: k, k + threads, ...).
        head = [self.substeps, a["alphas"], self.dt, 1.0 / self.dt,
                1.0 / self.substeps, semi, self.max_neighbours, self.max_bonds]
        # the bonds of the step before are in the arrays of this parity (the launch
        # path's alternation; after a scene-blocks step both arrays hold them)
        bonds = self._bonds_of(parity)
        if dev.is_cuda:
            return self._scene_steps_record(nsc * blocks, threads,
                                            [blocks, 0, 1, *head, 1, lanes, 0], bonds)
        rows = self._threads
        if blocks > 1:
            # one-lane blocks claim their passes' work in chunks; fibers keep the stride
            chunk = BLOCK_CHUNK_SLOTS if threads == 1 else 0
            launches = [self._scene_steps_record(nsc, threads,
                                                 [blocks, b, blocks, *head, rows, 1, chunk],
                                                 bonds)
                        for b in range(blocks)]
        else:
            share = min(width, nsc)
            launches = [self._scene_steps_record(-(-(nsc - k) // share), threads,
                                                 [1, k, share, *head, rows, 1, 0], bonds)
                        for k in range(share)]
        return self._parallel(launches)

    def _scene_steps_record(self, dim: int, threads: int, head: list, bonds: list):
        a = self._arrays
        return wp.launch_tiled(B.scene_steps, dim=[dim], block_dim=threads, inputs=[
            *head, a["x"], a["xm"], a["v"], a["accel"], a["x_local"], a["x_built"], a["kind"],
            a["mass"], a["rest_density"], a["k_pressure"], a["k_adhesion"], a["viscosity"],
            a["rho"], a["volume"], a["pressure"], a["static_rho"], a["scene"], a["params"],
            a["pose_from_p"], a["pose_from_q"], a["pose_to_p"], a["pose_to_q"], a["stale"],
            a["unsorted"], a["fast"], a["nfast"], a["near_fast"], a["fast_bits"],
            a["sort_now"], a["keys"], a["counts"], a["first"], a["order"], a["scan_part"],
            a["nbr"], a["nnbr"], a["list_bonds"], *bonds, a["overflow"], a["tool_f"],
            a["flags"], a["tool_start"], a["tool_slots"], a["force_out"], a["torque_out"],
            a["bad"], a["tool_partial"], a["tool_arrived"], a["arrived"], a["sense"],
            a["stalled"], a["barrier_cfg"], a["claimed"], a["nstate"]],
            device=self.device, record_cmd=True).launch

    def _host_threads(self, requested: int | None) -> int:
        """Host threads sharing the density and force passes: CPU serial kernels only
        (Warp runs a CPU launch on its calling thread and releases the GIL meanwhile)."""
        if self.device.is_cuda or self._tiled_choice:
            return 1
        if requested is not None:
            if requested < 1:
                raise ValueError(f"cpu_threads must be >= 1, not {requested}")
            return int(requested)
        return max(1, min(len(os.sched_getaffinity(0)), 8))

    def _host_share(self, width: int) -> int:
        """The host threads a CPU step at `width` actually runs on (small layouts: fewer)."""
        if self.scene_blocks:
            blocks = self._blocks_per_scene(width)
            return blocks if blocks > 1 else min(width, len(self._scenes))
        return max(1, min(width, self._total // MIN_SLOTS_PER_THREAD))

    @property
    def host_threads(self) -> int:
        """The host threads the next CPU step runs on (1 on CUDA)."""
        if self.device.is_cuda or not self._scenes:
            return 1
        return self._host_share(self._step_width())

    def _step_width(self) -> int:
        # told how many, or nothing to choose in this layout: all
        return self._chooser.width() if self._choosing else self._threads

    def _parallel(self, launches: list):
        """One op running the launches at once, one per host thread."""
        if len(launches) == 1:
            return launches[0]
        pool = self._pool
        rest = launches[1:]

        def run() -> None:
            pending = [pool.submit(launch) for launch in rest]
            launches[0]()
            for f in pending:
                f.result()  # re-raises a launch's error here

        return run

    def _tiled(self) -> bool:
        if self._tiled_choice is not None:
            return bool(self._tiled_choice)
        # CPU tiles are one lane wide: there the serial kernels are the same work, cheaper
        return self.device.is_cuda and self._total <= TILED_MAX_SLOTS

    def _lanes_for(self, requested: int | None) -> int:
        # CUDA: a warp per particle. Warp runs CPU tiles one lane wide unless
        # wp.config.enable_cpu_blocks (cooperative fibers): there tiled=True checks the tiled
        # kernels against the serial ones (one lane: same bits; 32 lanes: same physics).
        if requested is None:
            return K.TILE_LANES if self.device.is_cuda else 1
        if not 1 <= requested <= K.TILE_LANES_MAX:
            raise ValueError(f"tile_lanes must be 1-{K.TILE_LANES_MAX} (a round's bonds are "
                             f"placed by a bit a lane of a 32-bit word), not {requested}")
        if requested > 1 and not self.device.is_cuda and not wp.config.enable_cpu_blocks:
            raise ValueError("tile_lanes > 1 on CPU needs wp.config.enable_cpu_blocks = True")
        return int(requested)

    def _tile_lanes(self) -> int:
        return self._lanes

    def load_kernels(self) -> None:
        """Compile (or load from Warp's kernel cache) every kernel this solver can step
        with, at the block sizes it launches them with: a layout that changes shape (on
        CUDA the 16th scene turns scene blocks on) must not stall every scene for a
        compile. The server's worker calls this at start."""
        dev = self.device
        wp.load_module(K, device=dev)
        if self._lanes > 1:
            wp.load_module(K, device=dev, block_dim=self._lanes)  # the tiled passes
        wp.load_module(B, device=dev, block_dim=self._block_threads)
        if dev.is_cuda:
            wp.load_module(P, device=dev, block_dim=P.BLOCK_THREADS)

    def _capture(self, parity: int, ops: list):
        dev = self.device
        if self.scene_blocks:  # one kernel, its own sort: nothing else to warm
            wp.load_module(B, device=dev, block_dim=self._block_threads)
        else:
            wp.load_module(K, device=dev)
            # warm the sort's scratch memory outside the capture (no simulation state)
            T = self._total
            scratch_k = wp.zeros(2 * T, dtype=wp.int32, device=dev)
            scratch_v = wp.zeros(2 * T, dtype=wp.int32, device=dev)
            wp.utils.radix_sort_pairs(scratch_k, scratch_v, T, 0, self._key_bits)
            wp.load_module(P, device=dev, block_dim=P.BLOCK_THREADS)
        wp.synchronize_device(dev)
        try:
            with wp.ScopedCapture(device=dev) as cap:
                for op in ops:
                    op()
        except Exception as exc:
            if not self._conditional_sort or self.scene_blocks:  # scene blocks have no such node
                raise
            # conditional graph nodes need CUDA 12.4+ (driver and Warp's runtime): sort
            # every substep instead, same results (the grid holds epoch positions)
            warnings.warn(f"no conditional CUDA graph node ({exc}); the grid sort runs "
                          "every substep", RuntimeWarning, stacklevel=2)
            self._conditional_sort = False
            return self._capture(parity, ops)
        return cap.graph

    def _mark_stale(self, sc: _Scene) -> None:
        """Particles appeared or changed kind: the scene rebuilds its lists next substep."""
        k = list(self._scenes).index(sc.sid)
        self._scratch_next("stale")[k : k + 1].fill_(1)

    def _scratch(self, name: str, substep: int) -> wp.array:
        """Substep scratch array `name` of the set a substep (by its count) uses."""
        return self._arrays[name + ODD_SET if substep % 2 == 1 else name]

    def _fast(self, substep: int) -> wp.array:
        """The fast flags substep (by its count) reads: two arrays by parity on the tiled
        launch path (forces_tiled sets the next substep's), else one."""
        if substep % 2 == 1 and self._tiled() and not self.scene_blocks:
            return self._arrays["fast_odd"]
        return self._arrays["fast"]

    def _scratch_next(self, name: str) -> wp.array:
        """Scratch array `name` of the set the next substep reads (scene blocks: the even)."""
        return self._scratch(name, 0 if self.scene_blocks else self._substeps_done)

    def step(self) -> None:
        """Advance every live scene by substeps * dt."""
        if not self._scenes:
            return
        self._upload_poses()
        parity = self._substeps_done % 2
        width = self._step_width()
        ops = self._ops_for(parity, width)
        if self.use_graph:
            graph = self._graphs.get(parity)
            if graph is None:
                graph = self._graphs[parity] = self._capture(parity, ops)
            wp.capture_launch(graph)
        else:
            # a CPU launch returns when its work is done: this is the step's time
            t0 = time.perf_counter()
            for op in ops:
                op()
            if self._choosing:
                self._chooser.record(width, time.perf_counter() - t0)
        self._substeps_done += self.substeps
        span = self.dt * self.substeps
        moved = False
        for sc in self._scenes.values():
            sc.time += span
            if not np.array_equal(sc.pose_from, sc.pose_to):
                sc.pose_from[:] = sc.pose_to
                moved = True
        if moved:
            self._poses_dirty = True
        self._steps_since_check += 1
        if self._steps_since_check >= self.blowup_check_every:
            self._steps_since_check = 0
            bad = self._arrays["bad"].numpy()
            self._raise_if_bad(bad)

    def _raise_if_bad(self, bad: np.ndarray) -> None:
        if not bad.any():
            return
        stalled = self._arrays["stalled"].numpy()
        for k, sid in enumerate(self._scenes):
            if stalled[k]:
                # the layout's timeout, which the barrier used (the attribute may have moved)
                waited_s = float(self._arrays["barrier_cfg"].numpy()[2]) / 1e9
                raise SolverBlowup(sid, f"a scene barrier waited over {waited_s:g} s "
                                   "for one of the scene's blocks (its step is void); remove "
                                   "the scene")
            if bad[k]:
                raise SolverBlowup(sid, "NaN or inf in particle or tool state; remove the scene")

    # ------------------------------------------------------------------ read
    def read(self) -> dict[int, SceneState]:
        """All scenes' state with one device->host copy."""
        out: dict[int, SceneState] = {}
        if not self._scenes:
            return out
        a = self._arrays
        dev = self.device
        T = self._total
        wp.launch(K.pack_rows, dim=T, device=dev,
                  inputs=[a["x"], a["v"], a["kind"], a["tag"], a["flags"], a["rows"]])
        wp.launch(K.pack_scene_rows, dim=len(self._scenes), device=dev,
                  inputs=[a["force_out"], a["torque_out"], a["bad"], a["overflow"],
                          self._threads, T, a["rows"]])
        wp.copy(self._rows_host, a["rows"])
        wp.synchronize_device(dev)
        rows = self._rows_host.numpy().copy()
        bad = np.zeros(len(self._scenes), np.int32)
        for k, (sid, sc) in enumerate(self._scenes.items()):
            r = rows[sc.offset : sc.offset + sc.capacity]
            srow = rows[T + k]
            bad[k] = srow["kind"]
            flags = r["flags"]
            out[sid] = SceneState(
                positions=np.ascontiguousarray(r["a"], np.float32),
                velocities=np.ascontiguousarray(r["b"], np.float32),
                kinds=np.ascontiguousarray(r["kind"], np.int32),
                tags=np.ascontiguousarray(r["tag"], np.int32),
                bonded=(flags & 1) != 0,
                touching_wall=(flags & 2) != 0,
                tool_force=np.asarray(srow["a"], np.float32).copy(),
                tool_torque=np.asarray(srow["b"], np.float32).copy(),
                tool_position=sc.pose_to[:3].copy(),
                tool_quaternion=sc.pose_to[3:].copy(),
                time=sc.time,
                bond_overflows=int(srow["tag"]),
            )
        self._raise_if_bad(bad)
        return out

    def read_arrays(self, scene_id: int, *names: str) -> dict[str, np.ndarray]:
        """Diagnostics: host copies of internal per-slot arrays (rho, pressure, accel, ...)."""
        sc = self._get(scene_id)
        o, c = sc.offset, sc.capacity
        arrays = dict(self._arrays, fast=self._fast(self._substeps_done - 1))  # as now
        return {n: arrays[n][o : o + c].numpy().copy() for n in names}

    # ------------------------------------------------------------- stability
    def stability(self, scene_id: int) -> StabilityReport:
        sc = self._get(scene_id)
        a = self._arrays
        o, c = sc.offset, sc.capacity

        def h_(name):
            return a[name][o : o + c].numpy()

        return stability_bounds(
            dt=self.dt, h=sc.h, kinds=h_("kind"), k_pressure=h_("k_pressure"),
            viscosity=h_("viscosity"), rest_density=h_("rest_density"), velocities=h_("v"),
            accelerations=h_("accel"), gravity=sc.gravity,
        )

    def _warn_if_unstable(self, scene_id: int) -> None:
        rep = self.stability(scene_id)
        for w in rep.warnings:
            warnings.warn(f"scene {scene_id}: {w}", RuntimeWarning, stacklevel=3)
