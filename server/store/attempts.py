"""Queries on attempts and their scores: create, look up, finish, recover after a crash."""

from __future__ import annotations

import math
import time
from typing import Any

import sqlalchemy as sa
from fillsim.server.store.tables import attempts, exercises, score_values, scores, users

LIVE_STATUSES = ("running", "paused")
FINAL_STATUSES = ("ended", "idle_ended", "interrupted", "failed")

# Column of `scores` <- the first key of the Scores JSON that is present as a number (the
# exercise layer owns the names; these cover the ones the contract uses). The contract's
# `overall` is a pass/repair/fail band, not a number: it goes to scores.band (band_of),
# and scores.overall stays NULL for it, set only by plain-number scores that carry a
# numeric total. Reports go by the band; nothing reads scores.overall as a grade.
MAIN_SCORE_KEYS: dict[str, tuple[str, ...]] = {
    "overall": ("overall", "total", "score"),
    "fill": ("fill_fraction", "fill"),
    "voids": ("items.void_fraction", "void_fraction", "voids.total_volume_m3", "voids"),
    "overfill": ("items.overfill_fraction", "overfill_fraction", "overfill_volume_m3",
                 "overfill"),
    "max_force": ("condensation.peak_force_n", "max_force", "peak_force_n"),
}
BANDS = ("pass", "repair", "fail")


def create(
    conn: sa.Connection, session_id: str, student_id: int, exercise_id: int,
    worker_id: str | None,
) -> int:
    result = conn.execute(
        attempts.insert().values(
            session_id=session_id, student_id=student_id, exercise_id=exercise_id,
            worker_id=worker_id, status="running", started_at=time.time(),
        )
    )
    return int(result.inserted_primary_key[0])


def select_with_names() -> sa.Select:
    return sa.select(
        attempts,
        users.c.username.label("student_username"),
        exercises.c.name.label("exercise_name"),
    ).join(users, users.c.id == attempts.c.student_id).join(
        exercises, exercises.c.id == attempts.c.exercise_id
    )


def by_session(conn: sa.Connection, session_id: str) -> sa.Row | None:
    return conn.execute(
        select_with_names().where(attempts.c.session_id == session_id)
    ).first()


def set_status(conn: sa.Connection, attempt_id: int, status: str) -> None:
    conn.execute(
        attempts.update()
        .where(attempts.c.id == attempt_id, attempts.c.status.in_(LIVE_STATUSES))
        .values(status=status)
    )


def numeric_scores(data: dict[str, Any], prefix: str = "") -> dict[str, float]:
    """Finite numbers of a Scores JSON, nested keys joined with '.'; the graded `items`
    (name, value) become `items.<name>`."""
    out: dict[str, float] = {}
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, bool):
            continue
        if isinstance(value, int | float) and math.isfinite(value):
            out[name] = float(value)
        elif isinstance(value, dict) and not prefix:
            out.update(numeric_scores(value, f"{name}."))
        elif isinstance(value, list) and not prefix:
            for item in value:
                if isinstance(item, dict) and isinstance(item.get("name"), str):
                    v = item.get("value")
                    if isinstance(v, int | float) and not isinstance(v, bool) \
                            and math.isfinite(v):
                        out[f"{name}.{item['name']}"[:64]] = float(v)
    return out


def band_of(data: dict[str, Any]) -> str | None:
    """The overall pass/repair/fail band of a Scores JSON, if it has one."""
    for key in ("overall", "band", "grade"):
        if data.get(key) in BANDS:
            return data[key]
    return None


def finish(
    conn: sa.Connection, attempt_id: int, status: str, reason: str,
    data: dict[str, Any] | None, ended_at: float,
) -> None:
    """Record the end of an attempt; a later call may add scores, never revive it."""
    conn.execute(
        attempts.update()
        .where(attempts.c.id == attempt_id, attempts.c.status.in_(LIVE_STATUSES))
        .values(status=status, end_reason=reason[:200], ended_at=ended_at)
    )
    if not data:
        return
    values = numeric_scores(data)
    main = {
        column: next((values[k] for k in keys if k in values), None)
        for column, keys in MAIN_SCORE_KEYS.items()
    }
    conn.execute(scores.delete().where(scores.c.attempt_id == attempt_id))
    conn.execute(score_values.delete().where(score_values.c.attempt_id == attempt_id))
    conn.execute(
        scores.insert().values(attempt_id=attempt_id, data=data, recorded_at=time.time(),
                               band=band_of(data), **main)
    )
    if values:
        conn.execute(
            score_values.insert(),
            [{"attempt_id": attempt_id, "name": k[:64], "value": v} for k, v in values.items()],
        )


def mark_interrupted(conn: sa.Connection, reason: str) -> int:
    """Attempts still live (from a crash or a stop) become 'interrupted'; returns how many."""
    result = conn.execute(
        attempts.update()
        .where(attempts.c.status.in_(LIVE_STATUSES))
        .values(status="interrupted", ended_at=time.time(), end_reason=reason)
    )
    return int(result.rowcount or 0)


def scores_of(conn: sa.Connection, attempt_id: int) -> sa.Row | None:
    return conn.execute(sa.select(scores).where(scores.c.attempt_id == attempt_id)).first()
