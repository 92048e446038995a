"""Users: admins create tutors and students; a tutor creates students in their cohorts."""

from __future__ import annotations

import logging

import sqlalchemy as sa
from fastapi import APIRouter, HTTPException, Query, status
from fillsim.schemas.api import (
    ErrorBody,
    PasswordChange,
    PasswordReset,
    Role,
    UserCreate,
    UserPublic,
    UserUpdate,
)
from fillsim.server.api.deps import (
    CurrentUser,
    HubDep,
    IdPath,
    SessionDep,
    can_manage_cohort,
    check_sees_student,
    unprocessable,
)
from fillsim.server.api.security import hash_password, verify_password
from fillsim.server.hub.errors import HubError
from fillsim.server.store import users as user_queries
from fillsim.server.store.tables import users

log = logging.getLogger(__name__)
router = APIRouter(prefix="/users", tags=["users"])
ERRORS = {401: {"model": ErrorBody}, 403: {"model": ErrorBody}, 404: {"model": ErrorBody}}
MANAGE_ERRORS = {**ERRORS, 409: {"model": ErrorBody}}


@router.post("", response_model=UserPublic, status_code=201,
             responses={**ERRORS, 409: {"model": ErrorBody}})
def create_user(body: UserCreate, conn: SessionDep, user: CurrentUser) -> sa.Row:
    if user.role == Role.STUDENT:
        raise HTTPException(status.HTTP_403_FORBIDDEN, "students cannot create users")
    if user.role == Role.TUTOR:
        if body.role != Role.STUDENT:
            raise HTTPException(status.HTTP_403_FORBIDDEN, "tutors create students only")
        if body.cohort_id is None:
            raise unprocessable("cohort_id", "a tutor must name one of their cohorts")
    if body.cohort_id is not None:
        if user_queries.cohort_by_id(conn, body.cohort_id) is None:
            raise HTTPException(status.HTTP_404_NOT_FOUND, "no such cohort")
        if not can_manage_cohort(conn, user, body.cohort_id):
            raise HTTPException(status.HTTP_403_FORBIDDEN, "not one of your cohorts")
    if user_queries.by_username(conn, body.username) is not None:
        raise HTTPException(status.HTTP_409_CONFLICT, "that username is taken")
    user_id = user_queries.create_user(conn, body.username, hash_password(body.password),
                                       body.role, body.full_name)
    if body.cohort_id is not None:
        user_queries.add_member(conn, body.cohort_id, user_id)
    return user_queries.by_id(conn, user_id)


@router.get("", response_model=list[UserPublic], responses=ERRORS)
def list_users(
    conn: SessionDep, user: CurrentUser,
    role: Role | None = None,
    limit: int = Query(default=200, ge=1, le=1000),
    offset: int = Query(default=0, ge=0, le=10**9),
) -> list[sa.Row]:
    query = sa.select(users)
    if user.role == Role.TUTOR:
        query = query.where(sa.or_(users.c.id == user.id,
                                   users.c.id.in_(user_queries.students_of_tutor(conn, user.id))))
    elif user.role == Role.STUDENT:
        query = query.where(users.c.id == user.id)
    if role is not None:
        query = query.where(users.c.role == role)
    return list(conn.execute(query.order_by(users.c.id).limit(limit).offset(offset)))


@router.get("/me", response_model=UserPublic, responses=ERRORS)
def read_user_me(user: CurrentUser) -> sa.Row:
    return user


@router.put("/me/password", status_code=204, responses={**ERRORS, 400: {"model": ErrorBody}})
def change_password(body: PasswordChange, conn: SessionDep, user: CurrentUser) -> None:
    """Set a new password. Every token issued before it, this request's included, is
    refused from now on (401): log in again with the new password."""
    if not verify_password(body.current_password, user.password_hash):
        raise HTTPException(status.HTTP_400_BAD_REQUEST, "the current password is wrong")
    user_queries.set_password(conn, user.id, hash_password(body.new_password))


