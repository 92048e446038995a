"""Unit tests of the client's parts: coupling bound, local contact model, passivity guard,
watchdog, clamps, inbox checks, trajectories, recording and replay, device adapters."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from fillsim.client.contact import ContactModel, Proxy
from fillsim.client.coupling import CouplingGains, UnsafeCoupling, check_gains
from fillsim.client.devices import DeviceUnavailable, make_device
from fillsim.client.devices.sim import SimulatedHand
from fillsim.client.inbox import Inbox, seq_newer
from fillsim.client.passivity import PassivityGuard
from fillsim.client.recording import PoseRecorder, load_recording
from fillsim.client.safety import Watchdog, WatchdogConfig, clamp_force
from fillsim.client.standin import BAD_KINDS, corrupt
from fillsim.client.timing import LoopStats
from fillsim.client.trajectory import builtin_trajectories, load_trajectory
from fillsim.schemas import wire

T = 0.001


# ---------------------------------------------------------------- coupling bound


def test_default_gains_pass_at_1khz_and_fail_at_100hz():
    check_gains(CouplingGains(), 1000.0)
    with pytest.raises(UnsafeCoupling, match="lower K below"):
        check_gains(CouplingGains(), 100.0)


def test_stiff_underdamped_coupling_is_refused_with_numbers():
    with pytest.raises(UnsafeCoupling) as err:
        check_gains(CouplingGains(stiffness=5000.0, damping=0.5), 1000.0)
    assert "5000" in str(err.value) and "K*T/2" in str(err.value)


def test_device_damping_counts_and_device_stiffness_limit_applies():
    gains = CouplingGains(stiffness=5000.0, damping=0.5)
    check_gains(gains, 1000.0, device_damping=5.0)
    with pytest.raises(UnsafeCoupling, match="stiffer than this device"):
        check_gains(gains, 1000.0, device_damping=5.0, device_max_stiffness=1000.0)
    for bad in (CouplingGains(stiffness=-1.0), CouplingGains(damping=math.nan)):
        with pytest.raises(UnsafeCoupling):
            check_gains(bad, 1000.0)


# ---------------------------------------------------------------- contact model and proxy


def wall_model(k: float, depth: float) -> ContactModel:
    """Server's answer for a tool `depth` into a wall at z=0 (origin at the tool)."""
    return ContactModel(force=np.array([0, 0, k * max(depth, 0.0)]),
                        normal=np.array([0.0, 0.0, 1.0]), stiffness=k, penetration=depth,
                        origin=np.array([0.0, 0.0, -depth]))


def test_series_stiffness_is_capped_by_the_coupling():
    k_c, k_wall = 1000.0, 1e6
    model = wall_model(k_wall, 0.0)
    x_p, f = model.solve(np.array([0.0, 0.0, -0.002]), k_c)
    expected = k_c * k_wall / (k_c + k_wall) * 0.002
    assert f[2] == pytest.approx(expected, rel=1e-6)
    assert f[2] < k_c * 0.002
    assert x_p[2] > -0.002  # the proxy stays near the surface, outside the device


def test_gap_out_of_contact_meets_the_surface_where_it_is():
    model = wall_model(3000.0, -0.003)  # tool at z = 3 mm, the wall surface at z = 0
    for z in (0.0025, 0.001, 0.0):  # still above the wall: no force
        _, f = model.solve(np.array([0.0, 0.0, z]), 1000.0)
        assert f[2] == 0.0
    _, f = model.solve(np.array([0.0, 0.0, -0.001]), 1000.0)  # 1 mm into the wall
    assert f[2] == pytest.approx(1000.0 * 3000.0 / 4000.0 * 0.001)


def test_no_contact_model_holds_the_server_force_and_free_is_transparent():
    free = ContactModel.free()
    x = np.array([0.01, 0.02, 0.03])
    x_p, f = free.solve(x, 1000.0)
    assert np.allclose(x_p, x) and not f.any()


