"""Exercises (the built-in ones of the exercise layer) and their assignment to cohorts."""

from __future__ import annotations

import time

import sqlalchemy as sa
from fastapi import APIRouter, HTTPException, Query, status
from fillsim.schemas.api import (
    AssignmentCreate,
    AssignmentPublic,
    ErrorBody,
    ExercisePublic,
    Role,
)
from fillsim.server.api.deps import (
    CurrentUser,
    IdPath,
    SessionDep,
    TutorUser,
    can_manage_cohort,
    exercise_or_404,
)
from fillsim.server.store import exercises as exercise_queries
from fillsim.server.store import users as user_queries
from fillsim.server.store.tables import assignments, cohort_members, exercises

router = APIRouter(tags=["exercises"])
ERRORS = {401: {"model": ErrorBody}, 403: {"model": ErrorBody}, 404: {"model": ErrorBody}}


@router.get("/exercises", response_model=list[ExercisePublic], responses=ERRORS)
def list_exercises(conn: SessionDep, user: CurrentUser) -> list[sa.Row]:
    return exercise_queries.all_exercises(conn)


@router.get("/exercises/{name}", response_model=ExercisePublic, responses=ERRORS)
def read_exercise(name: str, conn: SessionDep, user: CurrentUser) -> sa.Row:
    return exercise_or_404(conn, name[:64])


def _assignment_query() -> sa.Select:
    return sa.select(
        assignments.c.id, exercises.c.name.label("exercise"), assignments.c.cohort_id,
        assignments.c.created_by, assignments.c.created_at, assignments.c.due_at,
    ).join(exercises, exercises.c.id == assignments.c.exercise_id)


@router.post("/assignments", response_model=AssignmentPublic, status_code=201,
             responses={**ERRORS, 409: {"model": ErrorBody}})
def create_assignment(body: AssignmentCreate, conn: SessionDep, user: TutorUser) -> sa.Row:
    exercise = exercise_or_404(conn, body.exercise)
    if user_queries.cohort_by_id(conn, body.cohort_id) is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, "no such cohort")
    if not can_manage_cohort(conn, user, body.cohort_id):
        raise HTTPException(status.HTTP_403_FORBIDDEN, "not one of your cohorts")
    exists = conn.execute(sa.select(assignments.c.id).where(
        assignments.c.exercise_id == exercise.id, assignments.c.cohort_id == body.cohort_id
    )).first()
    if exists:
        raise HTTPException(status.HTTP_409_CONFLICT, "already assigned to that cohort")
    result = conn.execute(assignments.insert().values(
        exercise_id=exercise.id, cohort_id=body.cohort_id, created_by=user.id,
        created_at=time.time(), due_at=body.due_at,
    ))
    new_id = result.inserted_primary_key[0]
    return conn.execute(_assignment_query().where(assignments.c.id == new_id)).one()


@router.get("/assignments", response_model=list[AssignmentPublic], responses=ERRORS)
def list_assignments(
    conn: SessionDep, user: CurrentUser,
    cohort_id: int | None = Query(default=None, ge=1, le=2**62),
) -> list[sa.Row]:
    query = _assignment_query().order_by(assignments.c.created_at)
    if user.role != Role.ADMIN:
        mine = sa.select(cohort_members.c.cohort_id).where(cohort_members.c.user_id == user.id)
        query = query.where(assignments.c.cohort_id.in_(mine))
    if cohort_id is not None:
        query = query.where(assignments.c.cohort_id == cohort_id)
    return list(conn.execute(query))


@router.delete("/assignments/{assignment_id}", status_code=204, responses=ERRORS)
def delete_assignment(assignment_id: IdPath, conn: SessionDep, user: TutorUser) -> None:
    row = conn.execute(sa.select(assignments).where(assignments.c.id == assignment_id)).first()
    if row is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, "no such assignment")
    if not can_manage_cohort(conn, user, row.cohort_id):
        raise HTTPException(status.HTTP_403_FORBIDDEN, "not one of your cohorts")
    conn.execute(assignments.delete().where(assignments.c.id == assignment_id))
