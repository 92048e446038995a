"""Every score on known states: perfectly filled, half filled, planted void, overfilled."""

from __future__ import annotations

import numpy as np
import pytest
from fillsim.schemas.scores import Band, BandLimits
from fillsim.server.exercise.scoring import compute_scores


def score(b, pts, tags=None, kinds=None, force_log=None, time_used=0.0, area=1e-6):
    n = len(pts)
    return compute_scores(
        exercise=b.exercise, target=b.target, particle_size=b.particle_size,
        wall_positions=b.wall_positions, positions=pts,
        kinds=np.ones(n, int) if kinds is None else kinds,
        tags=np.ones(n, int) if tags is None else tags,
        max_increment_m=b.material.max_increment_m,
        condensation_range_pa=tuple(b.material.condensation_pressure_pa), tool_area_m2=area,
        force_log=force_log, time_used_s=time_used)


@pytest.mark.parametrize("name", ["box_practice", "class1_molar", "class2_mo_matrix"])
def test_perfect_fill(name, built, lattice):
    b = built(name)
    d = b.particle_size
    pts = lattice(b.target, d)
    s = score(b, pts)
    # the lattice holds n d^3 of material; the cavity is V: fill is their ratio (<= 1)
    expect = min(1.0, len(pts) * d**3 / b.target.volume_m3)
    assert s.fill_fraction == pytest.approx(expect, abs=0.04)
    assert s.fill_fraction >= 0.93
    assert s.voids.count == 0
    assert s.overhang_volume_m3 < 0.01 * b.target.volume_m3
    assert s.overfill_volume_m3 < 0.06 * b.target.volume_m3
    assert s.wall_adaptation >= 0.95
    assert s.item("fill_fraction").band in (Band.PASS, Band.REPAIR)


def test_half_filled_box(built, lattice):
    b = built("box_practice")
    d = b.particle_size
    z_mid = 3.5e-3 + 1.25e-3
    pts = lattice(b.target, d, z_max=z_mid)
    s = score(b, pts)
    assert s.fill_fraction == pytest.approx(len(pts) * d**3 / b.target.volume_m3, abs=0.03)
    assert 0.4 < s.fill_fraction < 0.55  # about half the depth of a box = half its volume
    assert s.voids.count == 0 and s.overfill_volume_m3 == 0.0
    # floor (16 mm^2) and the lower half of the walls (20 of 40 mm^2) are covered
    assert 0.55 < s.wall_adaptation < 0.9
    assert s.item("fill_fraction").band is Band.FAIL


def test_planted_void(built, lattice):
    b = built("box_practice")
    d = b.particle_size
    pts = lattice(b.target, d)
    centre = np.array([0.0, 0.0, 4.75e-3])
    radius = 0.6e-3
    pts = pts[np.linalg.norm(pts - centre, axis=1) > radius]
    s = score(b, pts)
    assert s.voids.count == 1
    lo = 4 / 3 * np.pi * (radius - d) ** 3
    hi = 4 / 3 * np.pi * (radius + 0.5 * d) ** 3
    assert lo <= s.voids.total_volume_m3 <= hi
    assert s.item("void_fraction").band is not Band.PASS


def test_overfilled_and_overhang(built, lattice):
    b = built("box_practice")
    d = b.particle_size
    pts = lattice(b.target, d)
    # a 4 x 4 mm slab 0.5 mm thick on top of the cavity: 8 mm^3 overfill
    xs = np.arange(-2e-3, 2e-3 - 1e-9, d) + d / 2
    zs = 6.0e-3 + np.arange(0.5e-3 / d - 1e-9) * d + d / 2
    slab = np.stack(np.meshgrid(xs, xs, zs, indexing="ij"), -1).reshape(-1, 3)
    # and flash over the margin: 1 mm beyond the +x margin, one layer
    fx = np.arange(2.3e-3, 3.3e-3, d) + d / 2
    flash = np.stack(np.meshgrid(fx, xs, [6.0e-3 + d / 2], indexing="ij"), -1).reshape(-1, 3)
    s = score(b, np.concatenate([pts, slab, flash]))
    slab_v = len(slab) * d**3
    assert s.overfill_volume_m3 == pytest.approx(slab_v, rel=0.35)
    assert s.overhang_volume_m3 == pytest.approx(len(flash) * d**3, rel=0.6)
    assert s.item("overfill_fraction").band is Band.FAIL
    assert s.item("overhang_fraction").band is not Band.PASS


