"""`fillsim serve`: run a lab's hub (HTTP, SQLite, placement), a worker (one GPU), or both.

By default one process is both, and the lab's zenoh router (`--zenoh-mode router
--listen tcp/0.0.0.0:7447`). A worker on another host joins with `--role worker
--connect tcp/<hub>:7447`. SIGTERM/SIGINT stop cleanly: attempts still running are
recorded as interrupted.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import socket
import sys
import threading
from typing import TYPE_CHECKING

from fillsim.server.worker.run_worker import add_tuning_arguments

from fillsim.arguments import endpoint, port, zenoh_config_file
from fillsim.stop_flag import StopFlag, stop_on_signals

if TYPE_CHECKING:
    from fillsim.server.settings import Settings

log = logging.getLogger("fillsim.serve")


class StartRefused(ValueError):
    """A setting or the machine rules the start out; the message says what to change."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--role", choices=("both", "hub", "worker"), default="both")
    parser.add_argument("--host", default="127.0.0.1", help="HTTP address (default 127.0.0.1)")
    parser.add_argument("--port", type=port(), default=8000, help="HTTP port (default 8000)")
    parser.add_argument("--zenoh-mode", choices=("router", "peer", "client"), default=None,
                        help="default: router for both/hub, peer for worker")
    parser.add_argument("--listen", action="append", default=None, metavar="ENDPOINT",
                        type=endpoint(listen=True),
                        help="zenoh listen endpoint (repeatable; default tcp/0.0.0.0:7447 "
                             "for both/hub)")
    parser.add_argument("--connect", action="append", default=None, metavar="ENDPOINT",
                        type=endpoint(),
                        help="zenoh endpoint to connect to (repeatable), e.g. tcp/hub:7447")
    parser.add_argument("--zenoh-config", type=zenoh_config_file, default=None,
                        help="zenoh JSON5 config file")
    parser.add_argument("--data-dir", default=None, help="folder of the database (hub)")
    parser.add_argument("--lab", default=None, help="lab name in the zenoh keys")
    parser.add_argument("--worker-id", default=None, help="default: <host>-<pid>")
    parser.add_argument("--device", default=None, help="Warp device, e.g. cpu or cuda:0")
    add_tuning_arguments(parser, from_settings=True)
    parser.add_argument("--log-level", default=os.environ.get("FILLSIM_LOG_LEVEL", "INFO"))


def _settings(args: argparse.Namespace):
    from fillsim.server.settings import Settings

    overrides: dict = {}
    if args.data_dir:
        overrides["data_dir"] = args.data_dir
    if args.lab:
        overrides["lab"] = args.lab
    mode = args.zenoh_mode or ("peer" if args.role == "worker" else None)
    if mode:
        overrides["zenoh_mode"] = mode
    if args.listen is not None:
        overrides["zenoh_listen"] = args.listen
    elif args.role == "worker":
        overrides["zenoh_listen"] = []
    if args.connect is not None:
        overrides["zenoh_connect"] = args.connect
    if args.zenoh_config:
        overrides["zenoh_config_file"] = args.zenoh_config
    if args.tick_hz is not None:
        overrides["tick_hz"] = args.tick_hz
    if args.solver_shape is not None:
        overrides["solver_shape"] = args.solver_shape
    return Settings(**overrides)


def _one_line(exc: Exception) -> str:
    """A pydantic ValidationError (many lines) as `field: message; ...`, others as they are."""
    errors = getattr(exc, "errors", None)
    if not callable(errors):
        return str(exc)
    return "; ".join(f"{'.'.join(str(p) for p in e['loc']) or 'settings'}: {e['msg']}"
                     for e in errors())


def _worker_settings(settings, args: argparse.Namespace):
    from fillsim.server.worker import WorkerSettings

    return WorkerSettings(tick_hz=settings.tick_hz, max_sessions=args.max_sessions,
                          substeps=args.substeps, scale=args.scale,
                          idle_pause_after_s=settings.idle_pause_s,
                          idle_end_after_s=settings.idle_end_s,
                          held_pause_end_after_s=settings.held_pause_end_s,
                          solver_shape=settings.solver_shape)


def _check_start(args: argparse.Namespace, settings: Settings) -> None:
    """Everything a start can be refused for, before zenoh opens or kernels compile."""
    config = settings.zenoh_config_file
    if config is not None and not os.path.isfile(config):  # zenoh's error names no file
        raise StartRefused(f"FILLSIM_ZENOH_CONFIG_FILE: no zenoh config file at {config!r}")
    if args.role in ("both", "hub"):
        try:
            family = socket.getaddrinfo(args.host, args.port, type=socket.SOCK_STREAM)[0][0]
            with socket.socket(family) as probe:  # as uvicorn binds: TIME_WAIT is free,
                probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # a listener not
                probe.bind((args.host, args.port))
        except OSError as exc:
            raise StartRefused(f"cannot serve HTTP on {args.host}:{args.port}: "
                               f"{exc.strerror} (is another server on port {args.port}?)"
                               ) from None
    if args.role in ("both", "worker") and args.device:
        from fillsim.server.warp_devices import check_device

        check_device(args.device)


