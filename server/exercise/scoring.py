"""Scores of an attempt from the particle state (numpy/scipy only, no solver needed).

Occupancy: the restoration is where the SPH colour field of the filling particles,
phi(x) = sum_j V_j W_poly6(x - x_j), is at least 1/2 (Mueller et al. 2003 surface
tracking: ~1 inside, 1/2 at the free surface, so the filled volume equals the particle
volume). Against a cavity wall the filling rests about one spacing off the wall, so within
one particle size of the tooth a weaker field (PHI_NEAR_WALL) already counts as filled.
Voxels are a third of the particle size. Voids are unfilled, non-tooth voxel components
not connected to the open air (6-connected), larger than MIN_VOID_PARTICLES particles.
"""

from __future__ import annotations

import numpy as np
from fillsim.schemas.scores import (
    Band,
    CondensationStats,
    Criterion,
    IncrementScore,
    ScoreItem,
    Scores,
    VoidStats,
)
from scipy import ndimage
from scipy.spatial import cKDTree

from .cavity import CavityTarget
from .force_excursions import count_excursions, window_means

PHI_FILLED = 0.5
PHI_NEAR_WALL = 0.2
MIN_VOID_PARTICLES = 1.0  # smaller enclosed gaps are below what the particles resolve
CONTACT_FORCE_N = 0.05  # instrument counts as in contact above this force
VOXELS_PER_PARTICLE = 3


class VoxelGrid:
    """The scoring grid around the cavity, with its tooth, band and cavity masks."""

    def __init__(self, target: CavityTarget, particle_size: float, pad: float) -> None:
        self.v = particle_size / VOXELS_PER_PARTICLE
        lo_xy, hi_xy = target.outline_bounds
        z_low, z_high = target.depth_range
        self.lo = np.array([lo_xy[0] - pad, lo_xy[1] - pad, z_low - 2 * particle_size])
        hi = np.array([hi_xy[0] + pad, hi_xy[1] + pad, z_high + pad])
        self.shape = tuple(int(n) for n in np.ceil((hi - self.lo) / self.v))
        nx, ny, nz = self.shape
        xs = self.lo[0] + self.v * (np.arange(nx) + 0.5)
        ys = self.lo[1] + self.v * (np.arange(ny) + 0.5)
        self.zs = self.lo[2] + self.v * (np.arange(nz) + 0.5)
        cx, cy = np.meshgrid(xs, ys, indexing="ij")
        ix, iy, ok = target.index(cx, cy)
        floor = np.where(ok, target.floor[ix, iy], np.nan)
        lid = np.where(ok, target.lid[ix, iy], np.nan)
        foot = ok & target.footprint[ix, iy]
        self.cav_col = ok & target.cavity[ix, iy]
        z = self.zs[None, None, :]
        self.solid = foot[..., None] & (z < np.nan_to_num(floor, nan=-1.0)[..., None])
        if target.band is not None:
            b = target.band
            band_col = ok & b.mask[ix, iy]
            self.solid |= band_col[..., None] & (z >= b.z_bottom) & (z <= b.z_top)
        self.lid = np.nan_to_num(lid, nan=-1.0)
        self.cavity = self.cav_col[..., None] & ~self.solid & (z < self.lid[..., None])
        self.near_wall = ndimage.distance_transform_edt(~self.solid) * self.v <= particle_size

    @property
    def voxel_volume(self) -> float:
        return self.v**3

    def colour_field(self, points: np.ndarray, volume: float, h: float) -> np.ndarray:
        """phi on the voxel centres from particles of equal volume (poly6, radius h)."""
        phi = np.zeros(self.shape)
        if len(points) == 0:
            return phi
        r = int(np.ceil(h / self.v)) + 1
        g = np.arange(-r, r + 1)
        off = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
        c = 315.0 / (64.0 * np.pi * h**9)
        base = np.floor((points - self.lo) / self.v).astype(np.int64)
        for chunk in range(0, len(points), 2048):
            p = points[chunk:chunk + 2048]
            b = base[chunk:chunk + 2048]
            idx = b[:, None, :] + off[None, :, :]
            centre = self.lo + self.v * (idx + 0.5)
            r2 = np.sum((centre - p[:, None, :]) ** 2, axis=-1)
            inside = (r2 < h * h) & np.all((idx >= 0) & (idx < np.array(self.shape)), axis=-1)
            w = volume * c * (h * h - r2[inside]) ** 3
            ii = idx[inside]
            np.add.at(phi, (ii[:, 0], ii[:, 1], ii[:, 2]), w)
        return phi


