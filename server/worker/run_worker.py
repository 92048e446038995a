"""A worker as a process of its own: `python -m fillsim.server.worker.run_worker ...`.

For a second worker on another host (or in a test) without the hub. `fillsim serve
--role worker` is the lab command; this is the bare minimum around Worker: open zenoh,
start, run until SIGTERM/SIGINT, close.
"""

from __future__ import annotations

import argparse
import logging

from fillsim.arguments import endpoint, number, whole_number, zenoh_config_file
from fillsim.stop_flag import StopFlag, stop_on_signals
from fillsim.zenoh_session import open_session

from .settings import (
    CPU_SUBSTEPS,
    GPU_SUBSTEPS,
    MAX_SCALE,
    MAX_TICK_HZ,
    MIN_SCALE,
    SOLVER_SHAPES,
    WorkerSettings,
)


def add_tuning_arguments(parser: argparse.ArgumentParser, from_settings: bool) -> None:
    """The worker's tuning flags, for `fillsim serve` and this command alike.
    from_settings: a flag left out is None, and the hub's Settings give the value."""
    parser.add_argument("--max-sessions", type=whole_number(1), default=8,
                        help="sessions one worker runs at once (default 8)")
    parser.add_argument("--tick-hz", type=number(0.0, MAX_TICK_HZ, lowest_open=True, what="Hz"),
                        default=None if from_settings else 1000.0,
                        help="haptic tick rate of the worker (default 1000)")
    parser.add_argument("--substeps", type=whole_number(1), default=None,
                        help=f"physics substeps per tick (default: {GPU_SUBSTEPS} on a GPU, "
                             f"{CPU_SUBSTEPS} on the CPU)")
    parser.add_argument("--scale", type=number(MIN_SCALE, MAX_SCALE, what="a scale"),
                        default=None,
                        help="exercise scale of new sessions (default: 1 on a GPU, 0.25 on "
                             "the CPU)")
    parser.add_argument("--solver-shape", choices=tuple(SOLVER_SHAPES),
                        default=None if from_settings else "auto",
                        help="launches: one launch per phase; blocks: whole steps in one "
                             "launch (scenes up to 8192 slots); auto (default): the solver's "
                             "choice. Compare them with `fillsim bench --shape`")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--lab", required=True)
    parser.add_argument("--id", dest="worker_id", required=True)
    parser.add_argument("--mode", default="client", choices=("peer", "client", "router"))
    parser.add_argument("--connect", action="append", default=[], type=endpoint())
    parser.add_argument("--listen", action="append", default=[], type=endpoint(listen=True))
    parser.add_argument("--config", type=zenoh_config_file, default=None,
                        help="zenoh config file")
    parser.add_argument("--device", default=None, help="Warp device (default: GPU if any)")
    add_tuning_arguments(parser, from_settings=False)
    parser.add_argument("--log-level", default="INFO")


def run(args: argparse.Namespace) -> int:
    from .worker import Worker

    logging.basicConfig(level=args.log_level,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    settings = WorkerSettings(tick_hz=args.tick_hz, substeps=args.substeps,
                              max_sessions=args.max_sessions, scale=args.scale,
                              solver_shape=args.solver_shape)
    stop = StopFlag()  # a signal handler may set it (threading.Event's lock can deadlock)
    stop_on_signals(stop)
    z = open_session(args.mode, args.connect, args.listen, args.config)
    worker = Worker(z, args.lab, args.worker_id, device=args.device, settings=settings)
    try:
        worker.start()
        print(f"worker {args.worker_id} ready", flush=True)
        stop.wait()
    finally:
        worker.close()
        z.close()
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="fillsim-worker", description=__doc__.splitlines()[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
