"""The CPU solver's choice of host threads (server/solver/host_threads.py, issue 2).

Unless told how many, a CPU solver times its steps on one host thread and on all, in
turns, and steps at the faster width in between. The choice may change the time of a
step, never its results: each particle's sums stay in one thread at any width.
"""

from __future__ import annotations

import numpy as np
import pytest
from fillsim.server.solver import BatchedSolver
from fillsim.server.solver.builders import paper_scene, paper_tool_path
from fillsim.server.solver.host_threads import HostThreadChooser
from solver_testkit import hold_back_partner_threads

FIELDS = ("positions", "velocities", "kinds", "bonded", "touching_wall", "tool_force",
          "tool_torque", "bond_overflows")


def _feed(chooser: HostThreadChooser, cost: dict[int, float], steps: int) -> list[int]:
    """Runs `steps` steps of the given cost per width; the widths they ran at."""
    used = []
    for _ in range(steps):
        w = chooser.width()
        used.append(w)
        chooser.record(w, cost[w])
    return used


def test_a_trial_runs_both_widths_in_turns_then_the_faster_alone() -> None:
    chooser = HostThreadChooser(2, turn_steps=3, turns=2, first_run_steps=5)
    used = _feed(chooser, {2: 1.0e-3, 1: 1.6e-3}, 12 + 5)
    assert used[:12] == [2, 2, 2, 1, 1, 1] * 2
    assert used[12:] == [2] * 5 and chooser.chosen == 2 and chooser.trials == 1
    # the next trial, in which one thread became faster (a busy second core)
    used = _feed(chooser, {2: 3.0e-3, 1: 1.6e-3}, 12 + 5)
    assert used[:12] == [2, 2, 2, 1, 1, 1] * 2
    assert used[12:] == [1] * 5 and chooser.chosen == 1 and chooser.trials == 2
    assert chooser.steps == {2: 17, 1: 17}


def test_runs_double_while_the_winner_holds_and_shrink_when_it_changes() -> None:
    chooser = HostThreadChooser(2, turn_steps=2, turns=1, first_run_steps=3, max_run_steps=10)
    runs = []
    for cost in [{2: 1e-3, 1: 2e-3}] * 4 + [{2: 3e-3, 1: 2e-3}]:
        used = _feed(chooser, cost, 4)  # a trial
        assert used == [2, 2, 1, 1]
        runs.append((chooser.chosen, chooser.run_length))
        assert _feed(chooser, cost, chooser.run_length) == [chooser.chosen] * chooser.run_length
    assert runs == [(2, 3), (2, 6), (2, 10), (2, 10), (1, 3)]


def test_within_the_margin_one_thread_wins() -> None:
    # it leaves a core to the hub and the haptic loop at (almost) no cost
    chooser = HostThreadChooser(4, turn_steps=2, turns=2, first_run_steps=3, margin=0.05)
    _feed(chooser, {4: 0.97e-3, 1: 1.0e-3}, 8)
    assert chooser.chosen == 1
    _feed(chooser, {4: 0.9e-3, 1: 1.0e-3}, 3 + 8)
    assert chooser.chosen == 4


def test_a_turns_first_step_is_not_counted() -> None:
    # after a step on one thread the second core may sleep: waking it is the switch's cost.
    # Counted, the first steps (10 ms) would put the wide median at 5.5 ms, over 1.2 ms.
    chooser = HostThreadChooser(2, turn_steps=2, turns=3)
    for k in range(12):
        w = chooser.width()
        first = k % 2 == 0
        chooser.record(w, (10e-3 if first else 1e-3) if w == 2 else 1.2e-3)
    assert chooser.chosen == 2


def test_a_run_that_gets_slower_tries_both_again_at_once() -> None:
    chooser = HostThreadChooser(2, turn_steps=2, turns=1, first_run_steps=100, slower=1.5)
    _feed(chooser, {2: 1e-3, 1: 2e-3}, 4)
    assert chooser.chosen == 2
    assert _feed(chooser, {2: 1.4e-3, 1: 2e-3}, 12) == [2] * 12  # within 1.5x: runs on
    # the wide steps now take 3 ms: after four such steps, a trial (one thread wins it)
    used = _feed(chooser, {2: 3e-3, 1: 2e-3}, 4 + 4 + 3)
    assert used == [2] * 4 + [2, 2, 1, 1] + [1, 1, 1]
    assert chooser.chosen == 1 and chooser.trials == 2


