"""WebSockets of live sessions: particle frames to viewers, poses from the browser.

`/api/sessions/{sid}/frames?token=<jwt>&rate=<Hz>` sends the STATIC scene once, then
whenever the socket is free one FRAME with everything the viewer lacks (latest wins).
A viewer that acknowledges frames (FrameAck text messages) has at most FRAME_ACK_WINDOW
of them in flight: a free socket only means the kernel took the bytes, and a slow
browser would otherwise see seconds-old states from its receive queue.
A NotesChanged text tells the viewer that the attempt's notes changed (hub/note_signals.py).
`/api/sessions/{sid}/drive?token=<jwt>` takes JSON PoseInput messages from the
session's own student and answers each with a JSON PoseAccepted (latest force).
Refusals close the socket with 4401 (no valid token), 4403 (not yours), 4404 (no such
session), 4409 (not live) or 4503 (worker unavailable). An open socket checks its token
again every TOKEN_RECHECK_S, with the same validation as every HTTP request, and closes
with 4401 once it expired or was revoked (logout, password change).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import time
from dataclasses import dataclass

from fastapi import APIRouter, Query, WebSocket, WebSocketDisconnect
from fillsim.schemas import wire
from fillsim.schemas.api import FRAME_ACK_WINDOW, FrameAck, NotesChanged, PoseAccepted, PoseInput
from fillsim.server.api.deps import can_see_student, user_from_token
from fillsim.server.api.routes.sessions import force_reading
from fillsim.server.hub import HubError
from fillsim.server.hub.relay import ViewerCursor
from fillsim.server.store import attempts as attempt_queries
from pydantic import ValidationError

log = logging.getLogger(__name__)
router = APIRouter()

MAX_RATE_HZ = 60.0
MIN_RATE_HZ = 0.2
# A viewer whose receipts stopped (a lost one, a stuck page) still gets the latest state
# this often, as a slow thumbnail, instead of a frozen view.
RECEIPT_WAIT_S = 2.0
TOKEN_RECHECK_S = 30.0  # a logged-out viewer is cut off within this


def _authorise(websocket: WebSocket, session_id: str, token: str, own_only: bool):
    """(code, reason, attempt row, user) on the caller's thread: it queries SQLite."""
    state = websocket.app.state
    with state.store.engine.connect() as conn:
        conn.info["read_only"] = True
        try:
            user = user_from_token(conn, token, state.settings) if token else None
            if user is None:
                return 4401, "not authenticated", None, None
            replay = websocket.app.state.hub.replays.get(session_id)
            if replay is not None:  # a re-simulation: watched like its attempt, never driven
                if own_only:
                    return 4403, "a replay is not driven", None, user
                if not can_see_student(conn, user, replay.student_id):
                    return 4403, "not one of your students", None, user
                return 0, "", replay, user
            row = attempt_queries.by_session(conn, session_id)
            if row is None:
                return 4404, "no such session", None, user
            if own_only and row.student_id != user.id:
                return 4403, "only the session's student may drive it", None, user
            if not can_see_student(conn, user, row.student_id):
                return 4403, "not one of your students", None, user
            return 0, "", row, user
        finally:
            conn.info.pop("read_only", None)


def _token_valid(websocket: WebSocket, token: str) -> bool:
    state = websocket.app.state
    with state.store.engine.connect() as conn:
        conn.info["read_only"] = True
        try:
            return user_from_token(conn, token, state.settings) is not None
        finally:
            conn.info.pop("read_only", None)


async def watch_token(websocket: WebSocket, token: str) -> None:
    """Close the socket with 4401 once its token is no longer valid."""
    while True:
        await asyncio.sleep(TOKEN_RECHECK_S)
        if not await asyncio.to_thread(_token_valid, websocket, token):
            with contextlib.suppress(RuntimeError, WebSocketDisconnect):
                await websocket.close(4401, "token expired or revoked")
            return


@dataclass
class Receipts:
    """What a viewer has acknowledged (FrameAck): flow control starts with its first."""

    acked: int = -1  # highest FRAME seq the viewer has applied; -1: it sends no receipts

    def window_full(self, sent_seq: int) -> bool:
        return self.acked >= 0 and sent_seq - self.acked >= FRAME_ACK_WINDOW


async def read_receipts(websocket: WebSocket, receipts: Receipts,
                         changed: asyncio.Event) -> None:
    """Read the viewer's FrameAck messages until it disconnects; a receipt wakes the
    sender (it may be holding back frames for it). Anything else is answered with an
    error text and otherwise ignored."""
    try:
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                return
            try:
                ack = FrameAck.model_validate_json(message.get("text") or message["bytes"])
            except (ValidationError, KeyError, TypeError):
                await websocket.send_text(json.dumps(
                    {"error": 'expected a FrameAck: {"ack": <FRAME seq>}'}))
                continue
            if ack.ack > receipts.acked:
                receipts.acked = ack.ack
                changed.set()
    except (WebSocketDisconnect, RuntimeError):
        return