def test_new_updates_blend_without_a_jump():
    proxy = Proxy(1000.0, 1.0, T, blend_max_s=0.01)
    x = np.array([0.0, 0.0, -0.001])
    proxy.set_model(wall_model(3000.0, 0.0), 0.01)
    forces = []
    for _ in range(30):
        forces.append(proxy.step(x)[1][2])
    steps = np.abs(np.diff(forces))
    assert max(steps) < 0.25 * max(forces)  # ramped over ~10 ticks, not one step


# ---------------------------------------------------------------- passivity guard


def _run_active_damper(guarded: bool) -> float:
    """A negative damper (F = +b v: pushes along the motion) is active; the guard stops it."""
    guard = PassivityGuard(T)
    x = np.zeros(3)
    v_hand = np.array([0.0, 0.0, 0.05])
    lowest = 0.0
    for i in range(500):
        x = x + v_hand * T * math.sin(i * 0.02)
        v = guard.observe(x)
        f = 2.0 * v
        if guarded:
            f = guard.control(f, v, compliance=0.0)
        guard.commit(f)
        lowest = min(lowest, guard.energy)
    return lowest


def test_passivity_controller_keeps_the_observed_energy_from_going_negative():
    assert _run_active_damper(guarded=False) < -1e-4
    assert _run_active_damper(guarded=True) > -2e-5  # at most one tick's worth


def test_force_ramping_in_on_a_hand_inside_the_wall_cannot_push_energy_out():
    """After a watchdog outage the force ramps in while the hand is 2 mm deep; the hand
    then withdraws. It never put that energy in, so the guard must not hand it out."""
    guard = PassivityGuard(T)
    x = np.array([0.0, 0.0, -0.002])
    out = 0.0
    for i in range(800):
        gain = min(1.0, i / 500)
        x = x + np.array([0.0, 0.0, 0.005 * T]) if i > 100 else x
        v = guard.observe(x)
        f = gain * np.array([0.0, 0.0, 1000.0 * max(0.0, -x[2])])
        f = guard.control(f, v, compliance=1e-3)
        guard.commit(f)
        out = min(out, guard.energy)
    assert out > -2e-5


def test_passivity_observer_credit_is_capped():
    guard = PassivityGuard(T, margin_j=1e-4)
    guard.energy = 1.0
    guard.control(np.zeros(3), np.zeros(3), compliance=0.0)
    assert guard.energy == pytest.approx(1e-4)


# ---------------------------------------------------------------- safety


def test_clamp_keeps_direction_and_refuses_nonfinite():
    f, clamped, bad = clamp_force(np.array([30.0, 40.0, 0.0]), 5.0)
    assert clamped and not bad and np.allclose(f, [3.0, 4.0, 0.0])
    for value in (math.nan, math.inf, -math.inf):
        f, _, bad = clamp_force(np.array([1.0, value, 0.0]), 5.0)
        assert bad and not f.any()


def test_watchdog_ramps_out_within_20ms_and_back_in():
    cfg = WatchdogConfig(timeout_s=0.05, ramp_out_s=0.015, ramp_in_s=0.1, fresh_updates=3)
    wd = Watchdog(cfg, T)
    for _ in range(200):
        wd.update(0.0, True)
    assert wd.gain == 1.0 and wd.state == "ok"
    t_zero = None
    for i in range(100):
        age = 0.01 + i * T
        wd.update(age, False)
        if wd.gain == 0.0 and t_zero is None:
            t_zero = age
    assert t_zero is not None and t_zero <= 0.05 + 0.020
    assert wd.trips == 1 and wd.tripped
    gains = [wd.update(0.0, True) for _ in range(150)]
    assert gains[1] == 0.0  # waits for a few fresh updates
    assert gains[-1] == 1.0 and np.all(np.diff(gains) <= T / 0.1 + 1e-12)
    assert wd.recoveries == 1
    with pytest.raises(ValueError):
        Watchdog(WatchdogConfig(ramp_out_s=0.05), T)


