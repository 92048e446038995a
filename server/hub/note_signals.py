"""Which live attempts' notes changed, for the viewers on their frame sockets.

A tutor's note (added, corrected or deleted) and its student's reading of it bump the
session's count here once the change is committed; each frame socket of the session
watches the count and sends a NotesChanged text when it moves, so the live view asks for
the notes at once instead of at its next poll. Counts are kept only while a socket
watches (one that connects asks for the notes anyway).
"""

from __future__ import annotations

import asyncio
import threading

Waiter = tuple[asyncio.AbstractEventLoop, asyncio.Event]


class NoteSignals:
    def __init__(self) -> None:
        self._lock = threading.Lock()  # bumps come from the routes' worker threads
        self._counts: dict[str, int] = {}
        self._waiters: dict[str, set[Waiter]] = {}

    def watch(self, session_id: str, loop: asyncio.AbstractEventLoop,
              event: asyncio.Event) -> None:
        with self._lock:
            self._waiters.setdefault(session_id, set()).add((loop, event))
            self._counts.setdefault(session_id, 0)

    def unwatch(self, session_id: str, loop: asyncio.AbstractEventLoop,
                event: asyncio.Event) -> None:
        with self._lock:
            waiters = self._waiters.get(session_id)
            if waiters is None:
                return
            waiters.discard((loop, event))
            if not waiters:
                del self._waiters[session_id]
                del self._counts[session_id]

    def count(self, session_id: str) -> int:
        with self._lock:
            return self._counts.get(session_id, 0)

    def bump(self, session_id: str) -> None:
        """The session's notes changed (call after the change is committed)."""
        with self._lock:
            waiters = self._waiters.get(session_id)
            if not waiters:
                return
            self._counts[session_id] += 1
            for loop, event in waiters:
                loop.call_soon_threadsafe(event.set)
