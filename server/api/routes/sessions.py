"""Sessions (live attempts): start, state, control, browser drive, scores and series."""

from __future__ import annotations

import csv
import io
import math
from typing import Annotated

import sqlalchemy as sa
from fastapi import APIRouter, HTTPException, Path, Query, Request, Response, status
from fillsim.schemas.api import (
    AttemptPublic,
    AttemptSeries,
    CommandResult,
    CureRequest,
    DispenseRequest,
    ErrorBody,
    EventPublic,
    ForceReading,
    LiveState,
    PoseAccepted,
    PoseInput,
    Role,
    ScoresPublic,
    SeriesColumns,
    SessionStart,
    SessionStarted,
    SessionState,
)
from fillsim.schemas.keys import session_key
from fillsim.schemas.wire import FRAME_ENDED, FRAME_PAUSED
from fillsim.server.api.deps import (
    CurrentUser,
    HubDep,
    SessionDep,
    SettingsDep,
    check_sees_student,
    exercise_or_404,
)
from fillsim.server.hub import LiveSession, StudentBusy
from fillsim.server.settings import Settings
from fillsim.server.store import attempts as attempt_queries
from fillsim.server.store import feedback as feedback_queries
from fillsim.server.store import reports
from fillsim.server.store import users as user_queries
from fillsim.server.store.attempts import LIVE_STATUSES
from fillsim.server.store.feedback import NoteCount
from fillsim.server.store.tables import attempts

router = APIRouter(prefix="/sessions", tags=["sessions"])
ERRORS = {401: {"model": ErrorBody}, 403: {"model": ErrorBody}, 404: {"model": ErrorBody}}
LIVE_ERRORS = {**ERRORS, 409: {"model": ErrorBody}, 503: {"model": ErrorBody}}
SessionIdPath = Annotated[str, Path(pattern=r"^[A-Za-z0-9_-]{4,64}$")]


def attempt_public(row: sa.Row, scores: dict | None = None,
                   notes: NoteCount | None = None) -> AttemptPublic:
    notes = notes or NoteCount(0, 0)
    return AttemptPublic(
        attempt_id=row.id, session_id=row.session_id, student_id=row.student_id,
        student_username=row.student_username, exercise=row.exercise_name,
        worker_id=row.worker_id, status=row.status, started_at=row.started_at,
        ended_at=row.ended_at, end_reason=row.end_reason, scores=scores,
        feedback_count=notes.total, feedback_unread=notes.unread,
    )


def _notes_of(conn: sa.Connection, row: sa.Row) -> NoteCount | None:
    return feedback_queries.counts(conn, [row.id]).get(row.id)


def visible_attempt(conn: sa.Connection, user: sa.Row, session_id: str) -> sa.Row:
    row = attempt_queries.by_session(conn, session_id)
    if row is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, "no such session")
    check_sees_student(conn, user, row.student_id)
    return row


def _zenoh_endpoints(settings: Settings, request: Request) -> list[str]:
    if settings.zenoh_public_endpoints:
        return list(settings.zenoh_public_endpoints)
    host = request.url.hostname or "127.0.0.1"
    return [e.replace("0.0.0.0", host).replace("[::]", host) for e in settings.zenoh_listen]


def _connection(live: LiveSession, attempt_id: int, settings: Settings,
                request: Request) -> SessionStarted:
    prefix = session_key(settings.lab, live.session_id, "pose").rsplit("/", 1)[0]
    return SessionStarted(
        session_id=live.session_id, attempt_id=attempt_id, token_hex=live.token.hex(),
        lab=settings.lab, worker_id=live.worker_id,
        zenoh_endpoints=_zenoh_endpoints(settings, request), key_prefix=prefix,
        pose_key=f"{prefix}/pose", force_key=f"{prefix}/force",
        frames_path=f"/api/sessions/{live.session_id}/frames",
        scene=live.scene,
    )


START_RESPONSES = {
    **LIVE_ERRORS,
    200: {"model": SessionStarted,
          "description": "The student's own live session of this exercise, re-attached"},
    409: {"model": ErrorBody, "description": "The student already has a live session (of "
          "another exercise, or started for them by someone else); its id is in the detail "
          "and in the Location header"},
}


