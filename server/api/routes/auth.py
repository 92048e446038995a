"""OAuth2 password flow: POST /api/auth/token returns a JWT; POST /api/auth/logout
revokes the one it is called with."""

from __future__ import annotations

import logging
from typing import Annotated

from fastapi import APIRouter, Depends, HTTPException, status
from fastapi.security import OAuth2PasswordRequestForm
from fillsim.schemas.api import ErrorBody, Token
from fillsim.server.api.deps import CurrentClaims, SessionDep, SettingsDep
from fillsim.server.api.security import create_access_token, verify_password
from fillsim.server.store import tokens as token_queries
from fillsim.server.store import users as user_queries

log = logging.getLogger(__name__)
router = APIRouter(prefix="/auth", tags=["auth"])


DEACTIVATED = "this account is deactivated: ask your tutor or the lab's admin"


@router.post("/token", response_model=Token,
             responses={401: {"model": ErrorBody}, 403: {"model": ErrorBody}})
def login_access_token(
    conn: SessionDep, settings: SettingsDep,
    form: Annotated[OAuth2PasswordRequestForm, Depends()],
) -> Token:
    user = user_queries.by_username(conn, form.username[:64])
    ok = verify_password(form.password[:128], user.password_hash if user else None)
    if user is None or not ok:
        log.info("failed login for %r", form.username[:64])  # never the password
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED, "incorrect username or password",
            headers={"WWW-Authenticate": "Bearer"},
        )
    if not user.is_active:
        # told only to whoever knows the password: it is theirs, and they should know why
        log.info("login of deactivated account %r refused", user.username)
        raise HTTPException(status.HTTP_403_FORBIDDEN, DEACTIVATED)
    token, expires_in = create_access_token(user.id, user.role, settings.secret_key,
                                            settings.access_token_minutes, user.token_version)
    return Token(access_token=token, expires_in=expires_in, role=user.role, user_id=user.id)


@router.post("/logout", status_code=204, responses={401: {"model": ErrorBody}})
def logout(conn: SessionDep, claims: CurrentClaims) -> None:
    """Revoke the bearer token of this request: from now on it is refused (401) on every
    route and WebSocket. Other tokens of the user stay valid (a password change ends them
    all)."""
    token_queries.revoke(conn, claims.jti, claims.user_id, float(claims.expires_at))
