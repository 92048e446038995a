"""The neighbour search misses no pair (issue 2: Verlet lists, fast particles, grid sort).

The launch path's machinery (scene blocks give its bits: test_scene_blocks.py). Between
epochs the grid keeps every particle at its epoch position and is sorted only when
a scene rebuilds its lists; fast particles (moved over half the skin) are found through the
scene's fast bits, everyone else through lists or the epoch grid. These tests hold that
machinery to what it must equal: the eqn 6 density summed over all pairs by brute force,
and the same run with the grid sorted every substep.
"""

from __future__ import annotations

import numpy as np
import pytest
from fillsim.server.solver import BatchedSolver, Kind, batched
from fillsim.server.solver.builders import paper_scene, paper_tool_path

IDENTITY = (0.0, 0.0, 0.0, 1.0)

# The paper scene (2 940 slots) in both ways of finding fast particles: its epoch grid and
# fast bits, and as a large scene would (current grid sorted whenever it has fast ones).
GRID_MODES = pytest.mark.parametrize("epoch_grid", [True, False],
                                     ids=["epoch-grid", "current-grid"])


@pytest.fixture
def grid_mode(request, monkeypatch):
    def use(epoch_grid: bool) -> None:
        if not epoch_grid:
            monkeypatch.setattr(batched, "EPOCH_GRID_MAX_SLOTS", 1000)
    return use


def _poly6_density(x: np.ndarray, mass: np.ndarray, h: float) -> np.ndarray:
    """Eqn 6 over all pairs (self included), float64: 315 / (64 pi h^9) sum m (h^2 - r^2)^3."""
    x = x.astype(np.float64)
    rho = np.zeros(len(x))
    for lo in range(0, len(x), 512):
        d2 = ((x[lo : lo + 512, None, :] - x[None, :, :]) ** 2).sum(axis=2)
        w = np.clip(h * h - d2, 0.0, None)
        rho[lo : lo + 512] = (w**3 * mass[None, :]).sum(axis=1)
    return rho * 315.0 / (64.0 * np.pi * h**9)


def _substep_by_ops(solver: BatchedSolver, inspect) -> None:
    """One substep op by op (as the profile does): inspect(solver) right after the density
    pass, when x and rho are what that pass used."""
    solver._upload_poses()
    parity = solver._substeps_done % 2
    ops = solver._ops_for(parity, solver._step_width())
    keys, sort, density, forces, finish = ops
    keys()
    if hasattr(inspect, "before_sort"):
        inspect.before_sort(solver)
    sort()
    density()
    inspect.after_density(solver)
    forces()
    if hasattr(inspect, "after_forces"):
        inspect.after_forces(solver)
    finish()
    solver._substeps_done += 1
    for sc in solver._scenes.values():
        sc.pose_from[:] = sc.pose_to
    solver._poses_dirty = True


def _stir(solver: BatchedSolver, sid: int, geo: dict, inspect, steps: int,
          warm_up: int = 40) -> None:
    """The bench's stirring (a revolution in 400 steps): the tool outruns its lists' skin
    within a few substeps, so its particles and a few splashes are fast most of the time.
    After warm_up steps, each substep op by op, inspected (_substep_by_ops)."""
    for k in range(steps):
        solver.set_tool_pose(sid, paper_tool_path(geo, k), IDENTITY)
        if k < warm_up:
            solver.step()
        else:
            _substep_by_ops(solver, inspect)


class _DensityCheck:
    def __init__(self, sid: int, h: float) -> None:
        self.sid, self.h = sid, h
        self.worst = 0.0
        self.checked = self.with_fast = self.sorted = 0

    def before_sort(self, solver: BatchedSolver) -> None:
        self.sort_now = int(solver._scratch("sort_now", solver._substeps_done).numpy()[0])
        self.sorted += self.sort_now

    def after_density(self, solver: BatchedSolver) -> None:
        got = solver.read_arrays(self.sid, "x", "rho", "mass", "kind", "fast")
        used = got["kind"] != 0
        want = _poly6_density(got["x"][used], got["mass"][used], self.h)
        err = np.abs(got["rho"][used] - want) / want
        self.worst = max(self.worst, float(err.max()))
        self.checked += 1
        # fast particles outside a rebuild: the lists alone would miss pairs
        self.with_fast += int(got["fast"].any())


@GRID_MODES
def test_density_equals_the_all_pairs_sum_with_fast_particles(device: str, grid_mode,
                                                              epoch_grid: bool) -> None:
    grid_mode(epoch_grid)
    spec, geo = paper_scene()
    h = float(spec.h)
    solver = BatchedSolver(dt=4e-5, substeps=1, device=device, use_graph=False,
                           scene_blocks=False)  # the launch path, op by op
    sid = solver.add_scene(spec)
    check = _DensityCheck(sid, h)
    _stir(solver, sid, geo, check, 120)
    assert check.checked == 80
    assert check.with_fast > 40, check.with_fast  # the fast-particle paths were exercised
    if epoch_grid:
        assert check.sorted < check.checked / 2, check.sorted  # sorted at rebuilds only
    else:
        assert check.sorted == check.checked  # the tool is fast: sorted every substep
    assert check.worst < 2e-5, check.worst  # float32 sums of ~40 terms: no pair missed