@router.post("", response_model=SessionStarted, status_code=201, responses=START_RESPONSES)
def start_session(body: SessionStart, conn: SessionDep, user: CurrentUser, hub: HubDep,
                  settings: SettingsDep, request: Request,
                  response: Response) -> SessionStarted:
    """Start a live attempt: for oneself, or (tutor, admin) for a student they see.

    A student holds at most one live session (running or paused), so one account cannot
    take a lab's simulation slots. When the student asks again for the exercise their
    live session runs, they get that session back (200, same token: a page reload or the
    haptic client joining the page's attempt). Any other start while it lives is a 409
    naming it (detail and `Location`); ending it (`POST /api/sessions/{id}/end`) frees
    the student. Tutor and admin accounts starting sessions for themselves are not limited.
    """
    student = user
    if body.student_id is not None and body.student_id != user.id:
        if user.role == Role.STUDENT:
            raise HTTPException(status.HTTP_403_FORBIDDEN, "students start their own sessions")
        student = user_queries.by_id(conn, body.student_id)
        if student is None or student.role != Role.STUDENT:
            raise HTTPException(status.HTTP_404_NOT_FOUND, "no such student")
        check_sees_student(conn, user, student.id)
    exercise = exercise_or_404(conn, body.exercise, available_only=True)
    conn.commit()  # the hub writes the attempt on its own connection
    try:
        live, _ = hub.start_session(student.id, student.username, exercise.id, exercise.name,
                                    one_per_student=student.role == Role.STUDENT)
    except StudentBusy as busy:
        existing = busy.live
        if (existing is not None and existing.started and student.id == user.id
                and existing.exercise == exercise.name):
            response.status_code = status.HTTP_200_OK
            return _connection(existing, existing.attempt_id, settings, request)
        headers = {"Location": f"/api/sessions/{existing.session_id}"} if existing else None
        raise HTTPException(status.HTTP_409_CONFLICT, busy.detail, headers=headers) from None
    return _connection(live, live.attempt_id, settings, request)


@router.get("", response_model=list[AttemptPublic], responses=ERRORS)
def list_sessions(
    conn: SessionDep, user: CurrentUser,
    live: bool = False,
    student_id: int | None = Query(default=None, ge=1, le=2**62),
    limit: int = Query(default=200, ge=1, le=1000),
) -> list[AttemptPublic]:
    where = []
    if user.role == Role.STUDENT:
        where.append(attempts.c.student_id == user.id)
    elif user.role == Role.TUTOR:
        where.append(sa.or_(attempts.c.student_id == user.id, attempts.c.student_id.in_(
            user_queries.students_of_tutor(conn, user.id))))
    if student_id is not None:
        where.append(attempts.c.student_id == student_id)
    if live:
        where.append(attempts.c.status.in_(LIVE_STATUSES))
    rows = list(conn.execute(
        attempt_queries.select_with_names().where(*where)
        .order_by(attempts.c.started_at.desc()).limit(limit)
    ))
    notes = feedback_queries.counts(conn, [r.id for r in rows])
    return [attempt_public(r, notes=notes.get(r.id)) for r in rows]


def _live_state(hub, session_id: str) -> LiveState | None:
    view = hub.relay.peek(session_id)
    if view is None or view.latest is None:
        return None
    f = view.latest
    live = hub.registry.get(session_id)
    paused = bool(f.flags & FRAME_PAUSED)
    return LiveState(
        sim_time=f.sim_time, fill=f.fill, void_volume=f.void_volume,
        overfill_volume=f.overfill_volume, time_left=f.time_left,
        tool_position=tuple(float(x) for x in f.tool_position),
        tool_force=tuple(float(x) for x in f.tool_force),
        paused=paused, ended=bool(f.flags & FRAME_ENDED),
        pause_reason=live.pause_reason if paused and live is not None else None,
        frames_received=view.frames_received, viewers=view.viewers,
    )


