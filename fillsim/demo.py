"""`fillsim demo`: the whole system on one machine, no GPU or haptic device needed.

Starts the lab server (`fillsim serve --role both`: hub, worker on Warp's CPU or GPU,
SQLite in a data folder), creates a demo cohort with a tutor and a student (random
passwords, printed), starts the student's attempt at the Class I exercise and runs a
simulated student (`fillsim client --device sim`) that dispenses, condenses layer by layer
and cures. Prints the URLs of the live view and the tutor dashboard, and when the attempt
ends its scores and the report URL.

    fillsim demo                        # keeps serving after the attempt; Ctrl-C stops
    fillsim demo --headless --seconds 60   # the student runs 60 s, prints scores, exits 0

`--seconds` is wall-clock time, so a run takes as long as asked on any machine; where the
simulation runs slower than real time (Warp's CPU device) that is less simulated attempt,
and the demo says so next to the scores. SIGINT, SIGTERM or SIGHUP at any phase stop the
simulated student and then the server cleanly (a running attempt is recorded as
interrupted); the children run in sessions of their own so that only the demo signals them,
in that order.
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.parse
import urllib.request
from pathlib import Path
from typing import Any

from fillsim.arguments import number, port
from fillsim.parent_watch import child_env
from fillsim.ports import free_port
from fillsim.schemas.scores import FRACTION_UNITS

DEMO_LAB = "demo"
START_TIMEOUT_S = 900.0  # first start compiles Warp kernels; a slow CPU takes minutes
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
STUDENT_STOP_S = 10.0  # the client stops within a tick of SIGTERM; then it is killed


class DemoError(RuntimeError):
    pass


class DemoStopped(Exception):
    """A stop signal arrived: unwind to run()'s cleanup, which stops the children."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--headless", action="store_true",
                        help="no interactive serving after the attempt: print scores and exit")
    parser.add_argument("--seconds", type=number(0.0, what="seconds"), default=0.0,
                        help="wall-clock seconds the simulated student runs once the scene is "
                             "built (0: the whole trajectory); where the simulation is slower "
                             "than real time that is less simulated attempt")
    parser.add_argument("--port", type=port(allow_zero=True), default=8000,
                        help="HTTP port (0: a free one)")
    parser.add_argument("--zenoh-port", type=port(allow_zero=True), default=0,
                        help="zenoh port (0: a free one)")
    parser.add_argument("--data-dir", default="data/demo", help="folder of the SQLite database")
    parser.add_argument("--exercise", default="class1_molar", type=_builtin_exercise,
                        help="built-in exercise the simulated student attempts "
                             "(default: class1_molar)")
    parser.add_argument("--device", default=None, help="Warp device (default: GPU if present)")


def _builtin_exercise(name: str) -> str:
    # checked before the server starts (minutes of kernel compiles on a first run)
    from fillsim.server.exercise.model import builtin_exercises  # noqa: PLC0415

    names = builtin_exercises()
    if name not in names:
        raise argparse.ArgumentTypeError(
            f"no built-in exercise {name!r}; choose from {', '.join(names)}")
    return name


def _check_port_free(port_number: int, flag: str) -> None:
    """Refuse a port another program listens on: its health check would answer for ours.

    SO_REUSEADDR as the servers bind: a port left in TIME_WAIT is free, a listener is not.
    """
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port_number))
        except OSError as exc:
            raise DemoError(f"port {port_number} is in use ({exc.strerror}): stop what "
                            f"listens there or pick another with {flag} (0: a free one)"
                            ) from None


def _say(text: str) -> None:
    print(f"demo: {text}", flush=True)


class Api:
    """The hub's REST API through the stdlib, as any client of it would call it."""

    def __init__(self, base: str) -> None:
        self.base = base.rstrip("/")

    def call(self, method: str, path: str, body: Any = None, jwt: str | None = None,
             form: dict[str, str] | None = None, timeout: float = 30.0) -> Any:
        headers = {}
        data = None
        if form is not None:
            data = urllib.parse.urlencode(form).encode()
            headers["Content-Type"] = "application/x-www-form-urlencoded"
        elif body is not None:
            data = json.dumps(body).encode()
            headers["Content-Type"] = "application/json"
        if jwt:
            headers["Authorization"] = f"Bearer {jwt}"
        req = urllib.request.Request(self.base + path, data=data, headers=headers,
                                     method=method)
        try:
            with urllib.request.urlopen(req, timeout=timeout) as resp:
                raw = resp.read()
                return json.loads(raw) if raw else None
        except urllib.error.HTTPError as exc:
            detail = exc.read().decode(errors="replace")[:300]
            raise DemoError(f"{method} {path}: {exc.code} {detail}") from exc

    def login(self, username: str, password: str) -> str:
        reply = self.call("POST", "/api/auth/token",
                          form={"username": username, "password": password})
        return str(reply["access_token"])

    def healthy(self) -> bool:
        try:
            return self.call("GET", "/api/health", timeout=2.0) is not None
        except (OSError, DemoError):
            return False