def test_increments_thickness_and_cure(built, lattice):
    b = built("box_practice")
    d = b.particle_size
    pts = lattice(b.target, d)
    # two layers split at 1 mm above the floor: 1 mm and 1.5 mm thick, first one cured
    first = pts[:, 2] < 3.5e-3 + 1.0e-3
    tags = np.where(first, 1, 2)
    kinds = np.where(first, 2, 1)  # cured increment is WALL kind
    s = score(b, pts, tags=tags, kinds=kinds)
    th = {i.number: i.thickness_m for i in s.increments}
    assert th[1] == pytest.approx(1.0e-3, abs=d)
    assert th[2] == pytest.approx(1.5e-3, abs=d)
    assert s.increments_over_limit == 0
    cured = {i.number: i.cured_fraction for i in s.increments}
    assert cured == {1: 1.0, 2: 0.0}
    assert s.item("min_cured_fraction").band is Band.FAIL
    # one bulk layer of 2.5 mm exceeds the 2 mm rule of a conventional composite
    s1 = score(b, pts)
    assert s1.increments_over_limit == 1


def test_condensation_against_clinical_range(built, lattice):
    b = built("box_practice")
    lo, hi = b.material.condensation_pressure_pa
    area = 1e-6
    t = np.arange(0, 1.0, 0.01)
    f = np.where(t < 0.5, 0.5 * (lo + hi) * area, 0.0)  # in range for half a second
    f[70:75] = 2 * hi * area  # one excessive push
    f[85:88] = 2 * hi * area  # and another
    log = np.stack([t, np.zeros_like(t), np.zeros_like(t), -f], 1)
    s = score(b, lattice(b.target, b.particle_size), force_log=log, area=area)
    c = s.condensation
    assert c.excessive_events == 2
    assert c.contact_time_s == pytest.approx(0.58, abs=0.011)
    assert c.in_range_fraction == pytest.approx(0.5 / 0.58, abs=0.03)
    assert c.peak_pressure_pa == pytest.approx(2 * hi)
    assert s.item("excessive_force_events").band is Band.REPAIR  # default: <= 3 events


def test_time_and_bands(built, lattice):
    b = built("box_practice")
    s = score(b, np.zeros((0, 3)), time_used=1.1 * b.exercise.time_limit_s)
    assert s.fill_fraction == 0.0 and s.item("time_used_fraction").band is Band.REPAIR
    assert s.overall is Band.FAIL
    lim = BandLimits(pass_at=0.1, repair_at=0.2, higher_is_better=False)
    assert [lim.grade(v) for v in (0.05, 0.15, 0.3)] == [Band.PASS, Band.REPAIR, Band.FAIL]
    with pytest.raises(ValueError):
        BandLimits(pass_at=0.9, repair_at=0.95, higher_is_better=True)


def test_per_step_force_spikes_are_judged_on_10_ms_means(built, lattice):
    """A 1 kHz log of SPH-like contact force: a steady in-range press with a single-step
    spike to 4x the limit every 10 ms is one steady press, not 50 excessive pushes; a
    sustained push over the limit that flickers around it counts once."""
    b = built("box_practice")
    lo, hi = b.material.condensation_pressure_pa
    area = 1e-6
    t = np.arange(0, 1.0, 0.001)
    f = np.full_like(t, 0.5 * (lo + hi) * area)
    f[::10] = 4 * hi * area  # one tick in ten spikes
    f[t >= 0.5] = 0.0
    mean_f = 0.9 * 0.5 * (lo + hi) * area + 0.1 * 4 * hi * area
    assert mean_f < hi * area  # the mean stays in range
    log = np.stack([t, np.zeros_like(t), np.zeros_like(t), -f], 1)
    c = score(b, lattice(b.target, b.particle_size), force_log=log, area=area).condensation
    assert c.excessive_events == 0
    assert c.peak_force_n == pytest.approx(mean_f, rel=1e-6)
    assert c.contact_time_s == pytest.approx(0.5, abs=0.011)

    g = np.where((t > 0.2) & (t < 0.6), 1.1 * hi * area, 0.0)
    g[(t > 0.3) & (t < 0.32)] = 0.95 * hi * area  # dips under the limit, not under 0.8 of it
    g[(t > 0.7) & (t < 0.8)] = 1.5 * hi * area  # a second, separate push
    log = np.stack([t, np.zeros_like(t), np.zeros_like(t), -g], 1)
    c = score(b, lattice(b.target, b.particle_size), force_log=log, area=area).condensation
    assert c.excessive_events == 2
