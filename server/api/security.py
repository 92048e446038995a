"""Password hashing (Argon2 via pwdlib) and access tokens (JWT via pyjwt).

A token names its user (`sub`), the user's token version when it was issued (`ver`: a
password change bumps it) and its own id (`jti`: a logout puts it on the denylist).
"""

from __future__ import annotations

import secrets
import time
from dataclasses import dataclass

import jwt
from pwdlib import PasswordHash
from pwdlib.hashers.argon2 import Argon2Hasher

ALGORITHM = "HS256"
_hasher = PasswordHash((Argon2Hasher(),))
# Verified when the username is unknown, so a login takes as long either way.
_DUMMY_HASH = _hasher.hash("not-a-password-of-anyone")


def hash_password(password: str) -> str:
    return _hasher.hash(password)


def verify_password(password: str, password_hash: str | None) -> bool:
    if password_hash is None:
        _hasher.verify(password, _DUMMY_HASH)
        return False
    try:
        return _hasher.verify(password, password_hash)
    except Exception:  # a malformed stored hash is a failed login, not a crash
        return False


@dataclass(frozen=True)
class AccessClaims:
    user_id: int
    version: int  # users.token_version at issue
    jti: str
    expires_at: int  # s since the epoch


def create_access_token(user_id: int, role: str, secret: str, minutes: int,
                        version: int = 0) -> tuple[str, int]:
    expires_in = minutes * 60
    now = int(time.time())
    claims = {"sub": str(user_id), "role": role, "iat": now, "exp": now + expires_in,
              "ver": version, "jti": secrets.token_urlsafe(16)}
    return jwt.encode(claims, secret, algorithm=ALGORITHM), expires_in


def decode_access_token(token: str, secret: str) -> AccessClaims | None:
    """The claims of a well-signed, unexpired token; None otherwise. Tokens without a jti
    or a version (issued before revocation existed) are refused: one login more."""
    try:
        claims = jwt.decode(token, secret, algorithms=[ALGORITHM],
                            options={"require": ["sub", "exp", "jti", "ver"]})
        jti, version = claims["jti"], claims["ver"]
        if not isinstance(jti, str) or not 1 <= len(jti) <= 64:
            return None
        if not isinstance(version, int) or isinstance(version, bool):
            return None
        return AccessClaims(int(claims["sub"]), version, jti, int(claims["exp"]))
    except (jwt.PyJWTError, ValueError, TypeError, KeyError, OverflowError):
        return None