def occupancy(grid: VoxelGrid, points: np.ndarray, particle_size: float) -> tuple[np.ndarray, int]:
    """Filled voxels, and the number of particles outside the grid (strays)."""
    if len(points):
        inside = np.all((points >= grid.lo) & (points < grid.lo + grid.v * np.array(grid.shape)),
                        axis=1)
    else:
        inside = np.zeros(0, dtype=bool)
    phi = grid.colour_field(points[inside], particle_size**3, 2.0 * particle_size)
    filled = (phi >= PHI_FILLED) | (grid.near_wall & (phi >= PHI_NEAR_WALL))
    return filled & ~grid.solid, int((~inside).sum())


def find_voids(grid: VoxelGrid, filled: np.ndarray, particle_size: float) -> VoidStats:
    free = ~grid.solid & ~filled
    labels, n = ndimage.label(free)  # 6-connected
    if n == 0:
        return VoidStats(count=0, total_volume_m3=0.0, largest_volume_m3=0.0)
    border = np.unique(np.concatenate([
        labels[0].ravel(), labels[-1].ravel(), labels[:, 0].ravel(), labels[:, -1].ravel(),
        labels[:, :, 0].ravel(), labels[:, :, -1].ravel()]))
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    keep = np.ones(n + 1, dtype=bool)
    keep[0] = False
    keep[border] = False
    keep &= sizes * grid.voxel_volume >= MIN_VOID_PARTICLES * particle_size**3
    vols = sizes[keep] * grid.voxel_volume
    return VoidStats(count=int(keep.sum()), total_volume_m3=float(vols.sum()),
                     largest_volume_m3=float(vols.max()) if len(vols) else 0.0)


def wall_adaptation(target: CavityTarget, walls: np.ndarray, resto: np.ndarray,
                    particle_size: float) -> float:
    """Fraction of cavity-wall particles (inside the outline, below the contour) that
    have filling within one particle size + half a spacing: each stands for equal area."""
    ix, iy, ok = target.index(walls[:, 0], walls[:, 1])
    # the side walls stand on the outline: take cells within half a particle of it
    near = target.reach_mask(0.5 * particle_size)
    with np.errstate(invalid="ignore"):
        below = walls[:, 2] < target.lid[ix, iy] - 0.5 * particle_size
    in_cav = ok & near[ix, iy] & below
    cav_walls = walls[in_cav]
    if len(cav_walls) == 0:
        return 0.0
    if len(resto) == 0:
        return 0.0
    d, _ = cKDTree(resto).query(cav_walls, distance_upper_bound=1.5 * particle_size)
    return float(np.mean(np.isfinite(d)))


def increment_thickness(points: np.ndarray, particle_size: float) -> float:
    """Vertical thickness of one layer: per particle-size column, top - bottom + one
    particle; the 90th percentile over columns (robust to a stray particle)."""
    if len(points) == 0:
        return 0.0
    col = np.floor(points[:, :2] / particle_size).astype(np.int64)
    _, inv = np.unique(col, axis=0, return_inverse=True)
    inv = inv.ravel()
    top = np.full(inv.max() + 1, -np.inf)
    bot = np.full(inv.max() + 1, np.inf)
    np.maximum.at(top, inv, points[:, 2])
    np.minimum.at(bot, inv, points[:, 2])
    return float(np.percentile(top - bot + particle_size, 90))


def condensation(force_log: np.ndarray | None, area_m2: float,
                 range_pa: tuple[float, float]) -> CondensationStats:
    """force_log: (T, 4) rows of (t s, fx, fy, fz N) of the force on the real instrument.
    Excessive-force events are excursions above the range's top (with hysteresis)."""
    empty = CondensationStats(contact_time_s=0.0, mean_pressure_pa=0.0, peak_pressure_pa=0.0,
                              peak_force_n=0.0, in_range_fraction=0.0, range_pa=range_pa,
                              excessive_events=0)
    if force_log is None or len(force_log) < 2:
        return empty
    log = np.asarray(force_log, dtype=np.float64)
    # On 10 ms means, as the worker's telemetry records them and raises excessive-force
    # events live (force_excursions); a per-step log is averaged the same way.
    t, mean_force = window_means(log[:, 0], log[:, 1:4])
    f = np.linalg.norm(mean_force, axis=1)
    if len(t) < 2:
        return empty
    dt = np.diff(t, append=t[-1] + np.median(np.diff(t)))
    contact = f > CONTACT_FORCE_N
    if not contact.any():
        return empty
    p = f / area_m2
    tc = float(dt[contact].sum())
    in_range = contact & (p >= range_pa[0]) & (p <= range_pa[1])
    events = count_excursions(mean_force, range_pa[1] * area_m2)
    return CondensationStats(
        contact_time_s=tc, mean_pressure_pa=float(np.sum(p[contact] * dt[contact]) / tc),
        peak_pressure_pa=float(p.max()), peak_force_n=float(f.max()),
        in_range_fraction=float(dt[in_range].sum() / tc), range_pa=range_pa,
        excessive_events=events,
    )