def test_watchdog_ramp_uses_wall_time_when_ticks_are_missed():
    wd = Watchdog(WatchdogConfig(), T)
    for _ in range(600):
        wd.update(0.0, True)
    wd.update(0.06, False, dt_s=0.02)  # one late tick, 20 ms after the last
    assert wd.gain == 0.0


# ---------------------------------------------------------------- inbox


def _force(answers: int, **kw) -> bytes:
    return wire.encode_force(1, answers, 123, kw.pop("force", (0.0, 0.0, 1.0)), **kw)


def test_inbox_refuses_and_counts_each_kind_of_bad_message():
    inbox = Inbox()
    good = _force(10)
    assert inbox.check(good, last_sent_seq=10) is not None
    for kind in BAD_KINDS:
        assert inbox.check(corrupt(_force(11), kind), last_sent_seq=11) is None
    assert inbox.check(_force(11), last_sent_seq=10) is None  # a pose never sent
    assert inbox.check(_force(9), last_sent_seq=12) is None  # older than the last applied
    assert inbox.check(_force(12, stiffness=-5.0), last_sent_seq=12) is None
    assert inbox.check(_force(12, stiffness=100.0, contact_normal=(0, 0, 3.0)), 12) is None
    refused = _force(12, flags=wire.FORCE_REFUSED)
    assert inbox.check(refused, last_sent_seq=12) is None and inbox.server_refusals == 1
    assert dict(inbox.refused) == {
        "bad_version": 1, "truncated": 1, "non_finite": 1, "bad_magic": 1,
        "implausible_force": 1, "unknown_seq": 1, "out_of_order": 1, "bad_model": 1,
        "bad_normal": 1}


def test_seq_comparison_wraps():
    assert seq_newer(1, 0xFFFFFFFF) and not seq_newer(0xFFFFFFFF, 1) and not seq_newer(5, 5)


def test_corrupt_nan_hits_the_force_field():
    offset = wire.FORCE.fields["force"][1]
    bad = corrupt(_force(1), "nan")
    assert math.isnan(struct.unpack_from("<f", bad, offset)[0])


# ---------------------------------------------------------------- timing statistics


def test_loop_stats_percentiles_and_missed():
    stats = LoopStats(1_000_000)
    t = 0
    for i in range(1000):
        t += 1_000_000 + (50_000 if i % 100 == 0 else 0)
        stats.record(t, 3)
    s = stats.summary()
    assert s["missed"] == 3 and s["period_error_max_us"] == pytest.approx(50.0)
    assert s["period_error_p50_us"] == 0.0


# ---------------------------------------------------------------- trajectories, devices


def test_builtin_trajectories_load_and_are_smooth():
    names = builtin_trajectories()
    assert {"class1_fill", "press_wall", "hold"} <= set(names)
    traj = load_trajectory("class1_fill")
    labels = {k.label.split(":")[-1].strip() for k in traj.keyframes}
    assert {"dispense", "press", "withdraw"} <= labels
    ts = np.arange(0.0, traj.duration, 0.001)
    p = np.array([traj.sample(t)[0] for t in ts])
    assert np.max(np.linalg.norm(np.diff(p, axis=0), axis=1)) < 5e-5  # < 5 cm/s per ms
    with pytest.raises(ValueError, match="no trajectory"):
        load_trajectory("nope")


def test_simulated_hand_pace_slows_the_script_to_the_simulation():
    # pace 0.5: a server stepping at half real time gets each move over twice the ticks
    full, half = SimulatedHand("class1_fill"), SimulatedHand("class1_fill", pace=0.5)
    for _ in range(2000):
        full.read()
        half.read()
    assert full.t == pytest.approx(2.0) and half.t == pytest.approx(1.0)
    for bad in (0.0, -1.0, 1.5, float("nan")):
        with pytest.raises(ValueError, match="pace"):
            SimulatedHand("class1_fill", pace=bad)


