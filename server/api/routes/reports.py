"""Progress reports: per student (attempts and scores over time), per cohort
(distribution of each score, who needs attention), and their CSV exports."""

from __future__ import annotations

import csv
import io
from collections import Counter
from typing import Annotated

import numpy as np
import sqlalchemy as sa
from fastapi import APIRouter, HTTPException, Query, Response, status
from fillsim.schemas.api import (
    CohortExercise,
    CohortPublic,
    CohortReport,
    ErrorBody,
    ExerciseName,
    Role,
    ScoreDistribution,
    StudentProgress,
    StudentSummary,
    UserPublic,
)
from fillsim.schemas.scores import Band
from fillsim.server.api.deps import (
    CurrentUser,
    IdPath,
    SessionDep,
    TutorUser,
    check_sees_student,
    exercise_or_404,
)
from fillsim.server.api.routes.sessions import attempt_public
from fillsim.server.store import feedback as feedback_queries
from fillsim.server.store import reports
from fillsim.server.store import users as user_queries
from fillsim.server.store.attempts import FINAL_STATUSES, band_of, numeric_scores
from fillsim.server.store.tables import attempts

router = APIRouter(prefix="/reports", tags=["reports"])
ERRORS = {401: {"model": ErrorBody}, 403: {"model": ErrorBody}, 404: {"model": ErrorBody}}
CSV_RESPONSE = {**ERRORS, 200: {"content": {"text/csv": {}}}}


def _student(conn: sa.Connection, user: sa.Row, student_id: int) -> sa.Row:
    check_sees_student(conn, user, student_id)
    student = user_queries.by_id(conn, student_id)
    if student is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, "no such user")
    return student


@router.get("/students/{student_id}", response_model=StudentProgress, responses=ERRORS)
def student_progress(student_id: IdPath, conn: SessionDep, user: CurrentUser) -> StudentProgress:
    student = _student(conn, user, student_id)
    rows = reports.attempts_with_scores(conn, attempts.c.student_id == student.id)
    notes = feedback_queries.counts(conn, [r.id for r in rows])
    return StudentProgress(student=UserPublic.model_validate(student), attempts=[
        attempt_public(r, r.scores, notes.get(r.id)) for r in rows])


def _csv(rows: list[list], filename: str) -> Response:
    out = io.StringIO()
    csv.writer(out).writerows(rows)
    return Response(out.getvalue(), media_type="text/csv",
                    headers={"Content-Disposition": f'attachment; filename="{filename}"'})


def _attempt_table(conn: sa.Connection, rows: list[sa.Row]) -> list[list]:
    names = sorted({k for r in rows for k in reports_numeric(r.scores)})
    notes = feedback_queries.texts(conn, [r.id for r in rows])
    table = [["session_id", "student", "exercise", "status", "end_reason", "started_at",
              "ended_at", "band", "feedback", *names]]
    for r in rows:
        values = reports_numeric(r.scores)
        band = band_of(r.scores) if r.scores else None
        table.append([r.session_id, r.student_username, r.exercise_name, r.status,
                      r.end_reason, r.started_at, r.ended_at or "", band or "",
                      "\n".join(notes.get(r.id, [])), *(values.get(n, "") for n in names)])
    return table


def reports_numeric(data: dict | None) -> dict[str, float]:
    return numeric_scores(data) if data else {}


@router.get("/students/{student_id}/csv", response_class=Response, responses=CSV_RESPONSE)
def export_student_csv(student_id: IdPath, conn: SessionDep, user: CurrentUser) -> Response:
    student = _student(conn, user, student_id)
    rows = reports.attempts_with_scores(conn, attempts.c.student_id == student.id)
    return _csv(_attempt_table(conn, rows), f"progress-{student.username}.csv")


