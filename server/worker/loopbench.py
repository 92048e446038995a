"""Measure the worker's real-time loop over zenoh loopback: tick rate, step time, round trip.

`python -m fillsim.server.worker.loopbench --scale 0.25 --sessions 2 --seconds 3` starts a
router in this process and a worker in a process of its own (as in a lab, where clients
are other processes), streams poses at the tick rate to every session, then prints
per-session SessionStats and the lockstep pose->force round trip. Numbers, not a test:
they depend on the machine (say which when quoting them).
"""

from __future__ import annotations

import argparse
import json
import logging
import queue
import secrets
import subprocess
import sys
import time

import numpy as np
from fillsim.schemas import keys, wire
from fillsim.schemas.control import StartSession

from fillsim.ports import free_port
from fillsim.zenoh_session import open_session

from .rpc_client import WorkerClient, discover_workers

LAB = "bench"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--exercise", default="box_practice")
    ap.add_argument("--scale", type=float, default=0.25)
    ap.add_argument("--sessions", type=int, default=1)
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--tick-hz", type=float, default=1000.0)
    ap.add_argument("--substeps", type=int, default=None)
    ap.add_argument("--device", default=None)
    ap.add_argument("--lockstep", type=int, default=200, help="poses for the round trip")
    ap.add_argument("--out", default=None, help="also write the JSON record to this file")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)

    ep = f"tcp/127.0.0.1:{free_port()}"
    router = open_session("router", listen=[ep])
    zc = open_session("client", connect=[ep])
    cmd = [sys.executable, "-m", "fillsim.server.worker.run_worker", "--lab", LAB,
           "--id", "bench-w", "--connect", ep, "--tick-hz", str(args.tick_hz),
           "--max-sessions", str(max(args.sessions, 1)), "--log-level", "WARNING"]
    cmd += ["--device", args.device] if args.device else []
    cmd += ["--substeps", str(args.substeps)] if args.substeps else []
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL)
    t0 = time.monotonic()
    while "bench-w" not in discover_workers(zc, LAB):
        if time.monotonic() - t0 > 600 or proc.poll() is not None:
            raise SystemExit("the worker did not come up")
        time.sleep(0.2)
    client = WorkerClient(zc, LAB, "bench-w")
    forces: queue.Queue = queue.Queue()
    drivers = []
    for i in range(args.sessions):
        sid = f"bench-{i}"
        token = secrets.token_bytes(16)
        if i == 0:
            zc.declare_subscriber(keys.session_key(LAB, sid, "force"),
                                  lambda s: forces.put((time.monotonic_ns(),
                                                        wire.decode_force(s.payload.to_bytes()))))
        reply = client.start(StartSession(session_id=sid, lab=LAB, exercise=args.exercise,
                                          student="bench", token_hex=token.hex(),
                                          scale=args.scale))
        assert reply.ok, reply.error
        facts = reply.data
        pub = zc.declare_publisher(keys.session_key(LAB, sid, "pose"))
        drivers.append((sid, token, pub, np.asarray(reply.data["tool_position"], np.float32)))
    time.sleep(0.3)
    seq = 0
    period = 1.0 / args.tick_hz
    t_end = time.monotonic() + args.seconds
    next_t = time.monotonic()
    while time.monotonic() < t_end:  # stream at the tick rate to every session
        seq += 1
        for _, token, pub, pos in drivers:
            pub.put(wire.encode_pose(seq, time.monotonic_ns(), token, pos, (0, 0, 0, 1)))
        next_t += period
        time.sleep(max(0.0, next_t - time.monotonic()))
    stats = client.stats_reply()
    while not forces.empty():
        forces.get_nowait()
    rtts = []
    sid, token, pub, pos = drivers[0]
    for _ in range(args.lockstep):
        seq += 1
        t0 = time.monotonic_ns()
        pub.put(wire.encode_pose(seq, t0, token, pos, (0, 0, 0, 1)))
        while True:
            t1, f = forces.get(timeout=5.0)
            if f.answers_seq == seq:
                rtts.append((t1 - t0) / 1e6)
                break
    cap = client.capacity()
    out = {
        "device": cap.device, "exercise": args.exercise, "scale": args.scale,
        "sessions": args.sessions, "tick_hz": args.tick_hz, "substeps": facts["substeps"],
        "particles_per_scene": int(facts["capacity"]),
        "seconds": args.seconds,
        "worker_ticks": stats.ticks, "worker_missed_ticks": stats.missed_ticks,
        "rtt_ms_p50": float(np.percentile(rtts, 50)), "rtt_ms_p99": float(np.percentile(rtts, 99)),
        "per_session": [
            {"session": s.session_id, "sim_time_s": round(s.sim_time, 4), "ticks": s.ticks,
             "missed_ticks": s.missed_ticks, "step_p50_us": round(s.step_time_p50_us, 1),
             "step_p99_us": round(s.step_time_p99_us, 1), "poses": s.poses_received,
             "forces": s.forces_sent}
            for s in stats.sessions],
    }
    print(json.dumps(out, indent=2))
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=2)
    proc.terminate()
    proc.wait(timeout=30)
    for z in (zc, router):
        z.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
