"""FastAPI dependencies: database connection, current user, roles, the hub.

Roles are dependencies (`TutorUser`, `AdminUser`); what a user may see of another user
is decided by `can_see_student` in one place.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated

import sqlalchemy as sa
from fastapi import Depends, HTTPException, Path, Request, status
from fastapi.exceptions import RequestValidationError
from fastapi.security import OAuth2PasswordBearer
from fillsim.schemas.api import Role
from fillsim.server.api.security import AccessClaims, decode_access_token
from fillsim.server.hub import Hub
from fillsim.server.settings import Settings
from fillsim.server.store import Store
from fillsim.server.store import exercises as exercise_queries
from fillsim.server.store import tokens as token_queries
from fillsim.server.store import users as user_queries

oauth2_scheme = OAuth2PasswordBearer(tokenUrl="/api/auth/token")

# SQLite integers are 64-bit; bounding ids keeps oversized input a 422, not an overflow.
IdPath = Annotated[int, Path(ge=1, le=2**62)]


def get_settings(request: Request) -> Settings:
    return request.app.state.settings


def get_store(request: Request) -> Store:
    return request.app.state.store


def get_hub(request: Request) -> Hub:
    return request.app.state.hub


SettingsDep = Annotated[Settings, Depends(get_settings)]
StoreDep = Annotated[Store, Depends(get_store)]
HubDep = Annotated[Hub, Depends(get_hub)]


def get_conn(store: StoreDep, request: Request) -> Iterator[sa.Connection]:
    """One transaction per request, committed when the handler returns.

    A handler that then waits on a worker commits first (conn.commit()), so it never
    holds SQLite's write lock over a zenoh round trip; the next query begins again.
    """
    with store.engine.connect() as conn:
        conn.info["read_only"] = request.method in ("GET", "HEAD")
        try:
            yield conn
            conn.commit()
        finally:
            conn.info.pop("read_only", None)


SessionDep = Annotated[sa.Connection, Depends(get_conn)]
TokenDep = Annotated[str, Depends(oauth2_scheme)]

_UNAUTHORIZED = HTTPException(
    status_code=status.HTTP_401_UNAUTHORIZED,
    detail="could not validate credentials",
    headers={"WWW-Authenticate": "Bearer"},
)


def authenticate(conn: sa.Connection, token: str,
                 settings: Settings) -> tuple[sa.Row, AccessClaims] | None:
    """The user of a valid token and its claims, or None: badly signed or expired, of an
    unknown or inactive user, issued before the user's last password change (version),
    or logged out (jti on the denylist). Every HTTP request and WebSocket comes here; it
    costs two primary-key lookups."""
    claims = decode_access_token(token, settings.secret_key)
    if claims is None or not 1 <= claims.user_id <= 2**62:
        return None
    user = user_queries.by_id(conn, claims.user_id)
    if user is None or not user.is_active or claims.version != user.token_version:
        return None
    if token_queries.is_revoked(conn, claims.jti):
        return None
    return user, claims


def user_from_token(conn: sa.Connection, token: str, settings: Settings) -> sa.Row | None:
    found = authenticate(conn, token, settings)
    return found[0] if found else None


def get_current_user(conn: SessionDep, token: TokenDep, settings: SettingsDep) -> sa.Row:
    user = user_from_token(conn, token, settings)
    if user is None:
        raise _UNAUTHORIZED
    return user


def get_current_claims(conn: SessionDep, token: TokenDep,
                       settings: SettingsDep) -> AccessClaims:
    found = authenticate(conn, token, settings)
    if found is None:
        raise _UNAUTHORIZED
    return found[1]


CurrentClaims = Annotated[AccessClaims, Depends(get_current_claims)]
CurrentUser = Annotated[sa.Row, Depends(get_current_user)]


def require_tutor(user: CurrentUser) -> sa.Row:
    if user.role not in (Role.TUTOR, Role.ADMIN):
        raise HTTPException(status.HTTP_403_FORBIDDEN, "tutors and admins only")
    return user


def require_admin(user: CurrentUser) -> sa.Row:
    if user.role != Role.ADMIN:
        raise HTTPException(status.HTTP_403_FORBIDDEN, "admins only")
    return user


TutorUser = Annotated[sa.Row, Depends(require_tutor)]
AdminUser = Annotated[sa.Row, Depends(require_admin)]


def unprocessable(field: str, message: str) -> RequestValidationError:
    """A 422 shaped like FastAPI's own, for checks that need the database."""
    return RequestValidationError([{"loc": ["body", field], "msg": message,
                                    "type": "value_error"}])


def can_see_student(conn: sa.Connection, user: sa.Row, student_id: int) -> bool:
    if user.role == Role.ADMIN or user.id == student_id:
        return True
    if user.role == Role.TUTOR:
        return user_queries.tutor_sees_student(conn, user.id, student_id)
    return False


def check_sees_student(conn: sa.Connection, user: sa.Row, student_id: int) -> None:
    if not can_see_student(conn, user, student_id):
        raise HTTPException(status.HTTP_403_FORBIDDEN, "not one of your students")


def exercise_or_404(conn: sa.Connection, name: str, available_only: bool = False) -> sa.Row:
    """The exercise of that name (one that students may start, if available_only), or 404."""
    row = exercise_queries.by_name(conn, name)
    if row is None or (available_only and not row.available):
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no such exercise: {name!r}")
    return row


def can_manage_cohort(conn: sa.Connection, user: sa.Row, cohort_id: int) -> bool:
    if user.role == Role.ADMIN:
        return True
    return user.role == Role.TUTOR and user_queries.is_member(conn, cohort_id, user.id)
