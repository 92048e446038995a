"""Queries on tutors' feedback on attempts: add, list (oldest first), count (and how many
are new to the student), texts for exports, edit, mark read, delete."""

from __future__ import annotations

import time
from typing import NamedTuple

import sqlalchemy as sa
from fillsim.server.store.tables import feedback, users


def add(conn: sa.Connection, attempt_id: int, author_id: int, text: str) -> int:
    result = conn.execute(feedback.insert().values(
        attempt_id=attempt_id, author_id=author_id, text=text, created_at=time.time()))
    return int(result.inserted_primary_key[0])


def _select() -> sa.Select:
    return sa.select(
        feedback,
        users.c.username.label("author_username"),
        users.c.full_name.label("author_full_name"),
        users.c.role.label("author_role"),
    ).outerjoin(users, users.c.id == feedback.c.author_id)


def of_attempt(conn: sa.Connection, attempt_id: int) -> list[sa.Row]:
    return list(conn.execute(_select().where(feedback.c.attempt_id == attempt_id)
                             .order_by(feedback.c.created_at, feedback.c.id)))


def texts(conn: sa.Connection, attempt_ids: list[int]) -> dict[int, list[str]]:
    """Each attempt's notes as "author: text", oldest first (for CSV exports)."""
    out: dict[int, list[str]] = {}
    if not attempt_ids:
        return out
    for r in conn.execute(_select().where(feedback.c.attempt_id.in_(attempt_ids))
                          .order_by(feedback.c.created_at, feedback.c.id)):
        author = r.author_full_name or r.author_username or "a former member of the lab"
        out.setdefault(r.attempt_id, []).append(f"{author}: {r.text}")
    return out


def by_id(conn: sa.Connection, feedback_id: int) -> sa.Row | None:
    return conn.execute(_select().where(feedback.c.id == feedback_id)).first()


class NoteCount(NamedTuple):
    total: int
    unread: int  # not opened by the attempt's student since written or corrected


def counts(conn: sa.Connection, attempt_ids: list[int]) -> dict[int, NoteCount]:
    """How many feedback notes each of these attempts has (absent: none)."""
    if not attempt_ids:
        return {}
    unread = sa.func.sum(sa.case((feedback.c.read_at.is_(None), 1), else_=0))
    rows = conn.execute(
        sa.select(feedback.c.attempt_id, sa.func.count(), unread)
        .where(feedback.c.attempt_id.in_(attempt_ids)).group_by(feedback.c.attempt_id))
    return {int(a): NoteCount(int(n), int(u)) for a, n, u in rows}


def edit(conn: sa.Connection, feedback_id: int, text: str) -> None:
    # a correction is new to the student again
    conn.execute(feedback.update().where(feedback.c.id == feedback_id)
                 .values(text=text, edited_at=time.time(), read_at=None))


def mark_read(conn: sa.Connection, attempt_id: int) -> int:
    """The attempt's student has opened its notes: those new to them are read now.
    Returns how many were new."""
    return conn.execute(feedback.update()
                        .where(feedback.c.attempt_id == attempt_id, feedback.c.read_at.is_(None))
                        .values(read_at=time.time())).rowcount


def delete(conn: sa.Connection, feedback_id: int) -> None:
    conn.execute(feedback.delete().where(feedback.c.id == feedback_id))
