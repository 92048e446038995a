"""Access tokens end before their 12 h: a logout refuses that token, a password change
every token issued before it; REST, both WebSockets and the session-credentials route
all refuse them the same way."""

from __future__ import annotations

import time

import httpx
import jwt
import pytest
from fillsim.server.api.routes import live as live_routes
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from .conftest import PASSWORD, own_lab


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    with own_lab(tmp_path_factory.mktemp("revoke"), "revokelab", "w-r") as (hub, _):
        yield hub



def _ws(hub, path: str, token: str) -> str:
    return hub.base_url.replace("http://", "ws://") + f"{path}?token={token}"


def _closed_with(ws) -> int:
    with pytest.raises(ConnectionClosed) as info:
        while True:
            ws.recv(timeout=10)
    return info.value.rcvd.code


def test_logout_refuses_that_token_only(lab):
    first, second = lab.login("bob", PASSWORD), lab.login("bob", PASSWORD)
    assert lab.me_status(first) == 200
    r = httpx.post(f"{lab.base_url}/api/auth/logout", timeout=30,
                   headers={"Authorization": f"Bearer {first}"})
    assert r.status_code == 204, r.text
    assert lab.me_status(first) == 401
    assert lab.me_status(second) == 200  # the lab PC's client token of the same user goes on
    r = httpx.post(f"{lab.base_url}/api/auth/logout", timeout=30,
                   headers={"Authorization": f"Bearer {first}"})
    assert r.status_code == 401


def test_password_change_refuses_every_older_token(lab):
    with lab.client("admin") as c:
        r = c.post("/api/users", json={"username": "dora", "password": PASSWORD})
        assert r.status_code == 201, r.text
    browser, client = lab.login("dora", PASSWORD), lab.login("dora", PASSWORD)
    r = httpx.put(f"{lab.base_url}/api/users/me/password", timeout=30,
                  headers={"Authorization": f"Bearer {browser}"},
                  json={"current_password": PASSWORD, "new_password": "a-new-password-2"})
    assert r.status_code == 204, r.text
    assert lab.me_status(browser) == 401 and lab.me_status(client) == 401
    with pytest.raises(httpx.HTTPStatusError):
        lab.login("dora", PASSWORD)
    fresh = lab.login("dora", "a-new-password-2")
    assert lab.me_status(fresh) == 200


def test_a_token_of_the_old_format_is_refused(lab):
    """Signed with the right key but without jti/ver (issued before revocation)."""
    now = int(time.time())
    old = jwt.encode({"sub": str(lab.ids["alice"]), "role": "student", "iat": now,
                      "exp": now + 3600}, lab.settings.secret_key, algorithm="HS256")
    assert lab.me_status(old) == 401


def test_sockets_and_credentials_refuse_a_logged_out_token(lab, monkeypatch):
    monkeypatch.setattr(live_routes, "TOKEN_RECHECK_S", 0.3)
    token = lab.login("carol", PASSWORD)
    auth = {"Authorization": f"Bearer {token}"}
    with httpx.Client(base_url=lab.base_url, headers=auth, timeout=30) as c:
        r = c.post("/api/sessions", json={"exercise": "box_practice"})
        assert r.status_code == 201, r.text
        sid = r.json()["session_id"]
        assert c.get(f"/api/sessions/{sid}/connection").status_code == 200
    with connect(_ws(lab, f"/api/sessions/{sid}/frames", token), open_timeout=10) as frames, \
            connect(_ws(lab, f"/api/sessions/{sid}/drive", token), open_timeout=10) as drive:
        frames.recv(timeout=10)  # STATIC: the viewer is in
        drive.send('{"position": [0, 0, 0.009]}')
        assert '"seq"' in drive.recv(timeout=10)
        assert httpx.post(f"{lab.base_url}/api/auth/logout", headers=auth,
                          timeout=30).status_code == 204
        assert _closed_with(frames) == 4401  # open sockets are cut off
        assert _closed_with(drive) == 4401
    for path in (f"/api/sessions/{sid}/frames", f"/api/sessions/{sid}/drive"):
        with connect(_ws(lab, path, token), open_timeout=10) as ws:
            assert _closed_with(ws) == 4401
    with httpx.Client(base_url=lab.base_url, headers=auth, timeout=30) as c:
        assert c.get(f"/api/sessions/{sid}/connection").status_code == 401  # the zenoh token
    with lab.client("carol") as c:
        assert c.post(f"/api/sessions/{sid}/end").status_code == 200