def test_simulated_hand_arm_moves_in_the_simulations_time():
    # The same force step felt by an arm at pace 1 and at pace 0.25: after the same
    # simulated time (4x the ticks at 0.25) the arm has moved alike. An arm integrated in
    # wall time would have had 4x the time to respond, ringing 4x faster than the material.
    from fillsim.client.trajectory import Keyframe, Trajectory

    def still():
        rest = dict(p=np.zeros(3), q=np.array([0.0, 0.0, 0.0, 1.0]), buttons=0, label="hold")
        return Trajectory("still", [Keyframe(t=0.0, **rest), Keyframe(t=10.0, **rest)])

    full, slow = SimulatedHand(still()), SimulatedHand(still(), pace=0.25)
    for hand in (full, slow):
        hand.set_force(np.array([0.0, 0.0, 1.0]))  # 1 N up, from rest at the target
    for _ in range(20):  # 20 ms of simulated time
        full.read()
    for _ in range(80):
        slow.read()
    assert slow.t == pytest.approx(full.t)
    assert full.x[2] > 5e-4  # the 1 N step moved it (a 7 Hz arm: ~1 mm in 20 ms)
    assert slow.x[2] == pytest.approx(full.x[2], rel=0.02)


def test_simulated_hand_is_stopped_by_a_force():
    free = SimulatedHand("press_wall")
    pushed = SimulatedHand("press_wall")
    for _ in range(1200):
        free.read()
        state = pushed.read()
        pushed.set_force(np.array([0.0, 0.0, 3000.0 * max(0.0, -state.position[2])]))
    assert free.x[2] < -0.003  # follows the target 4 mm into the wall
    assert -0.003 < pushed.x[2] < 0.0


def test_recording_replays(tmp_path):
    path = tmp_path / "rec.csv"
    rec = PoseRecorder(path, block=16)
    hand = SimulatedHand("class1_fill")
    for i in range(100):
        s = hand.read()
        rec.add(i * T, s.position, s.quaternion, s.buttons)
    rec.close()
    data = load_recording(path)
    assert data.shape == (100, 9)
    replay = make_device("replay", path=str(path), tick_s=T)
    replay.open()
    first = replay.read()
    assert np.allclose(first.position, data[1, 1:4], atol=1e-6)


@pytest.mark.parametrize("name,package", [("forcedimension", "forcedimension-core"),
                                          ("touch", "pyopenhaptics"),
                                          ("spacemouse", "pyspacemouse")])
def test_missing_sdk_says_what_to_install(name, package):
    device = make_device(name)
    with pytest.raises(DeviceUnavailable, match=package):
        device.open()
    device.close()  # and closing an unopened adapter is harmless


def test_unknown_device_is_a_clear_error():
    with pytest.raises(DeviceUnavailable, match="choose one of"):
        make_device("falcon9")


def test_status_line_formats_before_and_after_the_first_update():
    from fillsim.client.command import format_status

    status = {"rate_hz": 999.7, "rtt_ms": math.nan, "force_n": 0.0, "update_age_ms": None,
              "watchdog": "NO SERVER: force off", "gain": 0.0, "connected": False,
              "missed": 0, "refused": 2, "server_refusals": 0, "paused": False,
              "ended": False, "passivity_activations": 0}
    line = format_status(status)
    assert "1000 Hz" in line and "NO SERVER" in line and "connecting" in line
    assert "link down" not in line  # no answer yet: nothing went down
    assert "refused 2" in line
    status.update(rtt_ms=1.25, update_age_ms=3.0, force_n=1.5, watchdog="ok", connected=True)
    line = format_status(status)
    assert "rtt   1.2 ms" in line or "rtt   1.3 ms" in line
    assert "F  1.50 N" in line and "age    3.0 ms" in line
    assert "connecting" not in line
    status.update(update_age_ms=250.0, watchdog="NO SERVER: force off", connected=False)
    assert "link down, reconnecting" in format_status(status)


