"""The long load run of the reliability suite, for the GPU host.

    python tests/benchmarks/load_bench.py --clients 32 --seconds 600

Starts `fillsim serve --role both` (hub, worker, zenoh router on loopback, SQLite in a
temporary folder), creates one student per client, starts one attempt each and runs one
`fillsim client --device sim` process per attempt at 1 kHz for --seconds, then ends every
attempt over REST and reads the database. Writes a JSON record (clients, seconds, device,
per-session missed ticks, step p50/p99, round trip p50/p99, dropped sessions, commit,
date, machine, notes) to tests/benchmarks/results/load/ and prints a table. Exits 1 if a
session was dropped (not live to the end, not ended on request, or no force delivered).

Needs the server extra (warp, fastapi, uvicorn) and eclipse-zenoh, like the tests. The
harness is tests/reliability/reliability_kit.py (the 8 x 60 s CI test uses the same code).
On a CPU-only host the worker runs a small scene (--scale 0.05, --substeps 4 by default);
on a GPU host the worker's own defaults apply unless given.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "reliability"))

import reliability_kit as kit  # noqa: E402

RESULTS = HERE / "results" / "load"


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--clients", type=int, default=32)
    p.add_argument("--seconds", type=float, default=600.0)
    p.add_argument("--device", default=None,
                   help="Warp device of the worker (default: GPU if present, else cpu)")
    p.add_argument("--scale", type=float, default=None,
                   help="exercise scale (default: worker's own on a GPU, 0.05 on the CPU)")
    p.add_argument("--substeps", type=int, default=None,
                   help="substeps per tick (default: worker's own on a GPU, 4 on the CPU)")
    p.add_argument("--exercise", default=kit.EXERCISE)
    p.add_argument("--machine", default=None, help="label of the machine in the record")
    p.add_argument("--notes", default="", help="free text kept in the record")
    p.add_argument("--client-spin-us", type=float, default=None,
                   help="the clients' busy-wait before each tick (fillsim client --spin-us); "
                        "many clients on one host spin away its CPUs at the default 400 us")
    p.add_argument("--out", type=Path, default=RESULTS)
    args = p.parse_args(argv)

    on_cpu = args.device == "cpu" or (args.device is None and not _has_cuda())
    scale = args.scale if args.scale is not None else (kit.CPU_SCALE if on_cpu else None)
    substeps = args.substeps if args.substeps is not None else \
        (kit.CPU_SUBSTEPS if on_cpu else None)
    tmp = Path(tempfile.mkdtemp(prefix="fillsim-load-"))
    served = kit.Served(tmp / "data", "loadlab", log_level="WARNING",
                        max_sessions=args.clients, device=args.device or
                        ("cpu" if on_cpu else None), scale=scale, substeps=substeps)
    client_args: tuple[str, ...] = ()
    if args.client_spin_us is not None:
        client_args = (f"--spin-us={args.client_spin_us:g}",)
    t0 = time.monotonic()
    served.create_admin()
    served.start()
    print(f"load_bench: server up in {time.monotonic() - t0:.1f} s "
          f"({kit.worker_device(served)})", flush=True)
    rc = 1
    try:
        record = kit.run_load(served, args.clients, args.seconds,
                              log=lambda s: print(s, flush=True), exercise=args.exercise,
                              client_args=client_args)
    finally:
        stop_rc = served.stop()
    record["server_exit"] = stop_rc
    record["machine"] = args.machine or (f"{platform.node()}: {_cpu_model()}, "
                                         f"{os.cpu_count()} CPUs")
    record["python"] = platform.python_version()
    record["notes"] = args.notes
    record["client_args"] = list(client_args)
    record["how"] = ("one fillsim client --device sim process per session (class1_fill "
                     "trajectory looped, 1 kHz, --no-realtime); step times and missed "
                     "ticks are the worker's per-session stats read over REST just before "
                     "the end; round trips are the clients' own reports (pose sent to "
                     "its FORCE received)")
    kit.print_load_table(record)
    args.out.mkdir(parents=True, exist_ok=True)
    kind = "cpu" if on_cpu else "gpu"
    path = args.out / (f"load-{kind}-{args.clients}x{args.seconds:g}s-"
                       f"{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())}.json")
    path.write_text(json.dumps(record, indent=1) + "\n")
    print(f"load_bench: record {path}")
    rc = 0 if not record["dropped_sessions"] and stop_rc == 0 else 1
    return rc


def _has_cuda() -> bool:
    try:
        import warp as wp

        wp.init()
        return bool(wp.get_cuda_device_count())
    except Exception:  # no warp, no driver: the CPU it is
        return False


if __name__ == "__main__":
    raise SystemExit(main())