@router.get("/{session_id}", response_model=SessionState, responses=ERRORS)
def read_session(session_id: SessionIdPath, conn: SessionDep, user: CurrentUser,
                 hub: HubDep) -> SessionState:
    row = visible_attempt(conn, user, session_id)
    score_row = attempt_queries.scores_of(conn, row.id)
    state = SessionState(attempt=attempt_public(row, score_row.data if score_row else None,
                                                _notes_of(conn, row)),
                         live=_live_state(hub, session_id))
    live = hub.registry.get(session_id)
    if live is not None:
        stats = hub.stats(live)
        state.stats = stats.model_dump(mode="json") if stats else None
        state.scene = live.scene or None
    return state


def _owned_live(conn: sa.Connection, user: sa.Row, hub, session_id: str) -> LiveSession:
    """Driving and materials: the session's own student only."""
    row = visible_attempt(conn, user, session_id)
    if row.student_id != user.id:
        raise HTTPException(status.HTTP_403_FORBIDDEN, "only the session's student may")
    return hub.live(session_id)


def _supervised_attempt(conn: sa.Connection, user: sa.Row, hub,
                        session_id: str) -> tuple[sa.Row, LiveSession]:
    """Pause, resume, end: the student, or a tutor of theirs, or an admin. Returns the
    attempt's row and its live session."""
    row = visible_attempt(conn, user, session_id)
    return row, hub.live(session_id)


def done_by(verb: str, user: sa.Row, student_id: int) -> str:
    """What an attempt keeps of a person's pause or end: who did it ("paused by tutor 'x'")."""
    if user.id == student_id:
        return f"{verb} by its student"
    return f"{verb} by {user.role} {user.username!r}"


def check_not_held(live: LiveSession, user: sa.Row) -> None:
    """A pause asked for by someone else (a tutor watching) is theirs to lift: the student
    cannot resume, reset or re-pause out of it, a tutor or an admin can."""
    if live.paused_by is not None and live.paused_by != user.id and user.role == Role.STUDENT:
        raise HTTPException(status.HTTP_403_FORBIDDEN,
                            f"this attempt was {live.pause_reason}: only a tutor or an "
                            "admin can resume it")


@router.get("/{session_id}/connection", response_model=SessionStarted, responses=LIVE_ERRORS)
def read_session_connection(session_id: SessionIdPath, conn: SessionDep, user: CurrentUser,
                            hub: HubDep, settings: SettingsDep,
                            request: Request) -> SessionStarted:
    """What a haptic client needs again (token included): the session's student only."""
    live = _owned_live(conn, user, hub, session_id)
    return _connection(live, live.attempt_id, settings, request)


def _command(hub, session_id: str, action: str, **fields) -> CommandResult:
    reply = hub.command(session_id, action, **fields)
    if not reply.ok:
        raise HTTPException(status.HTTP_409_CONFLICT, reply.error or f"{action} refused")
    return CommandResult(session_id=session_id, action=action, ok=True, data=reply.data)


def _supervise_route(action: str):
    verb = {"pause": "paused", "resume": "resumed", "end": "ended"}[action]

    def handler(session_id: SessionIdPath, conn: SessionDep, user: CurrentUser,
                hub: HubDep) -> CommandResult:
        row, live = _supervised_attempt(conn, user, hub, session_id)
        conn.commit()
        if action in ("pause", "resume"):  # a student's pause must not take over a tutor's
            check_not_held(live, user)
        return _command(hub, session_id, action, user_id=user.id,
                        reason=done_by(verb, user, row.student_id))

    handler.__name__ = f"{action}_session"
    handler.__doc__ = f"{action.capitalize()} a live session (its student, a tutor, an admin)."
    return handler


for _action in ("pause", "resume", "end"):
    router.add_api_route(f"/{{session_id}}/{_action}", _supervise_route(_action),
                         methods=["POST"], response_model=CommandResult,
                         responses=LIVE_ERRORS, name=f"{_action}_session")


@router.post("/{session_id}/reset", response_model=CommandResult, responses=LIVE_ERRORS)
def reset_session(session_id: SessionIdPath, conn: SessionDep, user: CurrentUser,
                  hub: HubDep) -> CommandResult:
    live = _owned_live(conn, user, hub, session_id)
    conn.commit()
    check_not_held(live, user)
    return _command(hub, session_id, "reset", user_id=user.id)


