"""The client against the real simulation worker (fillsim.server.worker) over zenoh loopback:
the worker process is the router (tcp/127.0.0.1:<free port>), the client connects in client
mode, and the test plays the hub (starts the session over the worker's rpc).
Skipped until the worker, solver and exercise layer import."""

from __future__ import annotations

import secrets
import time

import numpy as np
import pytest
from client_testkit import LAB, ClientThread, router, spawn, stop, wait_for
from fillsim.client.devices.sim import SimulatedHand
from fillsim.client.trajectory import Keyframe, Trajectory
from fillsim.schemas import keys, wire
from test_client_standin import assert_watchdog_bound, observed_energy

from fillsim.ports import free_port
from fillsim.zenoh_session import open_session

pytest.importorskip("warp", reason="the worker needs Warp")
try:
    from fillsim.schemas.control import StartSession
    from fillsim.server.worker import WorkerClient
except ImportError as exc:  # the worker is not there yet
    pytest.skip(f"fillsim.server.worker not importable: {exc}", allow_module_level=True)

EXERCISE = "box_practice"
SCALE = "0.05"  # a small scene that Warp's CPU device steps at 1 kHz


def spawn_worker(port: int, worker_id: str, own_router: bool = True):
    where = (["--mode", "router", "--listen"] if own_router else ["--mode", "client",
                                                                  "--connect"])
    return spawn(["fillsim.server.worker.run_worker", "--lab", LAB, "--id", worker_id,
                  *where, f"tcp/127.0.0.1:{port}",
                  "--scale", SCALE, "--log-level", "WARNING"], ready="ready", timeout=300.0)


def start_session(z, worker_id: str, sid: str, token: bytes) -> dict:
    client = WorkerClient(z, LAB, worker_id)
    reply = wait_for(lambda: _try_start(client, sid, token), timeout=60.0, step=0.5)
    return reply.data


def _try_start(client, sid: str, token: bytes):
    try:
        reply = client.start(StartSession(session_id=sid, lab=LAB, exercise=EXERCISE,
                                          student="student1", token_hex=token.hex()))
    except Exception:  # worker not yet reachable after a restart
        return None
    assert reply.ok, reply.error
    return reply


def into_cavity(tool_position) -> SimulatedHand:
    """From the tool's start pose straight down into the box cavity and back."""
    mm = 1e-3
    frames = [(0.0, 0.0), (0.3, 0.0), (1.8, -9.0), (2.6, -9.0), (3.6, 0.0)]
    traj = Trajectory("into_cavity", [
        Keyframe(t, np.array([0.0, 0.0, dz * mm]), np.array([0.0, 0.0, 0.0, 1.0]), 0, "")
        for t, dz in frames])
    return SimulatedHand(traj, anchor=tuple(float(v) for v in tool_position))


@pytest.fixture()
def worker_setup():
    port = free_port()
    wid = f"w{secrets.token_hex(3)}"
    proc = spawn_worker(port, wid)
    hub = open_session("client", connect=[f"tcp/127.0.0.1:{port}"])
    state = {"port": port, "wid": wid, "proc": proc, "hub": hub}
    yield state
    hub.close()
    stop(state["proc"])


