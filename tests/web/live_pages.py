"""Helpers of the live-page tests: students of the test cohort made on demand, attempts
started and ended over the real API, the login this tab keeps (sessionStorage) read and
replaced the way web/js/auth.js stores it."""

from __future__ import annotations

import json
import time

from .conftest import PASSWORD, LabServer

AUTH_KEY = "fillsim.auth"  # web/js/auth.js KEY


def make_user(lab: LabServer, username: str, role: str = "student") -> int:
    """A student of the test cohort (made by the tutor) or a tutor (made by the admin)."""
    if username in lab.ids:
        return lab.ids[username]
    maker, body = ("tutor", {"cohort_id": lab.ids["cohort"]}) if role == "student" \
        else ("admin", {"role": role})
    with lab.client(maker) as c:
        r = c.post("/api/users", json={"username": username, "password": PASSWORD,
                                        "full_name": f"QA {username}", **body})
        assert r.status_code == 201, r.text
        lab.ids[username] = r.json()["id"]
    return lab.ids[username]


def start_attempt(lab: LabServer, username: str, exercise: str = "box_practice") -> str:
    with lab.client(username) as c:
        r = c.post("/api/sessions", json={"exercise": exercise})
        assert r.status_code in (200, 201), r.text
        return r.json()["session_id"]


def end_attempt(lab: LabServer, sid: str, timeout_s: float = 120.0) -> None:
    """End a live attempt (frees the worker's slot) and wait until it is no longer live."""
    with lab.client("tutor") as c:
        c.post(f"/api/sessions/{sid}/end")
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if c.get(f"/api/sessions/{sid}").json()["attempt"]["status"] not in (
                    "running", "paused"):
                return
            time.sleep(0.5)
    raise AssertionError(f"{sid} still live after {timeout_s} s")


def stored_auth(page) -> dict:
    return json.loads(page.evaluate(f"sessionStorage.getItem('{AUTH_KEY}')"))


def plant_auth(page, **changes) -> None:
    """Replace fields of the stored login (token, expiresAt in ms since the epoch)."""
    page.evaluate("([key, changes]) => sessionStorage.setItem(key, JSON.stringify("
                  "{...JSON.parse(sessionStorage.getItem(key)), ...changes}))",
                  [AUTH_KEY, changes])


def expired_token(lab: LabServer, username: str, role: str) -> str:
    """A JWT signed with the hub's own key for this user, whose lifetime ended a minute
    ago (FILLSIM_ACCESS_TOKEN_MINUTES is at least 1: a test cannot wait for a real one)."""
    from fillsim.server.api.security import create_access_token

    token, _ = create_access_token(lab.ids[username], role, lab.app.state.settings.secret_key,
                                   minutes=-1)
    return token
