"""`fillsim client`: run the haptic loop beside a device, with a live status line.

    fillsim client --device sim --server tcp/192.168.1.10:7447 --session s1 --token <hex>
    fillsim client --device sim --hub http://gpu-host:8000 --user alice --exercise class1_molar
    fillsim client --bench --seconds 60            # loop timing benchmark (bench_loop.py)
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

from fillsim.arguments import endpoint, number, whole_number, zenoh_config_file
from fillsim.stop_flag import StopFlag, stop_on_signals

from .coupling import CouplingGains, UnsafeCoupling
from .devices import ADAPTERS, DeviceUnavailable, make_device
from .pose_filter import DEFAULT_POSE_SMOOTHING_S
from .safety import WatchdogConfig
from .timing import DEFAULT_SPIN_S, MAX_RATE_HZ, MIN_RATE_HZ

NEVER_CONNECTED = 4  # exit status: stopped without a single answer from the server


def _vec3(text: str) -> tuple[float, float, float]:
    try:
        parts = [float(p) for p in text.split(",")]
    except ValueError:
        parts = []
    if len(parts) != 3 or not all(math.isfinite(p) for p in parts):
        raise argparse.ArgumentTypeError(f"expected x,y,z in metres, e.g. 0,0,0.01, not {text!r}")
    return parts[0], parts[1], parts[2]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--device", choices=sorted(ADAPTERS), default="sim")
    parser.add_argument("--server", action="append", default=[], type=endpoint(),
                        help="zenoh endpoint of the lab router, e.g. tcp/10.0.0.2:7447 "
                             "(retried until it answers: lab PCs may boot before the server)")
    parser.add_argument("--mode", default="client", choices=("client", "peer"))
    parser.add_argument("--zenoh-config", type=zenoh_config_file, default=None,
                        help="zenoh config file (TLS, auth)")
    parser.add_argument("--lab", default="lab")
    parser.add_argument("--session", help="session id from the hub")
    parser.add_argument("--token", help="the session's 16-byte token, 32 hex digits")
    parser.add_argument("--hub", help="hub URL: log in and start a session through the REST API")
    parser.add_argument("--user", help="hub user name (password from FILLSIM_PASSWORD or a prompt)")
    parser.add_argument("--exercise", default="class1_molar", help="exercise to start (--hub)")
    parser.add_argument("--rate", type=number(MIN_RATE_HZ, MAX_RATE_HZ, what="a rate in Hz"),
                        default=1000.0,
                        help=f"loop rate, Hz ({MIN_RATE_HZ:g}-{MAX_RATE_HZ:g}, default 1000)")
    parser.add_argument("--stiffness", type=number(0.0, lowest_open=True, what="N/m"),
                        default=CouplingGains.stiffness,
                        help="coupling spring, N/m")
    parser.add_argument("--damping", type=number(0.0, what="N s/m"),
                        default=CouplingGains.damping,
                        help="coupling damper, N s/m")
    parser.add_argument("--max-force", type=number(0.0, lowest_open=True, what="newtons"),
                        default=None, help="N (default: device's; never above it)")
    parser.add_argument("--scale", type=number(0.0, lowest_open=True, what="a scale"),
                        default=1.0, help="scene m per device m")
    parser.add_argument("--offset", type=_vec3, default=(0.0, 0.0, 0.0),
                        help="scene position of the device origin, m: x,y,z")
    parser.add_argument("--force-gain", type=number(0.0, lowest_open=True, what="a gain"),
                        default=1.0, help="device force per scene force")
    parser.add_argument("--watchdog-ms",
                        type=number(0.0, 1000.0, lowest_open=True, what="milliseconds"),
                        default=50.0, help="no server update for this long: force ramps out")
    parser.add_argument("--ramp-in-ms", type=number(0.0, 10_000.0, what="milliseconds"),
                        default=500.0, help="force ramps back in over this once updates resume")
    parser.add_argument("--pose-smoothing-ms", type=number(0.0, what="milliseconds"),
                        default=DEFAULT_POSE_SMOOTHING_S * 1e3,
                        help="time constant of the low-pass on the pose sent to the server "
                             "(client/pose_filter.py), ms; 0: send the proxy as it is")
    parser.add_argument("--spin-us", type=number(0.0, what="microseconds"),
                        default=DEFAULT_SPIN_S * 1e6,
                        help="busy-wait before each tick's deadline, us (the OS sleep "
                             "overshoots by 50-100 us; less spin costs less CPU, e.g. when "
                             "many clients share one host in a load test)")
    parser.add_argument("--trajectory", default="class1_fill",
                        help="sim device: built-in name or JSON file")
    parser.add_argument("--anchor", type=_vec3, default=None,
                        help="sim/spacemouse: scene position of the trajectory origin, m")
    parser.add_argument("--replay", default=None, help="replay device: recorded CSV or JSON")
    parser.add_argument("--loop", action="store_true", help="sim/replay: repeat the trajectory")
    parser.add_argument("--pace", type=_pace, default=1.0,
                        help="sim: trajectory seconds per second, (0, 1], or 'auto': follow "
                             "the server's simulated-time rate (from its answer rate)")
    parser.add_argument("--record", default=None, help="record device poses to this CSV")
    parser.add_argument("--seconds", type=number(0.0, what="seconds"), default=0.0,
                        help="stop after this long (0: until the session ends or Ctrl-C)")
    parser.add_argument("--no-realtime", action="store_true", help="do not ask for SCHED_FIFO")
    parser.add_argument("--priority", type=whole_number(1, 99), default=20,
                        help="SCHED_FIFO priority (1-99)")
    parser.add_argument("--cpu", type=whole_number(0), default=None,
                        help="pin the loop to this CPU")
    parser.add_argument("--json", action="store_true", help="print the final report as JSON")
    parser.add_argument("--quiet", action="store_true", help="no status line")
    parser.add_argument("--bench", action="store_true",
                        help="run the loop benchmark instead (see fillsim.client.bench_loop)")
    parser.add_argument("--bench-out", default=None, help="--bench: write the JSON result here")
    parser.add_argument("--bench-server", choices=("auto", "worker", "standin"), default="auto",
                        help="--bench: server to run beside the client")


def _pace(text: str) -> float | str:
    if text == "auto":
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"pace is a number in (0, 1] or 'auto', not {text!r}") from None


def device_options(args: argparse.Namespace, tick_s: float) -> dict[str, Any]:
    opts: dict[str, Any] = {}
    if args.device == "sim":
        opts = {"trajectory": args.trajectory, "tick_s": tick_s, "loop": args.loop or None,
                "pace": 1.0 if args.pace == "auto" else args.pace}
        if args.anchor is not None:
            opts["anchor"] = args.anchor
    elif args.device == "replay":
        if not args.replay:
            raise DeviceUnavailable("replay: name the recording with --replay FILE")
        if not Path(args.replay).is_file():
            raise DeviceUnavailable(f"replay: no recording at {args.replay} (a CSV from "
                                    "--record, or a trajectory JSON)")
        opts = {"path": args.replay, "tick_s": tick_s, "loop": args.loop}
    elif args.device == "spacemouse":
        opts = {"tick_s": tick_s}
        if args.anchor is not None:
            opts["anchor"] = args.anchor
    if args.max_force is not None and args.device != "spacemouse":
        opts["max_force"] = args.max_force
    return opts


def format_status(s: dict[str, Any]) -> str:
    age = s["update_age_ms"]
    rtt = s["rtt_ms"]
    parts = [
        f"{s['rate_hz']:6.0f} Hz",
        f"rtt {rtt:5.1f} ms" if rtt == rtt else "rtt    - ms",
        f"F {s['force_n']:5.2f} N",
        f"age {age:6.1f} ms" if age is not None else "age      - ms",
        s["watchdog"],
    ]
    if not s["connected"]:
        # before the first answer nothing went down: the link is still being made
        parts.append("connecting" if age is None else "link down, reconnecting")
    if s["refused"]:
        parts.append(f"refused {s['refused']}")
    if s["server_refusals"]:
        parts.append(f"server refused {s['server_refusals']} poses")
    if s["paused"]:
        parts.append("paused")
    return " | ".join(parts)


class StatusLine:
    """One rewritten line on a terminal; a line a second otherwise (logs, systemd)."""

    def __init__(self, stream=sys.stderr) -> None:
        self.stream = stream
        self.tty = stream.isatty()
        self._n = 0

    def __call__(self, status: dict[str, Any]) -> None:
        self._n += 1
        line = format_status(status)
        if self.tty:
            self.stream.write("\r" + line.ljust(100)[:100])
            self.stream.flush()
        elif self._n % 4 == 0:
            self.stream.write(line + "\n")
            self.stream.flush()

    def end(self) -> None:
        if self.tty:
            self.stream.write("\n")


def _session_from_hub(args: argparse.Namespace) -> None:
    from .hub import HubError, login, start_session

    if not args.user:
        raise HubError("--hub needs --user")
    password = os.environ.get("FILLSIM_PASSWORD")
    if password is None:
        if not sys.stdin.isatty():
            raise HubError(f"no password for {args.user}: set FILLSIM_PASSWORD (there is no "
                           "terminal to ask on)")
        import getpass

        password = getpass.getpass(f"password for {args.user} at {args.hub}: ")
    jwt = login(args.hub, args.user, password)
    args.hub_jwt = jwt
    started = start_session(args.hub, jwt, args.exercise)
    args.session = started["session_id"]
    args.token = started["token_hex"]
    args.lab = started["lab"]
    if not args.server:
        args.server = list(started["zenoh_endpoints"])
    print(f"started session {args.session} ({args.exercise}) on {started['worker_id']}",
          file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    if args.bench:
        from .bench_loop import run_bench

        return run_bench(args)
    from .haptic import ClientConfig, HapticClient

    try:
        if args.hub:
            _session_from_hub(args)
    except Exception as exc:  # HubError, URLError: report, never a traceback
        print(f"fillsim client: hub: {exc or type(exc).__name__}", file=sys.stderr)
        return 2
    if not args.session or not args.token:
        print("fillsim client: give --session and --token (or --hub with --user)",
              file=sys.stderr)
        return 2
    try:
        token = bytes.fromhex(args.token)
        if len(token) != 16:
            raise ValueError
    except ValueError:
        print("fillsim client: --token must be 32 hex digits (16 bytes)", file=sys.stderr)
        return 2
    tick_s = 1.0 / args.rate
    try:
        device = make_device(args.device, **device_options(args, tick_s))
    except (DeviceUnavailable, ValueError) as exc:
        print(f"fillsim client: {exc}", file=sys.stderr)
        return 3
    config = ClientConfig(
        lab=args.lab, session_id=args.session, token=token,
        connect=args.server or ["tcp/127.0.0.1:7447"], mode=args.mode,
        zenoh_config=args.zenoh_config, rate_hz=args.rate,
        gains=CouplingGains(args.stiffness, args.damping),
        watchdog=WatchdogConfig(timeout_s=args.watchdog_ms * 1e-3,
                                ramp_in_s=args.ramp_in_ms * 1e-3),
        max_force=args.max_force, workspace_scale=args.scale, workspace_offset=args.offset,
        force_gain=args.force_gain,
        realtime_priority=0 if args.no_realtime else args.priority, cpu=args.cpu,
        follow_server_pace=args.pace == "auto",
        pose_smoothing_s=args.pose_smoothing_ms * 1e-3,
        spin_s=args.spin_us * 1e-6,
    )
    client = HapticClient(config, device)
    try:
        client.open()
    except (DeviceUnavailable, UnsafeCoupling, OSError, ValueError) as exc:
        # OSError, ValueError: a recording or trajectory file that cannot be read
        print(f"fillsim client: {args.device}: {exc}", file=sys.stderr)
        device.close()
        return 3
    recorder = None
    if args.record:
        from .recording import PoseRecorder

        recorder = PoseRecorder(args.record)
        client.recorder = recorder
    stop = StopFlag()  # a signal handler may set it (threading.Event's lock can deadlock)
    stop_on_signals(stop)
    watcher = None
    if getattr(args, "hub_jwt", None):
        from .hub import SessionWatcher

        def gone(why: str) -> None:
            print(f"\nfillsim client: {why}", file=sys.stderr)
            stop.set()

        watcher = SessionWatcher(args.hub, args.hub_jwt, args.session, client, gone).start()
    status = None if args.quiet else StatusLine()
    print(f"fillsim client: {device.name} -> {config.connect} session {args.session} "
          f"at {args.rate:g} Hz", file=sys.stderr)
    finished = getattr(device, "finished", None)
    until = (lambda c: bool(c.device.finished)) if finished is not None and not args.loop \
        else None
    try:
        report = client.run(duration_s=args.seconds or None, stop=stop, on_status=status,
                            until=until)
    finally:
        if status is not None:
            status.end()
        if watcher is not None:
            watcher.close()
        client.close()
        if recorder is not None:
            recorder.close()
    if client.ended:
        print("fillsim client: the server ended the session", file=sys.stderr)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(f"fillsim client: {report.get('rate_hz', 0):.1f} Hz, period error p99 "
              f"{report.get('period_error_p99_us', float('nan')):.1f} us, missed "
              f"{int(report.get('missed', 0))}, forces {report['forces_accepted']} "
              f"(refused {sum(report['forces_refused'].values())})", file=sys.stderr)
    if report["forces_accepted"] == 0:
        print(f"fillsim client: {_never_connected(report, config.connect, client)}",
              file=sys.stderr)
        return NEVER_CONNECTED
    return 0


def _never_connected(report: dict[str, Any], connect: list[str], client: Any) -> str:
    """Why a run that got no answer at all failed: no router, or a router but no session."""
    if not report.get("link_opens"):
        why = client.link.last_error or "no answer"
        return f"never reached a zenoh router at {', '.join(connect)} ({why})"
    return (f"reached the router but the server never answered for session "
            f"{client.cfg.session_id} (is the session live, the lab and token right?)")
