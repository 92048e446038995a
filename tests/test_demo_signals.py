"""`fillsim demo` stopped by a signal: its server and simulated student stop with it.

The QA report: SIGTERM mid-attempt left `fillsim serve` and `fillsim client` running as
orphans, holding the demo's ports. Each test runs the real demo in a subprocess, signals
it at one phase, and checks that its children are gone, their ports are free and (mid
attempt) the attempt is in the SQLite file as interrupted.
"""

from __future__ import annotations

import os
import queue
import signal
import socket
import sqlite3
import subprocess
import sys
import threading
import time
from pathlib import Path

from fillsim.ports import free_port

ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


def port_is_free(port: int) -> bool:
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
            return True
        except OSError:
            return False


def children_of(pid: int) -> set[int]:
    """Live processes whose parent is `pid` (from /proc)."""
    found = set()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()  # after "pid (comm) "
        if int(fields[1]) == pid and fields[0] != "Z":
            found.add(int(entry.name))
    return found


def alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2] != "Z"


class Demo:
    """The demo in its own session (so a cleanup can kill all of it), lines in a queue."""

    def __init__(self, tmp_path: Path) -> None:
        self.http_port, self.zenoh_port = free_port(), free_port()
        self.data_dir = tmp_path / "demo"
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "fillsim.cli", "demo", "--headless", "--port",
             str(self.http_port), "--zenoh-port", str(self.zenoh_port), "--data-dir",
             str(self.data_dir)],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=ENV,
            start_new_session=True)
        self.lines: queue.Queue[str] = queue.Queue()
        self.log: list[str] = []
        self.seen: set[int] = set()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put(line)

    def wait_for(self, text: str, timeout: float) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                line = self.lines.get(timeout=1.0)
            except queue.Empty:
                assert self.proc.poll() is None, "".join(self.log)[-4000:]
                continue
            self.log.append(line)
            if text in line:
                return
        raise AssertionError(f"no {text!r} within {timeout} s: {''.join(self.log)[-4000:]}")

    def wait_for_children(self, n: int, timeout: float = 60.0) -> set[int]:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            kids = children_of(self.proc.pid)
            self.seen |= kids
            if len(kids) >= n:
                return kids
            time.sleep(0.2)
        raise AssertionError(f"{len(self.seen)} children of the demo, not {n}")

    def output(self) -> str:
        while not self.lines.empty():
            self.log.append(self.lines.get())
        return "".join(self.log)

    def kill_all(self) -> None:
        """Test cleanup: whatever is left, in the demo's session and its children's."""
        for pid in {self.proc.pid, *self.seen}:
            try:
                os.killpg(pid, signal.SIGKILL)  # each is the leader of its own session
            except OSError:
                pass
        self.proc.wait()


def assert_all_stopped(demo: Demo, pids: set[int], rc: int, timeout: float = 90.0) -> None:
    exit_status = demo.proc.wait(timeout=timeout)
    end = time.monotonic() + 10.0
    # A process whose main thread has exited reads as a zombie while its other threads
    # still close their sockets: wait for the ports as well.
    while time.monotonic() < end and (any(alive(p) for p in pids) or not (
            port_is_free(demo.http_port) and port_is_free(demo.zenoh_port))):
        time.sleep(0.2)
    left = [p for p in pids if alive(p)]
    assert not left, f"still running after the demo stopped: {left}\n{demo.output()[-4000:]}"
    assert port_is_free(demo.http_port) and port_is_free(demo.zenoh_port)
    assert exit_status == rc, demo.output()[-4000:]


def test_sigterm_mid_attempt_stops_server_and_student_and_records_the_attempt(tmp_path):
    demo = Demo(tmp_path)
    try:
        demo.wait_for("the simulated student dispenses", timeout=800)
        pids = demo.wait_for_children(2)  # the server and the simulated student
        time.sleep(2.0)  # the student is in the attempt
        demo.proc.send_signal(signal.SIGTERM)
        assert_all_stopped(demo, pids, 128 + signal.SIGTERM)
        assert "stopped by SIGTERM" in demo.output()
        # The server stopped cleanly: the attempt is recorded, as interrupted.
        with sqlite3.connect(demo.data_dir / "fillsim.sqlite3") as db:
            rows = db.execute("SELECT status, end_reason FROM attempts").fetchall()
        assert rows == [("interrupted", "server stopped before the attempt ended")], rows
    finally:
        demo.kill_all()


def test_ctrl_c_while_the_server_starts_stops_it(tmp_path):
    demo = Demo(tmp_path)
    try:
        demo.wait_for("starting the server", timeout=120)
        pids = demo.wait_for_children(1)
        time.sleep(1.0)
        demo.proc.send_signal(signal.SIGINT)
        assert_all_stopped(demo, pids, 128 + signal.SIGINT)
        assert "Traceback" not in demo.output()
    finally:
        demo.kill_all()


def test_sigkill_of_the_demo_mid_attempt_still_stops_server_and_student(tmp_path):
    # No handler of the demo runs on SIGKILL: the kernel's parent-death signal sends its
    # children SIGTERM, their own clean stop (the children hold their ports otherwise).
    demo = Demo(tmp_path)
    try:
        demo.wait_for("the simulated student dispenses", timeout=800)
        pids = demo.wait_for_children(2)
        time.sleep(2.0)
        demo.proc.kill()
        assert_all_stopped(demo, pids, -signal.SIGKILL)
        with sqlite3.connect(demo.data_dir / "fillsim.sqlite3") as db:
            rows = db.execute("SELECT status, end_reason FROM attempts").fetchall()
        assert rows == [("interrupted", "server stopped before the attempt ended")], rows
    finally:
        demo.kill_all()