def test_forces_arrive_round_trip_measured_answers_in_order(worker_setup):
    sid, token = f"s-{secrets.token_hex(4)}", secrets.token_bytes(16)
    hub = worker_setup["hub"]
    answered: list[int] = []
    sub = hub.declare_subscriber(keys.session_key(LAB, sid, "force"),
                                 lambda s: answered.append(wire.decode_force(
                                     s.payload.to_bytes()).answers_seq))
    facts = start_session(hub, worker_setup["wid"], sid, token)
    hand = into_cavity(facts["tool_position"])
    with ClientThread(hand, worker_setup["port"], sid, token=token) as ct:
        wait_for(lambda: hand.finished, timeout=120.0, step=0.1)
        report = ct.join()
    sub.undeclare()
    c = ct.client
    assert report["forces_accepted"] > 50, report  # worker on a loaded CPU: few is fine
    assert report["server_refusals"] == 0 and not report["forces_refused"], report
    assert 0.0 < report["rtt_p50_ms"] < 1000.0
    # the worker answered the poses in the order they were sent
    seqs = np.array(answered, dtype=np.int64)
    assert len(seqs) > 50 and np.all(np.diff(seqs) > 0)
    assert c.inbox.last_answered is not None
    f = c.trace.view("force")
    assert np.all(np.isfinite(f)) and np.linalg.norm(f, axis=1).max() <= c._max_force + 1e-9
    # The SPH material seen through a ~7 ms round trip is not passive by itself: its force
    # changes under a still hand at every update. The guard keeps what reaches the hand
    # bounded: transient deficits of about a millijoule around updates, paid back later
    # (measured -0.2 to -2 mJ; the stiff-wall test holds -0.1 mJ).
    energy = observed_energy(c.trace.view("x_dev"), f)
    assert energy.min() > -5e-3
    assert report["passivity_activations"] > 0


def test_worker_killed_force_zero_then_restart_reconnects_and_ramps_in(worker_setup):
    sid, token = f"s-{secrets.token_hex(4)}", secrets.token_bytes(16)
    facts = start_session(worker_setup["hub"], worker_setup["wid"], sid, token)
    hand = SimulatedHand("hold", anchor=tuple(float(v) for v in facts["tool_position"]))
    with ClientThread(hand, worker_setup["port"], sid, token=token) as ct:
        c = ct.client
        wait_for(lambda: c.watchdog.gain == 1.0, timeout=60.0)
        stop(worker_setup["proc"], kill=True)  # SIGKILL: the router goes with it
        wait_for(lambda: c.watchdog.tripped and c.watchdog.gain == 0.0, timeout=10.0)
        assert c.status()["watchdog"].startswith("NO SERVER")
        time.sleep(0.5)
        worker_setup["proc"] = spawn_worker(worker_setup["port"], worker_setup["wid"])
        # the hub starts the session again under the same id and token; the client, which
        # never stopped sending, is answered again without being told anything
        start_session(worker_setup["hub"], worker_setup["wid"], sid, token)
        wait_for(lambda: c.watchdog.recoveries >= 1, timeout=60.0, step=0.05)
        wait_for(lambda: c.watchdog.gain == 1.0, timeout=10.0)
        report = ct.join()
    assert report["watchdog_trips"] >= 1 and report["watchdog_recoveries"] >= 1
    assert_watchdog_bound(c)


def test_link_cut_and_restored_resumes_the_same_session():
    """The lab router dies and comes back; the worker keeps the session, and the client
    resumes it by itself (same id and token, nobody restarts anything)."""
    port = free_port()
    net = router(port)
    wid = f"w{secrets.token_hex(3)}"
    worker = spawn_worker(port, wid, own_router=False)
    hub = open_session("client", connect=[f"tcp/127.0.0.1:{port}"])
    sid, token = f"s-{secrets.token_hex(4)}", secrets.token_bytes(16)
    try:
        facts = start_session(hub, wid, sid, token)
        hand = SimulatedHand("hold", anchor=tuple(float(v) for v in facts["tool_position"]))
        with ClientThread(hand, port, sid, token=token) as ct:
            c = ct.client
            wait_for(lambda: c.watchdog.gain == 1.0, timeout=60.0)
            before = c.inbox.accepted
            stop(net, kill=True)  # the network is gone for both ends
            wait_for(lambda: c.watchdog.tripped and c.watchdog.gain == 0.0, timeout=10.0)
            time.sleep(1.0)
            net = router(port)
            wait_for(lambda: c.watchdog.recoveries >= 1, timeout=60.0, step=0.05)
            wait_for(lambda: c.watchdog.gain == 1.0, timeout=10.0)
            report = ct.join()
        assert c.inbox.accepted > before
        assert report["server_refusals"] == 0  # the worker still knew the session
        assert report["link_opens"] == 1  # zenoh restored the link; no reopen was needed
        assert_watchdog_bound(c)
    finally:
        hub.close()
        stop(worker)
        stop(net)
