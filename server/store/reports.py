"""Read queries behind the progress reports: attempts over time, series, distributions
of the graded scores, outcomes (bands) per student."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import sqlalchemy as sa
from fillsim.server.store.attempts import BANDS, band_of, select_with_names
from fillsim.server.store.tables import (
    attempts,
    cohort_members,
    events,
    exercises,
    samples,
    scores,
    users,
)
from fillsim.server.store.users import student_ids_in

SAMPLE_COLUMNS = ("t", "px", "py", "pz", "qx", "qy", "qz", "qw", "fx", "fy", "fz")
MAX_SERIES_ROWS = 360_000  # one hour at 100 Hz


def attempts_with_scores(
    conn: sa.Connection, where: sa.ColumnElement[bool] | None = None, limit: int = 1000
) -> list[sa.Row]:
    query = select_with_names().add_columns(scores.c.data.label("scores")).outerjoin(
        scores, scores.c.attempt_id == attempts.c.id
    )
    if where is not None:
        query = query.where(where)
    return list(conn.execute(query.order_by(attempts.c.started_at, attempts.c.id).limit(limit)))


def series(conn: sa.Connection, attempt_id: int) -> list[sa.Row]:
    cols = [samples.c[name] for name in SAMPLE_COLUMNS]
    return list(conn.execute(
        sa.select(*cols)
        .where(samples.c.attempt_id == attempt_id)
        .order_by(samples.c.t)
        .limit(MAX_SERIES_ROWS)
    ))


def events_of(conn: sa.Connection, attempt_id: int) -> list[sa.Row]:
    return list(conn.execute(
        sa.select(events.c.t, events.c.kind, events.c.data, events.c.wall_time)
        .where(events.c.attempt_id == attempt_id)
        .order_by(events.c.t, events.c.id)
    ))


def cohort_students(conn: sa.Connection, cohort_id: int) -> list[sa.Row]:
    return list(conn.execute(
        sa.select(users)
        .join(cohort_members, cohort_members.c.user_id == users.c.id)
        .where(cohort_members.c.cohort_id == cohort_id, users.c.role == "student")
        .order_by(users.c.username)
    ))


def cohort_attempts(cohort_id: int, exercise_id: int | None = None) -> sa.ColumnElement[bool]:
    """The attempts of a cohort's students (not its tutors' own tries, which the report's
    student lines leave out too), of one exercise when exercise_id is given."""
    where = attempts.c.student_id.in_(student_ids_in([cohort_id]))
    if exercise_id is not None:
        where = sa.and_(where, attempts.c.exercise_id == exercise_id)
    return where


def cohort_exercises(conn: sa.Connection, cohort_id: int) -> list[sa.Row]:
    """The exercises the cohort's students have attempted (name, title, attempts), by name:
    what a cohort report can be narrowed to."""
    return list(conn.execute(
        sa.select(exercises.c.name, exercises.c.title,
                  sa.func.count(attempts.c.id).label("attempts"))
        .join(attempts, attempts.c.exercise_id == exercises.c.id)
        .where(cohort_attempts(cohort_id))
        .group_by(exercises.c.id)
        .order_by(exercises.c.name)
    ))


@dataclass
class ItemValues:
    unit: str  # as the Scores item has it ("1", "count", SI); the latest attempt's
    values: list[float] = field(default_factory=list)
    bands: dict[str, int] = field(default_factory=dict)  # the item's band per attempt, counted


def cohort_item_values(conn: sa.Connection, cohort_id: int, exercise_id: int | None = None
                       ) -> dict[str, ItemValues]:
    """The graded scores (the `items` of each Scores JSON: name, value, unit) of the
    cohort's students' scored attempts (of one exercise, if given), by item name in the
    order the items first come (the exercise layer's order); values sorted. The rest of a
    Scores (constants such as time_limit_s, raw SI volumes, copies of items) is not a
    graded score and is left out."""
    rows = conn.execute(
        sa.select(scores.c.data)
        .join(attempts, attempts.c.id == scores.c.attempt_id)
        .where(cohort_attempts(cohort_id, exercise_id))
        .order_by(attempts.c.started_at, attempts.c.id)
    )
    out: dict[str, ItemValues] = {}
    for (data,) in rows:
        items = data.get("items") if isinstance(data, dict) else None
        for item in items if isinstance(items, list) else []:
            if not isinstance(item, dict) or not isinstance(item.get("name"), str):
                continue
            value = item.get("value")
            if isinstance(value, bool) or not isinstance(value, int | float) \
                    or not math.isfinite(value):
                continue
            entry = out.setdefault(item["name"], ItemValues(unit=""))
            if isinstance(item.get("unit"), str):
                entry.unit = item["unit"]
            entry.values.append(float(value))
            if item.get("band") in BANDS:
                entry.bands[item["band"]] = entry.bands.get(item["band"], 0) + 1
    for entry in out.values():
        entry.values.sort()
    return out


@dataclass(frozen=True)
class Outcome:
    status: str
    band: str | None  # pass/repair/fail, None when not scored


def outcomes_by_student(conn: sa.Connection, cohort_id: int, exercise_id: int | None = None
                        ) -> dict[int, list[Outcome]]:
    """Per student, oldest first: the status and overall band of each attempt (of one
    exercise, if given). The band is scores.band, or for attempts scored before that
    column (migration 0002) read from their stored Scores JSON."""
    rows = conn.execute(
        sa.select(attempts.c.student_id, attempts.c.status, scores.c.band, scores.c.data)
        .outerjoin(scores, scores.c.attempt_id == attempts.c.id)
        .where(cohort_attempts(cohort_id, exercise_id))
        .order_by(attempts.c.started_at, attempts.c.id)
    )
    out: dict[int, list[Outcome]] = {}
    for row in rows:
        band = row.band if row.band in BANDS else None
        if band is None and isinstance(row.data, dict):
            band = band_of(row.data)
        out.setdefault(row.student_id, []).append(Outcome(row.status, band))
    return out


def recording(conn: sa.Connection, attempt_id: int) -> tuple[list[dict], list[dict]]:
    """Tool samples (t, position, quaternion) and events of an attempt in recorded order
    (insertion order: a reset restarts the simulated time), for a replay."""
    cols = [samples.c[name] for name in ("t", "px", "py", "pz", "qx", "qy", "qz", "qw")]
    rows = list(conn.execute(
        sa.select(*cols).where(samples.c.attempt_id == attempt_id)
        .order_by(sa.literal_column("samples.rowid")).limit(MAX_SERIES_ROWS)).mappings())
    evs = list(conn.execute(
        sa.select(events.c.t, events.c.kind, events.c.data)
        .where(events.c.attempt_id == attempt_id).order_by(events.c.id)).mappings())
    return [dict(r) for r in rows], [dict(e) for e in evs]