def _worker_id(args: argparse.Namespace) -> str:
    if args.worker_id:
        return args.worker_id
    host = "".join(c if c.isalnum() or c in "_-" else "-" for c in socket.gethostname())
    return f"{host[:40] or 'worker'}-{os.getpid()}"


def _start_worker(session, settings, worker_settings, args: argparse.Namespace):
    from fillsim.server.worker import Worker

    worker = Worker(session, settings.lab, _worker_id(args), device=args.device,
                    settings=worker_settings)

    failed = threading.Event()

    def start() -> None:
        try:
            worker.start()
            kind = "GPU" if worker.is_gpu else "CPU"
            print(f"fillsim: worker {worker.worker_id} on {kind}: {worker.device_name}",
                  flush=True)
        except Exception:
            log.exception("the worker did not start")
            failed.set()

    # Kernel compilation may take minutes on a first start: serve HTTP meanwhile.
    threading.Thread(target=start, name="fillsim-worker-start", daemon=True).start()
    return worker, failed


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(level=args.log_level.upper(),
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    for noisy in ("uvicorn.access", "alembic"):
        logging.getLogger(noisy).setLevel(logging.WARNING)
    try:
        settings = _settings(args)
        worker_settings = _worker_settings(settings, args)
        _check_start(args, settings)
    except ValueError as exc:  # pydantic's ValidationError is one too
        print(f"fillsim serve: {_one_line(exc)}", file=sys.stderr)
        return 2
    import zenoh

    from fillsim.zenoh_session import open_session

    try:
        session = open_session(settings.zenoh_mode, settings.zenoh_connect,
                               settings.zenoh_listen, settings.zenoh_config_file)
    except zenoh.ZError as exc:  # e.g. the listen port is taken
        print(f"fillsim serve: zenoh: {str(exc).split(' at /')[0]}", file=sys.stderr)
        return 2
    print(f"fillsim: zenoh {settings.zenoh_mode}, listen {settings.zenoh_listen or '-'}, "
          f"connect {settings.zenoh_connect or '-'}, lab {settings.lab}", flush=True)
    worker = None
    failed: threading.Event | None = None  # set if this process's worker fails to start
    try:
        if args.role in ("both", "worker"):
            worker, failed = _start_worker(session, settings, worker_settings, args)
        if args.role == "worker":
            return _wait_for_signal(failed)
        return _serve_http(settings, session, args, failed)
    finally:
        if worker is not None:
            worker.close()
        session.close()


def _wait_for_signal(failed: threading.Event) -> int:
    """Until SIGTERM/SIGINT (0), or 1 if the worker fails to start: a worker-only process
    without its worker would look alive to systemd while serving nothing."""
    stop = StopFlag()  # a signal handler may set it (threading.Event's lock can deadlock)
    stop_on_signals(stop)
    print("fillsim: worker running; SIGTERM or Ctrl-C stops it", flush=True)
    while not stop.wait(0.5):
        if failed.is_set():
            print("fillsim serve: the worker did not start (see the log above)",
                  file=sys.stderr)
            return 1
    return 0


def _serve_http(settings, session, args: argparse.Namespace,
                worker_failed: threading.Event | None = None) -> int:
    """Serve the web app and API until a stop signal (0). With --role both, a worker that
    fails to start stops it too (1): this machine is then the lab's only worker, and a
    hub that only answers 503 to every session start would look alive to systemd, which
    restarts it (a transient failure heals) and shows the reason in the journal."""
    import uvicorn
    from fillsim.server.api import create_app

    app = create_app(settings, zenoh_session=session)
    base = f"http://{args.host}:{args.port}"
    print(f"fillsim: hub of lab {settings.lab}, database {settings.db_path}", flush=True)
    print(f"fillsim: web app {base}/   API {base}/api/docs   metrics {base}/api/metrics",
          flush=True)
    config = uvicorn.Config(app, host=args.host, port=args.port, log_level="warning",
                            lifespan="on")
    server = uvicorn.Server(config)
    # uvicorn re-raises the stop signal after its shutdown; with a handler of ours in
    # place that re-raise returns here, so the worker and zenoh close and we exit 0.
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: None)
    if worker_failed is not None:
        def stop_on_worker_failure() -> None:
            worker_failed.wait()
            server.should_exit = True

        threading.Thread(target=stop_on_worker_failure, name="fillsim-worker-watch",
                         daemon=True).start()
    server.run()  # handles SIGTERM/SIGINT: the lifespan marks live attempts interrupted
    if worker_failed is not None and worker_failed.is_set():
        print("fillsim serve: the worker did not start (see the log above), so no session "
              "could run here; stopped. `--role hub` serves the web app and reports "
              "without a worker", file=sys.stderr)
        return 1
    return 0 if server.started else 1
