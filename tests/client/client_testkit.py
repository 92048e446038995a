"""Helpers of the client tests: server processes, a client loop on a thread.

Servers run as processes of their own (router mode on tcp/127.0.0.1:<free port>) so a test
can kill and restart them; the client connects in client mode, as in a lab.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

from fillsim.client.devices.base import Device
from fillsim.client.haptic import ClientConfig, HapticClient

LAB = "clientlab"


def wait_for(pred: Callable[[], object], timeout: float = 10.0, step: float = 0.02) -> object:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = pred()
        if value:
            return value
        time.sleep(step)
    raise AssertionError(f"condition not met within {timeout} s")


def spawn(args: list[str], ready: str | None = None, timeout: float = 120.0,
          module: bool = True) -> subprocess.Popen:
    """A Python module (or `-c` code) as a process; waits for `ready` on its stdout."""
    cmd = [sys.executable, "-m", *args] if module else [sys.executable, *args]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    if ready is None:
        return proc
    lines: list[str] = []
    end = time.monotonic() + timeout

    def read() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.append(line)

    threading.Thread(target=read, daemon=True).start()
    while time.monotonic() < end:
        if any(ready in line for line in lines):
            return proc
        if proc.poll() is not None:
            raise AssertionError(f"{args[0]} exited {proc.returncode}: {''.join(lines)[-2000:]}")
        time.sleep(0.05)
    proc.kill()
    raise AssertionError(f"{args[0]} not ready in {timeout} s: {''.join(lines)[-2000:]}")


ROUTER_CODE = """
import sys, time
from fillsim.zenoh_session import open_session
z = open_session("router", listen=[sys.argv[1]])
print("router ready", flush=True)
try:
    while True:
        time.sleep(1)
finally:
    z.close()
"""


def router(port: int) -> subprocess.Popen:
    """A bare zenoh router process on tcp/127.0.0.1:port (the lab network, to cut)."""
    return spawn(["-c", ROUTER_CODE, f"tcp/127.0.0.1:{port}"], ready="router ready",
                 timeout=60.0, module=False)


def stop(proc: subprocess.Popen, kill: bool = False) -> None:
    if proc.poll() is None:
        proc.kill() if kill else proc.terminate()
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def standin(port: int, session_id: str, *extra: str) -> subprocess.Popen:
    return spawn(["fillsim.client.standin", "--listen", f"tcp/127.0.0.1:{port}", "--lab", LAB,
                  "--session", session_id, *extra], ready="listening", timeout=60.0)


class ClientThread:
    """A HapticClient running its paced loop on a thread, for the test to watch."""

    def __init__(self, device: Device, port: int, session_id: str, token: bytes = bytes(16),
                 trace_ticks: int = 60_000, **config: Any) -> None:
        cfg = ClientConfig(lab=LAB, session_id=session_id, token=token,
                           connect=[f"tcp/127.0.0.1:{port}"], trace_ticks=trace_ticks, **config)
        self.client = HapticClient(cfg, device)
        self.stop = threading.Event()
        self.report: dict[str, Any] | None = None
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        try:
            self.report = self.client.run(stop=self.stop)
        except BaseException as exc:  # surfaced by join()
            self.error = exc

    def __enter__(self) -> ClientThread:
        self.client.open()
        self._thread.start()
        return self

    def join(self) -> dict[str, Any]:
        self.stop.set()
        self._thread.join(timeout=30)
        if self.error is not None:
            raise self.error
        assert self.report is not None
        return self.report

    def __exit__(self, *exc: object) -> None:
        if self._thread.is_alive():
            self.stop.set()
            self._thread.join(timeout=30)
        self.client.close()
