"""A stop request that a signal handler may set.

Python runs a signal handler in the main thread between two bytecodes, also inside another
handler. A handler calling `threading.Event.set()` takes the event's lock; a second signal
landing while the first handler holds it runs the handler again, which waits for that lock
forever. That hung the demo's simulated student when it was sent SIGTERM twice in a row
(its parent's death signal, then the demo's own): 1 run in ~20, and half of the runs of a
flood of SIGTERMs. `StopFlag.set` is a plain attribute store, with nothing to wait for.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Iterable

STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)
POLL_S = 0.05  # how often wait() looks at the flag: a stop is seen within this


class StopFlag:
    """`is_set()` once a signal (or any thread) has called `set()`; `signum`: the first
    signal's number, None when a thread set it."""

    def __init__(self) -> None:
        self._set = False
        self.signum: int | None = None

    def set(self, signum: int | None = None, _frame: object = None) -> None:
        """Also the signal handler itself (`signal.signal(sig, flag.set)`)."""
        if self.signum is None and signum is not None:
            self.signum = signum
        self._set = True

    def is_set(self) -> bool:
        return self._set

    def wait(self, timeout: float | None = None) -> bool:
        """Until set (True) or `timeout` seconds have passed (False); polls the flag (a
        sleep that a signal interrupts resumes after its handler has run)."""
        end = None if timeout is None else time.monotonic() + timeout
        while not self._set:
            left = POLL_S if end is None else end - time.monotonic()
            if left <= 0:
                return False
            time.sleep(min(left, POLL_S))
        return True


def stop_on_signals(flag: StopFlag, signals: Iterable[int] = STOP_SIGNALS) -> None:
    """Each of `signals` sets `flag`, however many arrive and however close together."""
    for sig in signals:
        signal.signal(sig, flag.set)