class ServerProcess:
    """`fillsim serve --role both` as a child process, its log lines shown with a prefix.

    Listed in `children` before it starts, so that run()'s cleanup stops it whenever a
    signal arrives."""

    def __init__(self, args: argparse.Namespace, http_port: int, zenoh_port: int,
                 children: list[Any]) -> None:
        self.proc: subprocess.Popen[str] | None = None
        children.append(self)
        self.endpoint = f"tcp/127.0.0.1:{zenoh_port}"
        cmd = [sys.executable, "-m", "fillsim.cli", "serve", "--role", "both",
               "--port", str(http_port), "--data-dir", args.data_dir, "--lab", DEMO_LAB,
               "--listen", self.endpoint, "--log-level", "WARNING"]
        if args.device:
            cmd += ["--device", args.device]
        env = child_env({**os.environ, "FILLSIM_ENVIRONMENT": "development",
                         "PYTHONUNBUFFERED": "1"})
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True, env=env, start_new_session=True)
        self._reader = threading.Thread(target=self._relay, daemon=True)
        self._reader.start()

    def _relay(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            print(f"  server | {line.rstrip()}", flush=True)

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self) -> None:
        """SIGTERM: uvicorn's shutdown runs the hub's, which marks live attempts interrupted."""
        if self.proc is not None and self.alive():
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def _create_admin(data_dir: str, username: str, password: str) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "fillsim.cli", "admin", "create-admin", "--username", username,
         "--data-dir", data_dir],
        input=password + "\n", text=True, capture_output=True,
        env={**os.environ, "FILLSIM_ENVIRONMENT": "development"},
    )
    if proc.returncode != 0 and "exists" not in (proc.stdout + proc.stderr):
        raise DemoError(f"create-admin failed: {proc.stdout}{proc.stderr}")


def _wait(what: str, ready, server: ServerProcess, timeout: float) -> None:
    t0 = time.monotonic()
    last = 0.0
    while True:
        # Alive first: a ready() answered after our child died came from someone else.
        if not server.alive():
            raise DemoError(f"the server exited ({server.proc.returncode}) while waiting "
                            f"for {what}; its log is above")
        if ready():
            return
        waited = time.monotonic() - t0
        if waited > timeout:
            raise DemoError(f"gave up waiting for {what} after {timeout:.0f} s")
        if waited - last >= 15:
            last = waited
            _say(f"still waiting for {what} ({waited:.0f} s)")
        time.sleep(0.5)


def _setup_people(api: Api, admin_jwt: str, exercise: str) -> dict[str, Any]:
    """A demo cohort, a tutor and a student with fresh random passwords."""
    stamp = secrets.token_hex(3)
    cohort = api.call("POST", "/api/cohorts", {"name": f"Demo lab {stamp}"}, admin_jwt)
    people: dict[str, Any] = {"cohort_id": cohort["id"]}
    for role in ("tutor", "student"):
        username = f"demo-{role}-{stamp}"
        password = secrets.token_urlsafe(12)
        user = api.call("POST", "/api/users", {"username": username, "password": password,
                                               "role": role, "cohort_id": cohort["id"],
                                               "full_name": f"Demo {role}"}, admin_jwt)
        people[role] = {"username": username, "password": password, "id": user["id"]}
    api.call("POST", "/api/assignments", {"exercise": exercise, "cohort_id": cohort["id"]},
             admin_jwt)
    return people