@router.websocket("/sessions/{session_id}/frames")
async def session_frames(
    websocket: WebSocket, session_id: str,
    token: str = Query(default="", max_length=4096),
    rate: float = Query(default=MAX_RATE_HZ),
) -> None:
    await websocket.accept()
    hub = websocket.app.state.hub
    code, reason, row, _ = await asyncio.to_thread(_authorise, websocket, session_id, token,
                                                   False)
    if code:
        await websocket.close(code, reason)
        return
    view = hub.relay.peek(session_id)
    if view is None:
        await websocket.close(4409, "session is not live")
        return
    try:
        static = await asyncio.to_thread(hub.static, session_id)
    except HubError as exc:
        await websocket.close(4503, exc.detail[:120])
        return
    rate = rate if math.isfinite(rate) else MAX_RATE_HZ
    period = 1.0 / min(max(rate, MIN_RATE_HZ), MAX_RATE_HZ)
    loop = asyncio.get_running_loop()
    changed = asyncio.Event()
    cursor = ViewerCursor()
    receipts = Receipts()
    receiver = asyncio.create_task(read_receipts(websocket, receipts, changed))
    watcher = asyncio.create_task(watch_token(websocket, token))
    view.watch(loop, changed)
    notes = hub.note_signals
    notes.watch(session_id, loop, changed)
    notes_base = notes_told = notes.count(session_id)
    last_sent = time.monotonic()
    timeout: float | None = None
    try:
        await websocket.send_bytes(static)
        while True:
            waiter = asyncio.create_task(changed.wait())
            done, _ = await asyncio.wait({waiter, receiver, watcher}, timeout=timeout,
                                         return_when=asyncio.FIRST_COMPLETED)
            if receiver in done or watcher in done:
                waiter.cancel()
                return
            if waiter in done:
                changed.clear()
            else:
                waiter.cancel()  # a receipt is overdue: send the latest state anyway
            timeout = None
            told = notes.count(session_id)
            if told != notes_told:  # ahead of any frame held back
                notes_told = told
                await websocket.send_text(
                    NotesChanged(notes=notes_told - notes_base).model_dump_json())
            held_s = time.monotonic() - last_sent
            if receipts.window_full(cursor.seq) and held_s < RECEIPT_WAIT_S:
                # its receipt sets `changed`; what changes meanwhile folds
                timeout = RECEIPT_WAIT_S - held_s
                continue
            sent_at = time.monotonic()
            data = view.diff(cursor)
            if data is not None:
                await websocket.send_bytes(data)  # waits while the socket is busy
                last_sent = sent_at
                hub.counters.frames_sent += 1
                if view.latest is not None and view.latest.flags & wire.FRAME_ENDED \
                        and cursor.version == view.version:
                    await websocket.close(1000, "session ended")
                    return
            # Thumbnails: at most `rate` frames/s; what changes meanwhile folds into one.
            await asyncio.sleep(max(0.0, period - (time.monotonic() - sent_at)))
    except (WebSocketDisconnect, RuntimeError):
        return
    finally:
        view.unwatch(loop, changed)
        notes.unwatch(session_id, loop, changed)
        for task in (receiver, watcher):
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task


@router.websocket("/sessions/{session_id}/drive")
async def session_drive(
    websocket: WebSocket, session_id: str, token: str = Query(default="", max_length=4096),
) -> None:
    await websocket.accept()
    hub = websocket.app.state.hub
    code, reason, row, _ = await asyncio.to_thread(_authorise, websocket, session_id, token,
                                                   True)
    if code:
        await websocket.close(code, reason)
        return
    watcher = asyncio.create_task(watch_token(websocket, token))
    try:
        while True:
            text = await websocket.receive_text()
            try:
                pose = PoseInput.model_validate_json(text)
            except ValidationError as exc:
                await websocket.send_text(json.dumps({"error": exc.errors(
                    include_url=False, include_context=False, include_input=False)}))
                continue
            norm = math.hypot(*pose.quaternion)  # near 1: PoseInput checks
            try:
                seq, force = hub.drive(session_id, pose.position,
                                       tuple(x / norm for x in pose.quaternion), pose.buttons,
                                       wait_s=0.0)
            except HubError as exc:
                await websocket.close(4409, exc.detail[:120])
                return
            live = hub.registry.get(session_id)
            latest = live.last_force if live is not None else None
            reply = PoseAccepted(seq=seq, force=force_reading(latest) if latest else None)
            await websocket.send_text(reply.model_dump_json())
    except (WebSocketDisconnect, RuntimeError):
        return
    finally:
        watcher.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await watcher
