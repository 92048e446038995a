"""Revoked access tokens (logout): a denylist by jti, kept until each token would expire."""

from __future__ import annotations

import time

import sqlalchemy as sa
from fillsim.server.store.tables import revoked_tokens


def revoke(conn: sa.Connection, jti: str, user_id: int, expires_at: float) -> None:
    """Refuse this token from now on; rows of tokens past their expiry go at the same time
    (an expired token is refused anyway), so the table holds at most a day of logouts."""
    now = time.time()
    conn.execute(revoked_tokens.delete().where(revoked_tokens.c.expires_at < now))
    if expires_at >= now and not is_revoked(conn, jti):
        conn.execute(revoked_tokens.insert().values(jti=jti, user_id=user_id,
                                                    expires_at=expires_at))


def is_revoked(conn: sa.Connection, jti: str) -> bool:
    row = conn.execute(sa.select(revoked_tokens.c.jti).where(revoked_tokens.c.jti == jti))
    return row.first() is not None
