"""Cohorts of the lab and their members (tutors and students)."""

from __future__ import annotations

import logging
from collections.abc import Iterator
from contextlib import contextmanager

import sqlalchemy as sa
from fastapi import APIRouter, HTTPException, status
from fillsim.schemas.api import (
    CohortCreate,
    CohortDetail,
    CohortPublic,
    CohortUpdate,
    ErrorBody,
    MemberAdd,
    Role,
)
from fillsim.server.api.deps import (
    CurrentUser,
    IdPath,
    SessionDep,
    SettingsDep,
    TutorUser,
    can_manage_cohort,
)
from fillsim.server.store import users as user_queries
from fillsim.server.store.tables import cohort_members, cohorts

router = APIRouter(prefix="/cohorts", tags=["cohorts"])
log = logging.getLogger(__name__)
ERRORS = {401: {"model": ErrorBody}, 403: {"model": ErrorBody}, 404: {"model": ErrorBody}}
CONFLICT = {**ERRORS, 409: {"model": ErrorBody}}
NAME_TAKEN = "a cohort of that name exists"


@contextmanager
def _name_unique() -> Iterator[None]:
    # The table's unique constraint is the one check of a name (a look before the write
    # would not see a simultaneous request's same name).
    try:
        yield
    except sa.exc.IntegrityError as exc:
        raise HTTPException(status.HTTP_409_CONFLICT, NAME_TAKEN) from exc


def _visible_cohort(conn: sa.Connection, user: sa.Row, cohort_id: int) -> sa.Row:
    cohort = user_queries.cohort_by_id(conn, cohort_id)
    if cohort is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, "no such cohort")
    if user.role != Role.ADMIN and not user_queries.is_member(conn, cohort_id, user.id):
        raise HTTPException(status.HTTP_403_FORBIDDEN, "not one of your cohorts")
    return cohort


def _managed_cohort(conn: sa.Connection, user: sa.Row, cohort_id: int) -> sa.Row:
    cohort = _visible_cohort(conn, user, cohort_id)
    if not can_manage_cohort(conn, user, cohort_id):
        raise HTTPException(status.HTTP_403_FORBIDDEN, "only its tutors and admins may")
    return cohort


@router.post("", response_model=CohortPublic, status_code=201, responses=CONFLICT)
def create_cohort(body: CohortCreate, conn: SessionDep, user: TutorUser,
                  settings: SettingsDep) -> sa.Row:
    with _name_unique():
        cohort_id = user_queries.create_cohort(conn, body.name, settings.lab)
    if user.role == Role.TUTOR:
        user_queries.add_member(conn, cohort_id, user.id)  # its creator teaches it
    return user_queries.cohort_by_id(conn, cohort_id)


@router.get("", response_model=list[CohortPublic], responses=ERRORS)
def list_cohorts(conn: SessionDep, user: CurrentUser) -> list[sa.Row]:
    query = sa.select(cohorts).order_by(cohorts.c.name)
    if user.role != Role.ADMIN:
        mine = sa.select(cohort_members.c.cohort_id).where(cohort_members.c.user_id == user.id)
        query = query.where(cohorts.c.id.in_(mine))
    return list(conn.execute(query))


@router.get("/{cohort_id}", response_model=CohortDetail, responses=ERRORS)
def read_cohort(cohort_id: IdPath, conn: SessionDep, user: CurrentUser) -> CohortDetail:
    cohort = _visible_cohort(conn, user, cohort_id)
    members = user_queries.members(conn, cohort_id)
    if user.role == Role.STUDENT:  # classmates' names are not a student's business
        members = [m for m in members if m.role != Role.STUDENT or m.id == user.id]
    return CohortDetail.model_validate({**cohort._mapping, "members": members})


@router.patch("/{cohort_id}", response_model=CohortPublic, responses=CONFLICT)
def update_cohort(cohort_id: IdPath, body: CohortUpdate, conn: SessionDep,
                  user: TutorUser) -> sa.Row:
    """Rename a cohort (its tutors, an admin)."""
    _managed_cohort(conn, user, cohort_id)
    with _name_unique():  # its own name again is no conflict: the same row
        user_queries.rename_cohort(conn, cohort_id, body.name)
    log.info("%s %r renamed cohort %d to %r", user.role, user.username, cohort_id, body.name)
    return user_queries.cohort_by_id(conn, cohort_id)


@router.delete("/{cohort_id}", status_code=204, responses=CONFLICT)
def delete_cohort(cohort_id: IdPath, conn: SessionDep, user: TutorUser) -> None:
    """Delete a cohort without students (its tutors, an admin): one made by mistake, or a
    finished year whose students moved on. Its assignments go with it; every attempt
    stays with its student."""
    cohort = _managed_cohort(conn, user, cohort_id)
    students = sum(m.role == Role.STUDENT for m in user_queries.members(conn, cohort_id))
    if students:
        raise HTTPException(status.HTTP_409_CONFLICT,
                            f"{cohort.name} still has {students} student"
                            f"{'s' if students != 1 else ''}: move or remove them first")
    user_queries.delete_cohort(conn, cohort_id)
    log.info("%s %r deleted cohort %r", user.role, user.username, cohort.name)


@router.post("/{cohort_id}/members", response_model=CohortDetail, status_code=201,
             responses=ERRORS)
def add_cohort_member(cohort_id: IdPath, body: MemberAdd, conn: SessionDep,
                      user: TutorUser) -> CohortDetail:
    _managed_cohort(conn, user, cohort_id)
    member = user_queries.by_id(conn, body.user_id)
    if member is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, "no such user")
    if user.role == Role.TUTOR and member.role != Role.STUDENT:
        raise HTTPException(status.HTTP_403_FORBIDDEN, "tutors add students only")
    user_queries.add_member(conn, cohort_id, member.id)
    return read_cohort(cohort_id, conn, user)


@router.delete("/{cohort_id}/members/{user_id}", status_code=204, responses=ERRORS)
def remove_cohort_member(cohort_id: IdPath, user_id: IdPath, conn: SessionDep,
                         user: TutorUser) -> None:
    _managed_cohort(conn, user, cohort_id)
    member = user_queries.by_id(conn, user_id)
    if member is not None and user.role == Role.TUTOR and member.role != Role.STUDENT:
        raise HTTPException(status.HTTP_403_FORBIDDEN, "tutors remove students only")
    if not user_queries.remove_member(conn, cohort_id, user_id):
        raise HTTPException(status.HTTP_404_NOT_FOUND, "not a member of that cohort")