def test_server_pace_follows_the_answer_rate():
    from fillsim.client.pace import MIN_PACE, WINDOW_S, ServerPace

    pace = ServerPace(1000.0)
    ns, answers = 0, 0
    step = int(WINDOW_S * 1e9)
    pace.update(ns, answers)

    def run(rate: float, windows: int) -> float:
        nonlocal ns, answers
        for _ in range(windows):
            assert not pace.due(ns + step // 2)
            ns += step
            answers += int(rate * WINDOW_S)
            assert pace.due(ns)
            pace.update(ns, answers)
        return pace.pace

    assert run(300.0, 12) == pytest.approx(0.3, abs=0.01)  # a CPU worker at 0.3x
    assert run(1000.0, 12) == pytest.approx(1.0, abs=0.01)  # a GPU host: the script's speed
    assert 0.99 < run(5000.0, 4) <= 1.0  # never faster than written
    assert run(0.0, 20) == pytest.approx(MIN_PACE, rel=0.05)  # a silent server: creep
    with pytest.raises(ValueError):
        ServerPace(0.0)


def test_pace_option_takes_a_number_or_auto():
    import argparse

    from fillsim.client.command import add_arguments

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    assert parser.parse_args(["--pace", "auto"]).pace == "auto"
    assert parser.parse_args(["--pace", "0.5"]).pace == 0.5
    with pytest.raises(SystemExit):
        parser.parse_args(["--pace", "fast"])


def test_pose_smoothing_option_in_milliseconds(capsys):
    import argparse

    from fillsim.client.command import add_arguments

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    assert parser.parse_args([]).pose_smoothing_ms == pytest.approx(8.0)
    assert parser.parse_args(["--pose-smoothing-ms", "0"]).pose_smoothing_ms == 0.0
    for bad in ("-1", "nan", "soon"):
        with pytest.raises(SystemExit):
            parser.parse_args(["--pose-smoothing-ms", bad])
        assert "milliseconds >= 0" in capsys.readouterr().err


def test_sent_pose_is_the_proxy_low_passed():
    from fillsim.client.pose_filter import SentPoseFilter

    f = SentPoseFilter(0.008)
    first = f.update(np.array([0.0, 0.0, 0.001]), T)
    np.testing.assert_allclose(first, [0.0, 0.0, 0.001])  # the first pose as it is
    # a step of 1 mm: ~63 % of it after one time constant, nearly all after five
    out = [f.update(np.array([0.001, 0.0, 0.001]), T)[0] for _ in range(40)]
    assert out[7] == pytest.approx(0.001 * (1 - math.exp(-1)), rel=0.06)
    assert out[39] > 0.00099
    # a proxy jumping +-0.3 mm every 5 ms (the in-contact jitter of a massless proxy whose
    # normal swings with the SPH force) reaches the simulation at a fraction of that
    f = SentPoseFilter(0.008)
    sent = [f.update(np.array([0.0, 0.0, 3e-4 * (1 if (k // 5) % 2 else -1)]), T)[2]
            for k in range(400)]
    assert np.ptp(sent[200:]) < 0.4 * 6e-4
    off = SentPoseFilter(0.0)
    off.update(np.zeros(3), T)
    np.testing.assert_allclose(off.update(np.ones(3), T), 1.0)  # 0: no smoothing
    for bad in (-1.0, float("nan")):
        with pytest.raises(ValueError, match="smoothing"):
            SentPoseFilter(bad)


def test_spin_option_in_microseconds(capsys):
    import argparse

    from fillsim.client.command import add_arguments
    from fillsim.client.timing import DEFAULT_SPIN_S

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    assert parser.parse_args([]).spin_us == pytest.approx(DEFAULT_SPIN_S * 1e6)
    assert parser.parse_args(["--spin-us", "100"]).spin_us == 100.0
    for bad in ("-5", "inf", "lots"):
        with pytest.raises(SystemExit):
            parser.parse_args(["--spin-us", bad])
        assert "microseconds >= 0" in capsys.readouterr().err
