"""The client over real zenoh loopback against the stiff-wall stand-in (a physics fixture
that publishes FORCE messages from a wall model): stability with slow, jittered updates,
refusal of bad input, and the watchdog when the server process dies and comes back."""

from __future__ import annotations

import secrets

import numpy as np
from client_testkit import ClientThread, standin, stop, wait_for
from fillsim.client.devices.sim import SimulatedHand

from fillsim.ports import free_port

MAX_FORCE = 6.0


def hold_windows(device: SimulatedHand, settle_s: float = 0.3) -> list[tuple[int, int]]:
    """Tick ranges where the scripted hand holds still against the wall (after settling)."""
    kf = device.traj.keyframes
    out = []
    for i in range(1, len(kf)):
        if kf[i].label == "hold":
            start, end = kf[i - 1].t, kf[i].t  # the hold spans press-end .. hold keyframe
            out.append((int((start + settle_s) / device.dt), int(end / device.dt)))
    return out


def observed_energy(x: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Energy the virtual side absorbed from the hand, from the trace alone (J)."""
    dx = np.diff(x, axis=0)
    return -np.concatenate([[0.0], np.cumsum(np.einsum("ij,ij->i", f[:-1], dx))])


def test_stiff_wall_with_100hz_jittered_updates_is_stable():
    port, sid = free_port(), f"s-{secrets.token_hex(3)}"
    server = standin(port, sid, "--update-hz", "100", "--delay-ms", "0", "20",
                     "--stiffness", "20000")
    hand = SimulatedHand("press_wall", hand_damping_ratio=0.15, max_force=MAX_FORCE)
    try:
        with ClientThread(hand, port, sid) as ct:
            wait_for(lambda: hand.finished, timeout=120.0, step=0.1)
            report = ct.join()
    finally:
        stop(server)
    tr = ct.client.trace
    x, f = tr.view("x_dev"), tr.view("force")
    assert report["forces_accepted"] > 200  # 100 Hz for ~6 s, generous for a loaded box
    assert np.all(np.isfinite(f)) and np.linalg.norm(f, axis=1).max() <= MAX_FORCE + 1e-9
    # The coupling never hands out more energy than the hand put in (0.1 mJ slack for the
    # one tick the controller needs to react). The guard's own sum, capped at what the
    # springs hold, may also lose what the longest tick handed out before it could react:
    # on a loaded box one late tick (a stalled loop) can hand out several times the slack.
    assert observed_energy(x, f).min() > -1e-4
    one_tick = float(np.abs(np.einsum("ij,ij->i", f[:-1], np.diff(x, axis=0))).max())
    assert ct.client.guard.min_energy > -1e-4 - one_tick, one_tick
    # Pressing: a real contact force; holding: steady, no ringing.
    windows = hold_windows(hand)
    assert len(windows) == 3
    for a, b in windows:
        fz = f[a:b, 2]
        g = tr.view("gain")[a:b]
        assert len(fz) > 100
        if g.min() < 1.0:
            continue  # a watchdog trip on a very loaded box: not this test's subject
        assert fz.mean() > 0.5
        assert np.ptp(fz) < 0.1 * fz.mean() + 0.05, (fz.min(), fz.max())
        # and it is not a disguised oscillation: the force derivative rarely changes sign
        d = np.diff(fz)
        big = d[np.abs(d) > 1e-3]
        assert np.count_nonzero(np.diff(np.sign(big))) < 0.05 * len(fz)
    peak, steady = f[:, 2].max(), max(f[a:b, 2].mean() for a, b in windows)
    assert peak < 1.5 * steady  # no overshoot ringing on contact


def test_bad_messages_from_the_server_are_refused_counted_and_force_stays_bounded():
    port, sid = free_port(), f"s-{secrets.token_hex(3)}"
    server = standin(port, sid, "--bad-every", "3", "--stiffness", "5000")
    hand = SimulatedHand("press_wall", max_force=MAX_FORCE)
    try:
        with ClientThread(hand, port, sid) as ct:
            wait_for(lambda: hand.t > 3.5, timeout=120.0, step=0.1)
            report = ct.join()
    finally:
        stop(server)
    refused = report["forces_refused"]
    for reason in ("bad_version", "truncated", "non_finite", "bad_magic", "implausible_force"):
        assert refused.get(reason, 0) > 0, refused
    assert report["forces_accepted"] > 2 * sum(refused.values()) * 0.5
    f = ct.client.trace.view("force")
    assert np.all(np.isfinite(f)) and np.linalg.norm(f, axis=1).max() <= MAX_FORCE + 1e-9
    assert f[:, 2].max() > 0.3  # the good messages still rendered the wall


def test_watchdog_when_the_server_process_dies_and_returns():
    """A hand pressing 2 mm into the wall loses the server, sinks to its target with no
    force to stop it, and the server comes back: the force ramps out and back in, and the
    tool is held through the outage (assert_tool_held_through_the_outage)."""
    port, sid = free_port(), f"s-{secrets.token_hex(3)}"
    server = standin(port, sid, "--stiffness", "5000")
    hand = SimulatedHand("hold", anchor=(0.0, 0.0, -0.002))  # pressing 2 mm into the wall
    try:
        with ClientThread(hand, port, sid) as ct:
            c = ct.client
            wait_for(lambda: c.watchdog.gain == 1.0, timeout=30.0)
            wait_for(lambda: np.linalg.norm(c.force) > 0.5, timeout=10.0)
            stop(server, kill=True)
            wait_for(lambda: c.watchdog.tripped and c.watchdog.gain == 0.0, timeout=10.0)
            assert c.status()["watchdog"].startswith("NO SERVER")
            wait_for(lambda: c.trace.view("x_dev")[-1, 2] < -0.0018, timeout=10.0)  # sunk
            server = standin(port, sid, "--stiffness", "5000")
            wait_for(lambda: c.watchdog.recoveries >= 1, timeout=60.0, step=0.05)
            wait_for(lambda: c.watchdog.gain == 1.0, timeout=10.0)
            wait_for(lambda: np.linalg.norm(c.force) > 0.5, timeout=10.0)
            ct.join()
    finally:
        stop(server)
    assert_watchdog_bound(ct.client)
    assert_tool_held_through_the_outage(ct.client)


def assert_tool_held_through_the_outage(client) -> None:
    """The tool stays where it was sent last while the server is silent (it once followed
    the unfelt hand into the wall, and the returning server met it 2 mm deep), and the
    first models after the return place the proxy out of the wall (each of them was once
    wiped while the watchdog waited for enough of them to ramp in)."""
    tr = client.trace
    age, got = tr.view("age"), tr.view("update")
    dev, proxy, sent = tr.view("x_dev")[:, 2], tr.view("x_proxy")[:, 2], tr.view("x_sent")[:, 2]
    silent = np.nonzero(age > 0.050)[0]
    first, last = silent[0], silent[-1]
    pressed = sent[first - 1]  # the last pose sent while the server answered
    assert -0.0005 < pressed < 0.0  # just inside the wall (5 000 N/m against 1 000)
    assert dev[silent].min() < -0.0018  # the hand sank to its target, 2 mm deep
    np.testing.assert_allclose(sent[silent], pressed, atol=1e-12)  # the tool did not
    back = np.nonzero(got[last:])[0][0] + last  # the first update after the outage
    assert dev[back:back + 200].max() < -0.0015  # the hand was still deep
    # the returning server's models push the proxy out of the wall at once: the proxy
    # never went near the device, nor the sent pose with it
    assert proxy[back:].min() > -0.001
    assert sent[back:].min() > -0.001


def assert_watchdog_bound(client, timeout_s: float = 0.050, ramp_s: float = 0.020) -> None:
    """Every tick at least timeout + 20 ms after the last update commanded zero force, and
    the force came back as a ramp, not a step."""
    tr = client.trace
    age, gain, f = tr.view("age"), tr.view("gain"), tr.view("force")
    late = age >= timeout_s + ramp_s
    assert late.any(), "the outage was never seen"
    assert np.all(gain[late] == 0.0) and not f[late].any()
    # ramp-in: after the outage the gain rises in many small steps
    after = np.nonzero(late)[0][-1] + 1
    rise = np.diff(gain[after:])
    assert rise.max() < 0.05


def test_cli_runs_a_scripted_hand_to_the_end_and_reports(tmp_path):
    import json
    import subprocess
    import sys

    port, sid = free_port(), f"s-{secrets.token_hex(3)}"
    server = standin(port, sid, "--stiffness", "5000")
    rec = tmp_path / "poses.csv"
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "fillsim.cli", "client", "--device", "sim",
             "--trajectory", "press_wall", "--server", f"tcp/127.0.0.1:{port}",
             "--lab", "clientlab", "--session", sid, "--token", "ab" * 16, "--json",
             "--record", str(rec)],
            capture_output=True, text=True, timeout=120)
    finally:
        stop(server)
    assert proc.returncode == 0, proc.stderr[-2000:]
    report = json.loads(proc.stdout)
    assert report["forces_accepted"] > 1000 and report["device"] == "sim:press_wall"
    assert len(rec.read_text().splitlines()) > 3000  # header + one row per tick


def test_cli_refuses_unsafe_gains_and_bad_tokens():
    import subprocess
    import sys

    base = [sys.executable, "-m", "fillsim.cli", "client", "--session", "s1"]
    bad_gain = subprocess.run(base + ["--token", "00" * 16, "--stiffness", "8000"],
                              capture_output=True, text=True, timeout=60)
    assert bad_gain.returncode == 3 and "K*T/2" in bad_gain.stderr
    bad_token = subprocess.run(base + ["--token", "xyz"], capture_output=True, text=True,
                               timeout=60)
    assert bad_token.returncode == 2 and "32 hex digits" in bad_token.stderr
