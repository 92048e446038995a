"""Tutors' written feedback on an attempt: its tutors and admins write it (its author
corrects it), its student reads it beside the attempt's scores in the progress report and
marks it read by opening it there (a note is new to them until then, and again once
corrected)."""

from __future__ import annotations

import sqlalchemy as sa
from fastapi import APIRouter, HTTPException, status
from fillsim.schemas.api import ErrorBody, FeedbackCreate, FeedbackPublic, FeedbackUpdate, Role
from fillsim.server.api.deps import CurrentUser, HubDep, IdPath, SessionDep, TutorUser
from fillsim.server.api.routes.sessions import SessionIdPath, visible_attempt
from fillsim.server.hub import Hub
from fillsim.server.store import feedback as feedback_queries

router = APIRouter(prefix="/sessions", tags=["feedback"])
ERRORS = {401: {"model": ErrorBody}, 403: {"model": ErrorBody}, 404: {"model": ErrorBody}}


def _changed(conn: sa.Connection, hub: Hub, session_id: str) -> None:
    """Committed, then told to the attempt's live views (their frame sockets)."""
    conn.commit()
    hub.note_signals.bump(session_id)


def feedback_public(row: sa.Row, session_id: str) -> FeedbackPublic:
    return FeedbackPublic(
        id=row.id, session_id=session_id, author_id=row.author_id,
        author=row.author_full_name or row.author_username or "",
        author_role=row.author_role, text=row.text, created_at=row.created_at,
        edited_at=row.edited_at, read_at=row.read_at)


@router.get("/{session_id}/feedback", response_model=list[FeedbackPublic], responses=ERRORS)
def list_feedback(session_id: SessionIdPath, conn: SessionDep,
                  user: CurrentUser) -> list[FeedbackPublic]:
    attempt = visible_attempt(conn, user, session_id)
    return [feedback_public(r, session_id) for r in feedback_queries.of_attempt(conn, attempt.id)]


@router.post("/{session_id}/feedback", response_model=FeedbackPublic, status_code=201,
             responses=ERRORS)
def add_feedback(session_id: SessionIdPath, body: FeedbackCreate, conn: SessionDep,
                 user: TutorUser, hub: HubDep) -> FeedbackPublic:
    attempt = visible_attempt(conn, user, session_id)  # a tutor: one of their students
    note = feedback_queries.add(conn, attempt.id, user.id, body.text)
    _changed(conn, hub, session_id)
    return feedback_public(feedback_queries.by_id(conn, note), session_id)


@router.post("/{session_id}/feedback/read", response_model=list[FeedbackPublic],
             responses=ERRORS)
def read_feedback(session_id: SessionIdPath, conn: SessionDep,
                  user: CurrentUser, hub: HubDep) -> list[FeedbackPublic]:
    """The attempt's student has read its notes (a tutor's look does not count): the notes
    as they were, with the time they were first read."""
    attempt = visible_attempt(conn, user, session_id)
    if attempt.student_id != user.id:
        raise HTTPException(status.HTTP_403_FORBIDDEN,
                            "only the attempt's student marks its feedback read")
    if feedback_queries.mark_read(conn, attempt.id):
        _changed(conn, hub, session_id)  # the tutor's view shows it read
    return [feedback_public(r, session_id) for r in feedback_queries.of_attempt(conn, attempt.id)]


def _note_of(conn: sa.Connection, user: sa.Row, session_id: str, feedback_id: int) -> sa.Row:
    attempt = visible_attempt(conn, user, session_id)
    note = feedback_queries.by_id(conn, feedback_id)
    if note is None or note.attempt_id != attempt.id:
        raise HTTPException(status.HTTP_404_NOT_FOUND, "no such feedback on this attempt")
    return note


@router.patch("/{session_id}/feedback/{feedback_id}", response_model=FeedbackPublic,
              responses=ERRORS)
def edit_feedback(session_id: SessionIdPath, feedback_id: IdPath, body: FeedbackUpdate,
                  conn: SessionDep, user: TutorUser, hub: HubDep) -> FeedbackPublic:
    """Its author corrects it (the words stay the author's: an admin deletes instead)."""
    note = _note_of(conn, user, session_id, feedback_id)
    if note.author_id != user.id:
        raise HTTPException(status.HTTP_403_FORBIDDEN, "only its author can edit feedback")
    feedback_queries.edit(conn, feedback_id, body.text)
    _changed(conn, hub, session_id)
    return feedback_public(feedback_queries.by_id(conn, feedback_id), session_id)


@router.delete("/{session_id}/feedback/{feedback_id}", status_code=204, responses=ERRORS)
def delete_feedback(session_id: SessionIdPath, feedback_id: IdPath, conn: SessionDep,
                    user: TutorUser, hub: HubDep) -> None:
    note = _note_of(conn, user, session_id, feedback_id)
    if user.role != Role.ADMIN and note.author_id != user.id:
        raise HTTPException(status.HTTP_403_FORBIDDEN,
                            "only its author or an admin can delete feedback")
    feedback_queries.delete(conn, feedback_id)
    _changed(conn, hub, session_id)
