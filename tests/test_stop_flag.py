"""Stop signals that come in bursts stop a command cleanly (fillsim/stop_flag.py).

The demo's simulated student, sent SIGTERM twice in a row (its parent's death signal and
the demo's own), hung in its handler 1 run in ~20: threading.Event.set() takes a lock,
and the second signal ran the handler again inside the first. A real child process here
installs the handlers as `fillsim client`, `fillsim serve` and the worker do, and is
flooded with SIGTERM.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from fillsim.stop_flag import StopFlag, stop_on_signals

CHILD = """
import time
from fillsim.stop_flag import StopFlag, stop_on_signals
stop = StopFlag()
stop_on_signals(stop)
print("ready", flush=True)
while not stop.wait(0.01):
    pass
time.sleep(0.2)  # the command's own stop path, while more signals arrive
print("stopped by", stop.signum, flush=True)
"""


@pytest.mark.parametrize("trial", range(6))
def test_a_flood_of_sigterm_stops_the_process(trial: int) -> None:
    child = subprocess.Popen([sys.executable, "-c", CHILD], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None and child.stdout.readline().strip() == "ready"
        for _ in range(3000):  # as fast as the kernel takes them
            try:
                os.kill(child.pid, signal.SIGTERM)
            except ProcessLookupError:
                break
        out, _ = child.communicate(timeout=10)
        assert child.returncode == 0
        assert out.strip() == f"stopped by {int(signal.SIGTERM)}"
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()


def test_wait_returns_at_the_timeout_or_once_set() -> None:
    flag = StopFlag()
    t0 = time.monotonic()
    assert flag.wait(0.12) is False
    assert 0.1 <= time.monotonic() - t0 < 1.0
    threading.Timer(0.1, flag.set).start()  # another thread: no signal number
    assert flag.wait(5.0) is True and flag.is_set() and flag.signum is None


def test_the_first_signal_is_the_one_named() -> None:
    flag = StopFlag()
    old = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        stop_on_signals(flag)
        signal.raise_signal(signal.SIGINT)
        signal.raise_signal(signal.SIGTERM)
        assert flag.is_set() and flag.signum == signal.SIGINT
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