def _managed_cohort(conn: sa.Connection, user: sa.Row, cohort_id: int) -> sa.Row:
    cohort = user_queries.cohort_by_id(conn, cohort_id)
    if cohort is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, "no such cohort")
    if user.role != Role.ADMIN and not user_queries.is_member(conn, cohort_id, user.id):
        raise HTTPException(status.HTTP_403_FORBIDDEN, "not one of your cohorts")
    return cohort


def _distribution(name: str, item: reports.ItemValues) -> ScoreDistribution:
    a = np.asarray(item.values, np.float64)
    p25, med, p75 = (float(x) for x in np.percentile(a, [25, 50, 75]))
    return ScoreDistribution(name=name, unit=item.unit, count=len(a), mean=float(a.mean()),
                             min=float(a.min()), p25=p25, median=med, p75=p75,
                             max=float(a.max()), values=item.values, bands=item.bands)


# Worst first: a student's line sorts by it, a tie for the most common band goes to it.
BAND_RANK = {Band.FAIL: 0, Band.REPAIR: 1, Band.PASS: 2}


def _common_band(bands: Counter[str]) -> Band | None:
    if not bands:
        return None
    return max((Band(b) for b in bands), key=lambda b: (bands[b], -BAND_RANK[b]))


def _exercise_id(conn: sa.Connection, name: str | None) -> int | None:
    return None if name is None else exercise_or_404(conn, name).id


ExerciseQuery = Annotated[ExerciseName | None, Query(
    description="only the attempts of this exercise (its name); all exercises if left out")]


@router.get("/cohorts/{cohort_id}", response_model=CohortReport, responses=ERRORS)
def cohort_report(cohort_id: IdPath, conn: SessionDep, user: TutorUser,
                  exercise: ExerciseQuery = None) -> CohortReport:
    """Each student's attempts and pass/repair/fail bands (who needs attention first:
    the latest band fail, then repair, then pass, then no scored attempt), and the
    distribution of each graded score over the cohort's attempts (SI units as stored),
    of one exercise when `exercise` names it."""
    cohort = _managed_cohort(conn, user, cohort_id)
    exercise_id = _exercise_id(conn, exercise)
    by_student = reports.outcomes_by_student(conn, cohort_id, exercise_id)
    summaries = []
    for student in reports.cohort_students(conn, cohort_id):
        runs = by_student.get(student.id, [])
        bands = [r.band for r in runs if r.band]
        counts = Counter(bands)
        summaries.append(StudentSummary(
            student=UserPublic.model_validate(student), attempts=len(runs),
            finished=sum(1 for r in runs if r.status in FINAL_STATUSES),
            last_band=bands[-1] if bands else None, common_band=_common_band(counts),
            bands=dict(counts),
        ))

    summaries.sort(key=lambda s: (BAND_RANK.get(s.last_band, 3), BAND_RANK.get(s.common_band, 3),
                                  -s.bands.get(Band.FAIL, 0), s.student.username))
    values = reports.cohort_item_values(conn, cohort_id, exercise_id)
    attempted = reports.cohort_exercises(conn, cohort_id)
    return CohortReport(
        cohort=CohortPublic.model_validate(cohort), exercise=exercise,
        exercises=[CohortExercise.model_validate(e) for e in attempted],
        students=summaries, scores=[_distribution(n, v) for n, v in values.items()])


@router.get("/cohorts/{cohort_id}/csv", response_class=Response, responses=CSV_RESPONSE)
def export_cohort_csv(cohort_id: IdPath, conn: SessionDep, user: TutorUser,
                      exercise: ExerciseQuery = None) -> Response:
    cohort = _managed_cohort(conn, user, cohort_id)
    exercise_id = _exercise_id(conn, exercise)
    rows = reports.attempts_with_scores(conn, reports.cohort_attempts(cohort_id, exercise_id),
                                        limit=100_000)
    suffix = f"-{exercise}" if exercise else ""
    return _csv(_attempt_table(conn, rows), f"cohort-{cohort.id}{suffix}.csv")