def compute_scores(
    *,
    exercise,
    target: CavityTarget,
    particle_size: float,
    wall_positions: np.ndarray,
    positions: np.ndarray,
    kinds: np.ndarray,
    tags: np.ndarray,
    max_increment_m: float,
    condensation_range_pa: tuple[float, float],
    tool_area_m2: float,
    force_log: np.ndarray | None = None,
    time_used_s: float = 0.0,
) -> Scores:
    """All scores of one state. Restoration = FILLING particles plus cured (WALL-kind)
    particles that carry an increment tag (>= 1); the tooth's own walls have tag 0."""
    filling_kind, wall_kind = 1, 2
    kinds = np.asarray(kinds)
    tags = np.asarray(tags)
    resto_mask = (kinds == filling_kind) | ((kinds == wall_kind) & (tags >= 1))
    resto = np.asarray(positions, dtype=np.float64)[resto_mask]
    rtags = tags[resto_mask]
    cured = kinds[resto_mask] == wall_kind

    grid = VoxelGrid(target, particle_size, pad=max(1.5e-3, 4 * particle_size))
    filled, strays = occupancy(grid, resto, particle_size)
    cav_vox = grid.cavity
    vol = target.volume_m3
    fill = float((filled & cav_vox).sum() / max(cav_vox.sum(), 1))
    voids = find_voids(grid, filled, particle_size)
    z = grid.zs[None, None, :]
    over = filled & grid.cav_col[..., None] & (z >= grid.lid[..., None])
    tol_cells = int(np.ceil(exercise.targets.margin_tolerance_m / grid.v))
    near_cav = grid.cav_col
    if tol_cells:
        near_cav = ndimage.binary_dilation(grid.cav_col, iterations=tol_cells)
    overhang = filled & ~near_cav[..., None]
    overfill_v = float(over.sum() * grid.voxel_volume)
    overhang_v = float(overhang.sum() * grid.voxel_volume)
    adapt = wall_adaptation(target, np.asarray(wall_positions, dtype=np.float64), resto,
                            particle_size)

    incs = []
    for k in np.unique(rtags):
        sel = rtags == k
        th = increment_thickness(resto[sel], particle_size)
        incs.append(IncrementScore(number=int(k), particles=int(sel.sum()), thickness_m=th,
                                   exceeds_limit=th > max_increment_m,
                                   cured_fraction=float(cured[sel].mean())))
    cond = condensation(force_log, tool_area_m2, condensation_range_pa)
    n_over = sum(i.exceeds_limit for i in incs)
    min_cured = min((i.cured_fraction for i in incs), default=0.0)

    def item(name: str, value: float, unit: str, crit: Criterion, note: str = "") -> ScoreItem:
        lim = exercise.band(name)
        return ScoreItem(name=name, value=value, unit=unit, criterion=crit,
                         band=lim.grade(value), limits=lim, note=note)

    items = [
        item("fill_fraction", fill, "1", Criterion.ANATOMIC_FORM, "cavity volume occupied"),
        item("void_fraction", voids.total_volume_m3 / vol, "1", Criterion.RADIOGRAPHIC,
             f"{voids.count} enclosed voids"),
        item("overfill_fraction", overfill_v / vol, "1", Criterion.ANATOMIC_FORM,
             "above the occlusal contour"),
        item("overhang_fraction", overhang_v / vol, "1", Criterion.MARGINAL_ADAPTATION,
             "beyond the margin line"),
        item("wall_adaptation", adapt, "1", Criterion.MARGINAL_ADAPTATION,
             "cavity wall in contact with filling"),
        item("increments_over_limit", float(n_over), "count", Criterion.TECHNIQUE,
             f"layers thicker than {max_increment_m * 1e3:.1f} mm"),
        item("excessive_force_events", float(cond.excessive_events), "count", Criterion.TECHNIQUE,
             "instrument pressure above the material's clinical range"),
        item("min_cured_fraction", min_cured, "1", Criterion.RETENTION,
             "least-cured increment"),
        item("time_used_fraction", time_used_s / exercise.time_limit_s, "1", Criterion.TECHNIQUE),
    ]
    order = {Band.PASS: 0, Band.REPAIR: 1, Band.FAIL: 2}
    overall = max((it.band for it in items), key=order.__getitem__)
    return Scores(
        cavity_volume_m3=vol, fill_fraction=min(fill, 1.0), voids=voids,
        overfill_volume_m3=overfill_v, overhang_volume_m3=overhang_v, stray_particles=strays,
        wall_adaptation=adapt, increments=incs, increments_over_limit=n_over,
        increment_limit_m=max_increment_m, condensation=cond, time_used_s=time_used_s,
        time_limit_s=exercise.time_limit_s, items=items, overall=overall,
    )
