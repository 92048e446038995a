"""Benchmark of the haptic loop's own timing while a server runs on the same machine.

Starts the real worker (`fillsim.server.worker.run_worker`, router mode on a free loopback
port) when it is installed, else the stiff-wall stand-in, starts a session on it, and runs
the client with the simulated hand for `--seconds`; then writes the loop's figures
(achieved rate, period error p50/p99/max, missed ticks, round trip) with the machine, the
date and the commit as JSON. Targets (issue 5): p99 period error <= 100 us, <= 0.1 % missed.

    fillsim client --bench --seconds 60 [--bench-out tests/benchmarks/client/loop.json]
    python -m fillsim.client.bench_loop --seconds 60
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import secrets
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from fillsim.ports import free_port

TARGET_P99_US = 100.0
TARGET_MISSED = 0.001
LAB = "bench"


def _spawn(args: list[str], ready: str, timeout: float = 300.0) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-m", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    end = time.monotonic() + timeout
    assert proc.stdout is not None
    while time.monotonic() < end:
        line = proc.stdout.readline()
        if ready in line:
            return proc
        if not line and proc.poll() is not None:
            raise RuntimeError(f"{args[0]} exited with {proc.returncode}")
    proc.kill()
    raise RuntimeError(f"{args[0]} not ready within {timeout} s")


def machine() -> dict[str, Any]:
    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "kernel": platform.release(),
            "python": platform.python_version(), "host": platform.node(),
            "load_average_at_start": list(os.getloadavg()) if hasattr(os, "getloadavg") else None}


def cpu_times() -> dict[str, float]:
    """Seconds of all CPUs in user, system and steal (time the hypervisor gave away: a
    virtual machine's loop misses ticks when its vCPU is not running at all)."""
    try:
        fields = Path("/proc/stat").read_text().splitlines()[0].split()[1:]
        hz = os.sysconf("SC_CLK_TCK")
        v = [int(x) / hz for x in fields]
        return {"user_s": v[0] + v[1], "system_s": v[2], "idle_s": v[3], "steal_s": v[7]}
    except (OSError, ValueError, IndexError):
        return {}


def commit() -> str:
    try:
        here = Path(__file__).resolve().parent
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                             text=True, timeout=10)
        dirty = subprocess.run(["git", "status", "--porcelain", "--", str(here)], cwd=here,
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return out.stdout.strip() + ("+dirty-client" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _start_server(port: int, sid: str, token: bytes, server: str):
    """(process, server description, tool start position)."""
    if server in ("auto", "worker"):
        try:
            import fillsim.server.worker  # noqa: F401
        except ImportError:
            if server == "worker":
                raise
        else:
            wid = "benchw"
            proc = _spawn(["fillsim.server.worker.run_worker", "--lab", LAB, "--id", wid,
                           "--mode", "router", "--listen", f"tcp/127.0.0.1:{port}",
                           "--scale", "0.05", "--log-level", "WARNING"],
                          "ready")
            from fillsim.schemas.control import StartSession
            from fillsim.server.worker import WorkerClient

            from fillsim.zenoh_session import open_session

            z = open_session("client", connect=[f"tcp/127.0.0.1:{port}"])
            try:
                reply = WorkerClient(z, LAB, wid).start(StartSession(
                    session_id=sid, lab=LAB, exercise="box_practice", student="bench",
                    token_hex=token.hex()))
            finally:
                z.close()
            if not reply.ok:
                proc.kill()
                raise RuntimeError(f"worker refused the session: {reply.error}")
            return proc, "fillsim.server.worker (box_practice, scale 0.05, Warp CPU)", \
                tuple(reply.data["tool_position"])
    proc = _spawn(["fillsim.client.standin", "--listen", f"tcp/127.0.0.1:{port}", "--lab", LAB,
                   "--session", sid], "listening")
    return proc, "fillsim.client.standin (stiff wall, 1 kHz)", (0.0, 0.0, 0.0)


def pacer_baseline(seconds: float, rate_hz: float, priority: int) -> dict[str, Any]:
    """The same pacing with no work in the tick: what this machine allows right now (a
    VM's steal and other real-time load show here as well as in the client's figures)."""
    from .timing import LoopStats, Pacer, make_realtime, undo_realtime

    pacer = Pacer(rate_hz)
    stats = LoopStats(pacer.period_ns)
    if priority > 0:
        make_realtime(priority)
    try:
        pacer.start()
        for _ in range(int(seconds * rate_hz)):
            stats.record(pacer.wait_next(), pacer.missed)
    finally:
        if priority > 0:
            undo_realtime()
    return {**stats.summary(), "seconds": seconds, "cpu_times_at_end": cpu_times()}


def bench(seconds: float, rate_hz: float = 1000.0, server: str = "auto",
          realtime_priority: int = 20, baseline_s: float = 10.0) -> dict[str, Any]:
    from .devices.sim import SimulatedHand
    from .haptic import ClientConfig, HapticClient

    port, sid, token = free_port(), f"bench-{secrets.token_hex(3)}", secrets.token_bytes(16)
    info = machine()
    proc, server_name, anchor = _start_server(port, sid, token, server)
    try:
        hand = SimulatedHand("class1_fill", tick_s=1.0 / rate_hz, anchor=anchor, loop=True)
        cfg = ClientConfig(lab=LAB, session_id=sid, token=token,
                           connect=[f"tcp/127.0.0.1:{port}"], rate_hz=rate_hz,
                           realtime_priority=realtime_priority)
        client = HapticClient(cfg, hand)
        client.open()
        client.link.wait_open(10.0)
        # Warm-up (first forces, caches), then the measured run from a clean slate.
        client.run(duration_s=2.0)
        client.stats.reset()
        client.pacer.missed = 0
        client._rtt_n = 0
        before = cpu_times()
        report = client.run(duration_s=seconds)
        after = cpu_times()
        client.close()
        t_base = cpu_times()
        baseline = pacer_baseline(baseline_s, rate_hz, realtime_priority) if baseline_s else {}
        if baseline:
            baseline["steal_s"] = round(baseline.pop("cpu_times_at_end").get("steal_s", 0.0)
                                        - t_base.get("steal_s", 0.0), 3)
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
    report["seconds"] = seconds
    passed = (report.get("period_error_p99_us", 1e9) <= TARGET_P99_US
              and report.get("missed_fraction", 1.0) <= TARGET_MISSED)
    return {
        "benchmark": "client loop timing (issue 5)",
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "commit": commit(),
        "machine": {**info, "load_average_at_end": list(os.getloadavg()),
                    "during_run_s": {k: round(after[k] - before[k], 3) for k in after}},
        "server": server_name + ", same machine, zenoh loopback TCP",
        "targets": {"period_error_p99_us": TARGET_P99_US, "missed_fraction": TARGET_MISSED},
        "meets_targets": passed,
        "result": report,
        "baseline_pacer_only": baseline,
    }


def run_bench(args: argparse.Namespace) -> int:
    seconds = args.seconds or 60.0
    result = bench(seconds, args.rate, getattr(args, "bench_server", "auto"),
                   0 if args.no_realtime else args.priority)
    text = json.dumps(result, indent=2)
    if args.bench_out:
        Path(args.bench_out).write_text(text + "\n", encoding="utf-8")
    print(text)
    r = result["result"]
    print(f"rate {r.get('rate_hz', 0):.2f} Hz, period error p50/p99/max "
          f"{r.get('period_error_p50_us', 0):.1f}/{r.get('period_error_p99_us', 0):.1f}/"
          f"{r.get('period_error_max_us', 0):.1f} us, missed {int(r.get('missed', 0))} "
          f"({100 * r.get('missed_fraction', 0):.3f} %): "
          f"{'meets' if result['meets_targets'] else 'MISSES'} the targets", file=sys.stderr)
    b = result.get("baseline_pacer_only") or {}
    if b:
        print(f"baseline (pacing alone, {b['seconds']:g} s right after): missed "
              f"{int(b.get('missed', 0))} ({100 * b.get('missed_fraction', 0):.3f} %), p99 "
              f"{b.get('period_error_p99_us', 0):.1f} us, steal {b.get('steal_s', 0):.2f} s",
              file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m fillsim.client.bench_loop",
                                description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=60.0)
    p.add_argument("--rate", type=float, default=1000.0)
    p.add_argument("--bench-server", choices=("auto", "worker", "standin"), default="auto")
    p.add_argument("--no-realtime", action="store_true")
    p.add_argument("--priority", type=int, default=20)
    p.add_argument("--bench-out", default=None)
    return run_bench(p.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