@router.get("/{user_id}", response_model=UserPublic, responses=ERRORS)
def read_user(user_id: IdPath, conn: SessionDep, user: CurrentUser) -> sa.Row:
    target = user_queries.by_id(conn, user_id)
    if target is None:
        if user.role == Role.ADMIN:
            raise HTTPException(status.HTTP_404_NOT_FOUND, "no such user")
        raise HTTPException(status.HTTP_403_FORBIDDEN, "not one of your students")
    if target.id != user.id and target.role != Role.STUDENT and user.role != Role.ADMIN:
        raise HTTPException(status.HTTP_403_FORBIDDEN, "not one of your students")
    check_sees_student(conn, user, target.id)
    return target


def managed_user(conn: sa.Connection, user: sa.Row, user_id: int) -> sa.Row:
    """The account `user` may manage: any for an admin, a student of one of their cohorts
    (or themselves) for a tutor. A tutor is told 403 for an unknown id too, as read_user
    does, so ids of other labs' accounts do not leak."""
    if user.role == Role.STUDENT:
        raise HTTPException(status.HTTP_403_FORBIDDEN, "students cannot manage accounts")
    if user_id == user.id:
        return user  # the handlers say what one may not do to oneself
    target = user_queries.by_id(conn, user_id)
    if user.role == Role.ADMIN:
        if target is None:
            raise HTTPException(status.HTTP_404_NOT_FOUND, "no such user")
        return target
    if target is None or target.role != Role.STUDENT:
        raise HTTPException(status.HTTP_403_FORBIDDEN, "not one of your students")
    check_sees_student(conn, user, target.id)
    return target


@router.patch("/{user_id}", response_model=UserPublic, responses=MANAGE_ERRORS)
def update_user(user_id: IdPath, body: UserUpdate, conn: SessionDep, user: CurrentUser,
                hub: HubDep) -> sa.Row:
    """Rename an account, or deactivate it (its logins and tokens are refused at once, a
    live attempt of it is ended and scored as it stands; its attempts and scores stay in
    every report) and reactivate it."""
    target = managed_user(conn, user, user_id)
    if body.is_active is False and target.id == user.id:
        raise HTTPException(status.HTTP_409_CONFLICT, "you cannot deactivate your own account")
    user_queries.update_user(conn, target.id, full_name=body.full_name,
                             is_active=body.is_active)
    if body.is_active is not None and body.is_active != target.is_active:
        log.info("%s %r %s %s %r", user.role, user.username,
                 "reactivated" if body.is_active else "deactivated", target.role, target.username)
    if body.is_active is False:
        conn.commit()  # not holding SQLite's write lock over the worker's round trip
        _end_live_attempt(hub, target.id, f"account deactivated by {user.role} {user.username!r}")
    return user_queries.by_id(conn, target.id)


def _end_live_attempt(hub, user_id: int, reason: str) -> None:
    # Its haptic client's session token would go on driving it otherwise.
    live = hub.registry.of_student(user_id)
    if live is None:
        return
    try:
        hub.command(live.session_id, "end", reason=reason)
    except HubError:
        pass  # it ended meanwhile, or its worker is gone (the hub records it interrupted)


@router.put("/{user_id}/password", status_code=204, responses=MANAGE_ERRORS)
def reset_user_password(user_id: IdPath, body: PasswordReset, conn: SessionDep,
                        user: CurrentUser) -> None:
    """Give an account a new password (a student who forgot theirs). Every token issued
    before it is refused from now on."""
    target = managed_user(conn, user, user_id)
    if target.id == user.id:
        raise HTTPException(status.HTTP_409_CONFLICT,
                            "change your own password with PUT /api/users/me/password")
    user_queries.set_password(conn, target.id, hash_password(body.new_password))
    log.info("%s %r set a new password for %s %r", user.role, user.username, target.role,
             target.username)  # never the password