@router.post("/{session_id}/dispense", response_model=CommandResult, responses=LIVE_ERRORS)
def dispense_session(session_id: SessionIdPath, body: DispenseRequest, conn: SessionDep,
             user: CurrentUser, hub: HubDep) -> CommandResult:
    _owned_live(conn, user, hub, session_id)
    conn.commit()
    return _command(hub, session_id, "dispense", volume_m3=body.volume_m3)


@router.post("/{session_id}/cure", response_model=CommandResult, responses=LIVE_ERRORS)
def cure_session(session_id: SessionIdPath, body: CureRequest, conn: SessionDep, user: CurrentUser,
         hub: HubDep) -> CommandResult:
    norm = math.hypot(*body.light_direction)  # not zero: CureRequest checks
    _owned_live(conn, user, hub, session_id)
    conn.commit()
    return _command(hub, session_id, "cure", light_position=body.light_position,
                    light_direction=tuple(x / norm for x in body.light_direction))


def force_reading(force) -> ForceReading:
    vec = lambda a: tuple(float(x) for x in a)  # noqa: E731
    return ForceReading(
        answers_seq=force.answers_seq, flags=force.flags, force=vec(force.force),
        torque=vec(force.torque), contact_normal=vec(force.contact_normal),
        stiffness=force.stiffness, penetration=force.penetration,
        proxy_position=vec(force.proxy_position), step_time_us=force.step_time_us,
    )


@router.post("/{session_id}/pose", response_model=PoseAccepted, responses=LIVE_ERRORS)
def drive_session(session_id: SessionIdPath, body: PoseInput, conn: SessionDep,
                  user: CurrentUser, hub: HubDep) -> PoseAccepted:
    """One tool pose from the browser, sent over zenoh with the session's token."""
    norm = math.hypot(*body.quaternion)  # near 1: PoseInput checks
    _owned_live(conn, user, hub, session_id)
    conn.commit()
    seq, force = hub.drive(session_id, body.position,
                           tuple(x / norm for x in body.quaternion), body.buttons)
    return PoseAccepted(seq=seq, force=force_reading(force) if force else None)


# ---------------------------------------------------------------- records of an attempt


@router.get("/{session_id}/scores", response_model=ScoresPublic, responses=ERRORS)
def read_scores(session_id: SessionIdPath, conn: SessionDep, user: CurrentUser) -> ScoresPublic:
    row = visible_attempt(conn, user, session_id)
    score = attempt_queries.scores_of(conn, row.id)
    if score is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, "this attempt has no scores (yet)")
    return ScoresPublic(session_id=session_id, **score._mapping)


def _series(conn: sa.Connection, row: sa.Row) -> SeriesColumns:
    samples = reports.series(conn, row.id)
    cols = {name: [float(s[i]) for s in samples] for i, name in
            enumerate(reports.SAMPLE_COLUMNS)}
    cols["force_magnitude"] = [math.sqrt(s.fx**2 + s.fy**2 + s.fz**2) for s in samples]
    return SeriesColumns(**cols)


@router.get("/{session_id}/series", response_model=AttemptSeries, responses=ERRORS)
def read_series(session_id: SessionIdPath, conn: SessionDep, user: CurrentUser) -> AttemptSeries:
    """Force over time (100 Hz tool pose and force) and the events of an attempt."""
    row = visible_attempt(conn, user, session_id)
    score = attempt_queries.scores_of(conn, row.id)
    events = [EventPublic(**e._mapping) for e in reports.events_of(conn, row.id)]
    return AttemptSeries(attempt=attempt_public(row, score.data if score else None,
                                                _notes_of(conn, row)),
                         samples=_series(conn, row), events=events)


@router.get("/{session_id}/series.csv", responses={**ERRORS, 200: {"content": {"text/csv": {}}}},
            response_class=Response)
def export_series_csv(session_id: SessionIdPath, conn: SessionDep,
                      user: CurrentUser) -> Response:
    row = visible_attempt(conn, user, session_id)
    out = io.StringIO()
    writer = csv.writer(out)
    writer.writerow(reports.SAMPLE_COLUMNS)
    writer.writerows(reports.series(conn, row.id))
    return Response(out.getvalue(), media_type="text/csv", headers={
        "Content-Disposition": f'attachment; filename="attempt-{session_id}.csv"'})