def _simulation_rate(api: Api, sid: str, jwt: str, wait_s: float = 2.0) -> float:
    """Simulated seconds per wall second of the session's worker, from its stats over a
    short wait: 1 on a GPU host, less on Warp's CPU device (told to the user; the
    simulated student itself follows the rate as it changes, `--pace auto`)."""
    def sim_time() -> float | None:
        stats = api.call("GET", f"/api/sessions/{sid}", jwt=jwt).get("stats") or {}
        value = stats.get("sim_time")
        return float(value) if isinstance(value, int | float) else None

    t0, s0 = time.monotonic(), sim_time()
    time.sleep(wait_s)
    s1, t1 = sim_time(), time.monotonic()
    if s0 is None or s1 is None or s1 <= s0:
        return 1.0
    return max(0.01, min(1.0, (s1 - s0) / (t1 - t0)))


class StudentProcess:
    """The simulated student: `fillsim client --device sim` along the Class I trajectory."""

    def __init__(self, started: dict[str, Any], endpoint: str, seconds: float,
                 children: list[Any]) -> None:
        self.proc: subprocess.Popen[bytes] | None = None
        children.append(self)
        self.proc = subprocess.Popen(_student_command(started, endpoint, seconds),
                                     env=child_env(dict(os.environ)), start_new_session=True)

    def wait(self) -> int:
        assert self.proc is not None
        return self.proc.wait()

    def stop(self) -> None:
        """SIGTERM: the client zeroes the force and closes its link, then exits."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=STUDENT_STOP_S)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def _student_command(started: dict[str, Any], endpoint: str, seconds: float) -> list[str]:
    anchor = started.get("scene", {}).get("cavity_anchor")
    cmd = [sys.executable, "-m", "fillsim.cli", "client", "--device", "sim",
           "--trajectory", "class1_fill", f"--server={endpoint}", f"--lab={started['lab']}",
           f"--session={started['session_id']}", f"--token={started['token_hex']}",
           "--no-realtime"]
    if anchor:
        cmd.append("--anchor=" + ",".join(f"{v:.6f}" for v in anchor))
    if seconds > 0:
        cmd += ["--seconds", f"{seconds:g}"]
    # The student's script follows the simulation's pace (slower than real time on a
    # CPU, and slower as the scene fills): presses and cures last as written, in sim time.
    cmd.append("--pace=auto")
    return cmd


def _shown_value(value: Any, unit: str) -> tuple[str, str]:
    """A score's value and unit as a person reads them: fractions in per cent (as the web
    views show them, past 100 % too), counts and others as recorded."""
    if isinstance(value, bool) or not isinstance(value, float | int):
        return str(value), unit
    if unit in FRACTION_UNITS:
        return f"{100.0 * value:.3g}", "%"
    return f"{value:.3g}", unit


def _print_scores(scores: dict[str, Any] | None) -> None:
    """One line per score: value, band and the clinical criterion it stands for."""
    if not scores:
        _say("no scores were recorded")
        return
    body = scores.get("data", scores)
    _say("scores of the attempt:")
    for item in body.get("items", []):
        shown, unit = _shown_value(item.get("value"), item.get("unit", ""))
        print(f"    {item.get('name', '?'):<24} {shown:>9} {unit:<6} "
              f"{item.get('band', ''):<7} {item.get('criterion', '')}", flush=True)
    if "overall" in body:
        print(f"    {'overall':<24} {body['overall']:>9}", flush=True)
    cond = body.get("condensation") or {}
    if cond:
        print(f"    peak tool force {cond.get('peak_force_n', 0.0):.2f} N, "
              f"excessive-force events {cond.get('excessive_events', 0)}", flush=True)


def _raise_on_stop_signals() -> dict[int, Any]:
    """From now on a stop signal raises DemoStopped in the main thread; returns the old
    handlers. Installed before any child starts, so no phase can leave one behind."""
    def stop(signum: int, _frame: Any) -> None:
        raise DemoStopped(signum)

    # A signal ignored on the way in stays ignored (SIGHUP under nohup).
    return {sig: signal.signal(sig, stop) for sig in STOP_SIGNALS
            if signal.getsignal(sig) is not signal.SIG_IGN}


def _demo_admin(data_dir: str) -> tuple[str, str]:
    """The demo admin's name and password, creating the admin in a fresh data folder."""
    admin_user = "demo-admin"
    folder = Path(data_dir)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DemoError(f"cannot create the data folder {data_dir}: {exc.strerror}") from None
    secret = folder / ".demo-admin"  # the demo admin's password, 0600
    if secret.exists():
        return admin_user, secret.read_text().strip()
    admin_password = secrets.token_urlsafe(16)
    _say(f"data folder {data_dir} (SQLite); creating the demo admin")
    _create_admin(data_dir, admin_user, admin_password)
    secret.write_text(admin_password)
    secret.chmod(0o600)
    return admin_user, admin_password