def test_a_run_slower_than_the_trials_loser_tries_both_again() -> None:
    # two threads won at 1.0 ms against one thread's 1.3 ms; at 1.4 ms (under 1.5x their
    # own trial) they are slower than one thread was: worth another trial
    chooser = HostThreadChooser(2, turn_steps=2, turns=1, first_run_steps=100, slower=1.5)
    _feed(chooser, {2: 1.0e-3, 1: 1.3e-3}, 4)
    assert chooser.chosen == 2
    assert _feed(chooser, {2: 1.2e-3, 1: 1.3e-3}, 8) == [2] * 8
    assert _feed(chooser, {2: 1.4e-3, 1: 1.3e-3}, 4 + 4) == [2] * 4 + [2, 2, 1, 1]
    assert chooser.chosen == 1 and chooser.trials == 2


def test_a_new_layout_starts_a_new_trial() -> None:
    chooser = HostThreadChooser(2, turn_steps=2, turns=1, first_run_steps=50)
    _feed(chooser, {2: 3e-3, 1: 1e-3}, 4 + 10)
    assert chooser.chosen == 1
    chooser.restart()
    assert chooser.width() == 2 and chooser.run_length == 0
    assert _feed(chooser, {2: 1e-3, 1: 3e-3}, 4) == [2, 2, 1, 1]
    assert chooser.chosen == 2 and chooser.run_length == 50


@pytest.mark.parametrize("bad", [dict(wide=1), dict(wide=2, turn_steps=1),
                                 dict(wide=2, turns=0), dict(wide=2, first_run_steps=0),
                                 dict(wide=2, first_run_steps=8, max_run_steps=4),
                                 dict(wide=2, margin=-0.1), dict(wide=2, slower=1.0)])
def test_a_chooser_refuses_settings_it_cannot_work_with(bad: dict) -> None:
    with pytest.raises(ValueError, match="wide >= 2"):
        HostThreadChooser(**bad)


def _cpu_only(device: str) -> None:
    # host threads are a CPU solver's: a GPU run of the suite skips these (its CPU device
    # may not even compile kernels there)
    if device != "cpu":
        pytest.skip("host threads are chosen on Warp's CPU device only")


def _run(scene_blocks: bool, steps: int, cpu_threads: int | None = None,
         chooser: HostThreadChooser | None = None, late_partner_s: float = 0.0):
    """A paper scene stirred by the tool; the states after each step. late_partner_s:
    every host thread but the first starts its launches this much later."""
    spec, geo = paper_scene()
    # 3 substeps a step: the bond lists' parity alternates from step to step
    solver = BatchedSolver(dt=4e-5, substeps=3, device="cpu", scene_blocks=scene_blocks,
                           cpu_threads=cpu_threads)
    if chooser is not None:
        solver._chooser = chooser
    if late_partner_s > 0.0:
        hold_back_partner_threads(solver, late_partner_s)
    sid = solver.add_scene(spec)
    states = []
    for k in range(steps):
        solver.set_tool_pose(sid, paper_tool_path(geo, k, period=60), (0.0, 0.0, 0.0, 1.0))
        solver.step()
        states.append(solver.read()[sid])
    return states, solver


@pytest.mark.parametrize("scene_blocks", [True, False], ids=["scene-blocks", "launches"])
def test_switching_host_threads_mid_run_keeps_the_bits(scene_blocks: bool, device: str) -> None:
    _cpu_only(device)
    # short trials and runs: the width changes every few steps (both bond parities at
    # both widths), and each step equals the one-thread run's bit for bit
    one, _ = _run(scene_blocks, 16, cpu_threads=1)
    chooser = HostThreadChooser(2, turn_steps=2, turns=1, first_run_steps=1,
                                max_run_steps=1)
    switching, solver = _run(scene_blocks, 16, chooser=chooser)
    assert solver._host_share(2) == 2  # the layout does use two threads when asked
    assert chooser.steps[1] >= 6 and chooser.steps[2] >= 6
    assert np.linalg.norm(one[-1].tool_force) > 0.0 and one[-1].bonded.any()
    for k, (a, b) in enumerate(zip(one, switching, strict=True)):
        for name in FIELDS:
            assert np.array_equal(getattr(a, name), getattr(b, name)), (k, name)


def test_a_slow_partner_thread_makes_the_solver_step_on_one(device: str) -> None:
    _cpu_only(device)
    # the second host thread starts every step 20 ms late (a core busy with other work):
    # a paper step takes a few ms on one thread, so the trial finds one thread faster and
    # the solver runs on it; told to use two, it would keep waiting
    _, solver = _run(True, 30, late_partner_s=0.02)
    assert solver._chooser.trials == 1  # 16 steps: 2 turns of 4 at each width
    assert solver._chooser.chosen == 1 and solver.host_threads == 1
    _, fixed = _run(True, 2, cpu_threads=2)
    assert fixed._chooser is None and fixed.host_threads == 2