class _ForceCheck:
    """Eqns 4 and 5 summed over all pairs (float64) against each particle's acceleration
    from the forces pass (no adhesion in this scene: K_a = 0), right after it."""

    def __init__(self, solver: BatchedSolver, sid: int, spec) -> None:
        sc = solver._scenes[sid]
        self.sid, self.h = sid, float(spec.h)
        self.r_search = max(self.h, float(spec.adhesion_b))
        self.c_spiky, self.c_visc = sc.consts.spiky_grad, sc.consts.visc_lap
        self.gravity = np.asarray(spec.gravity)
        self.worst = 0.0
        self.checked = self.fast_checked = 0

    def after_density(self, solver: BatchedSolver) -> None:
        # what the forces pass reads: this substep's positions, velocities and pressures
        self.state = solver.read_arrays(self.sid, "x", "v", "kind", "pressure", "volume",
                                        "viscosity", "rho", "fast")

    def after_forces(self, solver: BatchedSolver) -> None:
        st = self.state
        accel = solver.read_arrays(self.sid, "accel")["accel"].astype(np.float64)
        kind = st["kind"]
        used = np.nonzero(kind != 0)[0]
        moving = used[(kind[used] == Kind.FILLING) | (kind[used] == Kind.TOOL)]
        x, v = st["x"].astype(np.float64), st["v"].astype(np.float64)
        pr, vol, mu = (st[k].astype(np.float64) for k in ("pressure", "volume", "viscosity"))
        scale = 0.0
        err = np.zeros(len(moving))
        for n, i in enumerate(moving):
            d = x[i] - x[used]
            r = np.sqrt((d * d).sum(axis=1))
            pair = (r < self.r_search) & (r > 0.0)
            if kind[i] == Kind.TOOL:
                pair &= kind[used] != Kind.TOOL
            j = used[pair]
            rj, e = r[pair], d[pair] / r[pair, None]
            hr = np.clip(self.h - rj, 0.0, None)
            f = ((0.5 * (pr[i] + pr[j]) * vol[j] * self.c_spiky * hr * hr)[:, None] * e
                 + (0.5 * (mu[i] + mu[j]) * vol[j] * self.c_visc * hr)[:, None]
                 * (v[j] - v[i])).sum(axis=0)
            want = f / st["rho"][i] + (self.gravity if kind[i] == Kind.FILLING else 0.0)
            err[n] = np.abs(accel[i] - want).max()
            scale = max(scale, float(np.abs(want).max()))
        self.worst = max(self.worst, float(err.max()) / scale)
        self.checked += 1
        self.fast_checked += int(st["fast"][moving].sum())


@GRID_MODES
def test_forces_equal_the_all_pairs_sum_with_fast_particles(device: str, grid_mode,
                                                             epoch_grid: bool) -> None:
    # Fast particles take their forces from what their density pass's walk recorded (a
    # small scene) or walk the grid again (a large one); either way every pair within
    # reach counts once, as for everyone else.
    grid_mode(epoch_grid)
    spec, geo = paper_scene()
    spec.k_adhesion[:] = 0.0  # eqns 4 and 5 only: bonds are not in the reference
    solver = BatchedSolver(dt=4e-5, substeps=1, device=device, use_graph=False,
                           scene_blocks=False)
    sid = solver.add_scene(spec)
    check = _ForceCheck(solver, sid, spec)
    _stir(solver, sid, geo, check, 70)
    assert check.checked == 30
    assert check.fast_checked > 300, check.fast_checked  # the fast paths were exercised
    assert check.worst < 1e-4, check.worst  # float32 sums: no pair missed or doubled


def test_sorting_the_grid_every_substep_gives_the_same_bytes(device: str) -> None:
    # The grid of a scene that does not rebuild holds its particles at their epoch
    # positions whenever the sort runs, so sorting every substep (sort_now forced) must
    # change nothing: the walks visit the same particles in the same order.
    snaps = []
    for force_sort in (False, True):
        spec, geo = paper_scene()
        solver = BatchedSolver(dt=4e-5, substeps=1, device=device, scene_blocks=False)
        sid = solver.add_scene(spec)
        for k in range(150):
            if force_sort:
                solver._scratch_next("sort_now").fill_(1)
            solver.set_tool_pose(sid, paper_tool_path(geo, k), IDENTITY)
            solver.step()
        st = solver.read()[sid]
        assert st.bonded.any() and np.linalg.norm(st.tool_force) > 0.0
        snaps.append(b"".join(np.ascontiguousarray(a).tobytes() for a in (
            st.positions, st.velocities, st.bonded, st.tool_force, st.tool_torque)))
    assert snaps[0] == snaps[1]


def test_scenes_of_both_grid_modes_batched_equal_alone(device: str, monkeypatch) -> None:
    # A small paper scene (epoch grid) beside two full ones treated as large scenes (current
    # grid, sorted every substep as their tools are fast): the sorts they ask for must leave
    # the small scene's grid, and so its results, as when it runs alone.
    monkeypatch.setattr(batched, "EPOCH_GRID_MAX_SLOTS", 2000)

    def run(with_others: bool) -> bytes:
        solver = BatchedSolver(dt=4e-5, substeps=2, device=device, scene_blocks=False)
        others = []
        if with_others:
            others.append(solver.add_scene(paper_scene()[0]))
        spec, geo = paper_scene(n_fill=(8, 8, 6))
        assert len(spec.kinds) <= 2000
        sid = solver.add_scene(spec)
        if with_others:
            others.append(solver.add_scene(paper_scene()[0]))
        big_geo = paper_scene()[1]
        for k in range(80):
            solver.set_tool_pose(sid, paper_tool_path(geo, k), IDENTITY)
            for j, other in enumerate(others):
                solver.set_tool_pose(other, paper_tool_path(big_geo, k + 37 * j), IDENTITY)
            solver.step()
        st = solver.read()[sid]
        assert st.bonded.any()
        return b"".join(np.ascontiguousarray(a).tobytes() for a in (
            st.positions, st.velocities, st.bonded, st.tool_force))

    assert run(False) == run(True)