def _sim_time(api: Api, sid: str, jwt: str) -> float | None:
    """Simulated seconds of the session so far (None: the hub does not say)."""
    try:
        stats = api.call("GET", f"/api/sessions/{sid}", jwt=jwt).get("stats") or {}
    except DemoError:
        return None
    value = stats.get("sim_time")
    return float(value) if isinstance(value, int | float) else None


def run(args: argparse.Namespace) -> int:
    previous_handlers = _raise_on_stop_signals()
    children: list[ServerProcess | StudentProcess] = []
    try:
        return _run(args, children)
    except DemoError as exc:
        print(f"demo: {exc}", file=sys.stderr)
        return 1
    except DemoStopped as exc:
        _say(f"stopped by {exc}; stopping the simulated student and the server")
        return 128 + exc.signum
    finally:
        # A second signal must not cut this short and orphan a child.
        for sig in previous_handlers:
            signal.signal(sig, signal.SIG_IGN)
        for child in reversed(children):
            child.stop()  # the student first, then the server (it records the attempt)
        for sig, handler in previous_handlers.items():
            signal.signal(sig, handler)


def _run(args: argparse.Namespace, children: list[Any]) -> int:
    http_port = args.port or free_port()
    zenoh_port = args.zenoh_port or free_port()
    _check_port_free(http_port, "--port")
    _check_port_free(zenoh_port, "--zenoh-port")
    base = f"http://127.0.0.1:{http_port}"
    api = Api(base)
    admin_user, admin_password = _demo_admin(args.data_dir)
    _say("starting the server; the first start compiles the Warp kernels (a minute or more)")
    server = ServerProcess(args, http_port, zenoh_port, children)
    _wait("the HTTP API", api.healthy, server, 120.0)
    admin_jwt = api.login(admin_user, admin_password)
    _wait("a simulation worker", lambda: bool(api.call("GET", "/api/workers",
                                                       jwt=admin_jwt)), server, 120.0)
    people = _setup_people(api, admin_jwt, args.exercise)
    student, tutor = people["student"], people["tutor"]
    student_jwt = api.login(student["username"], student["password"])
    _say(f"starting the student's attempt at {args.exercise} (builds the scene)")
    started = api.call("POST", "/api/sessions", {"exercise": args.exercise}, student_jwt,
                       timeout=START_TIMEOUT_S)
    sid = started["session_id"]
    _say(f"live view       {base}/student.html?session={sid}")
    _say(f"tutor dashboard {base}/tutor.html")
    _say(f"log in as student {student['username']} / {student['password']}")
    _say(f"log in as tutor   {tutor['username']} / {tutor['password']}")
    rate = _simulation_rate(api, sid, student_jwt)
    if rate < 0.95:
        _say(f"the simulation runs at {rate:.2f}x real time here; the simulated student "
             "follows its pace (the whole filling takes a few minutes)")
    _say("the simulated student dispenses, condenses layer by layer and cures")
    t0 = time.monotonic()
    rc = StudentProcess(started, server.endpoint, args.seconds, children).wait()
    ran_s = time.monotonic() - t0
    if rc != 0:
        _say(f"the simulated student exited with {rc}")
    if args.seconds > 0 and ran_s >= args.seconds - 1.0:
        simulated = _sim_time(api, sid, student_jwt)
        shown = "" if simulated is None else f" ({simulated:.1f} s of simulated attempt)"
        _say(f"stopped the simulated student after {args.seconds:g} s{shown}, as --seconds "
             "asked: the scores are of the filling as far as it got")
    try:
        api.call("POST", f"/api/sessions/{sid}/end", {}, student_jwt, timeout=120.0)
    except DemoError as exc:
        _say(f"ending the attempt: {exc}")
    scores = None
    for _ in range(120):  # the worker's final scores reach the store asynchronously
        try:
            scores = api.call("GET", f"/api/sessions/{sid}/scores", jwt=student_jwt)
            break
        except DemoError:
            time.sleep(0.5)
    _print_scores(scores)
    _say(f"report          {base}/report.html?student={student['id']}&session={sid}")
    if not args.headless:
        _say("serving on; Ctrl-C stops the demo")
        try:
            while server.alive():
                time.sleep(0.5)
        except DemoStopped:
            pass  # the documented way to end an interactive demo: not an error
    return 0 if scores else 1
