"""Accounts a tutor or an admin manages: a new password for a student who forgot theirs,
renaming, deactivating (logins and tokens refused at once, every attempt kept) and
reactivating. Real hub over HTTP, real SQLite file."""

from __future__ import annotations

import time

import httpx
import pytest

from .conftest import PASSWORD, own_lab

NEW_PASSWORD = "a-fresh-password-7"


@pytest.fixture(scope="module")
def lab_and_worker(tmp_path_factory):
    with own_lab(tmp_path_factory.mktemp("accounts"), "accountlab", "w-acc") as both:
        yield both


@pytest.fixture
def lab(lab_and_worker):
    return lab_and_worker[0]



def _login_status(hub, username: str, password: str) -> int:
    return httpx.post(f"{hub.base_url}/api/auth/token", timeout=30,
                      data={"username": username, "password": password}).status_code


def _new_student(hub, tutor: str, username: str) -> int:
    with hub.client(tutor) as c:
        r = c.post("/api/users", json={"username": username, "password": PASSWORD,
                                       "cohort_id": hub.ids["cohort-A"]})
        assert r.status_code == 201, r.text
        return r.json()["id"]


def test_a_tutor_gives_their_student_a_new_password(lab):
    sid = _new_student(lab, "tutor", "forgetful")
    old_token = lab.login("forgetful", PASSWORD)
    with lab.client("tutor") as c:
        r = c.put(f"/api/users/{sid}/password", json={"new_password": NEW_PASSWORD})
    assert r.status_code == 204, r.text
    assert lab.me_status(old_token) == 401  # a lab PC still logged in as the student is out
    assert _login_status(lab, "forgetful", PASSWORD) == 401
    assert lab.me_status(lab.login("forgetful", NEW_PASSWORD)) == 200


def test_who_may_set_whose_password(lab):
    body = {"json": {"new_password": NEW_PASSWORD}}
    with lab.client("tutor") as c:
        # a student of another tutor's cohort, a tutor, an admin, an unknown id: all 403
        for target in ("carol", "tutor2", "admin"):
            assert c.put(f"/api/users/{lab.ids[target]}/password", **body).status_code == 403
        assert c.put("/api/users/999999/password", **body).status_code == 403
        r = c.put(f"/api/users/{lab.ids['tutor']}/password", **body)
        assert r.status_code == 409 and "/api/users/me/password" in r.json()["detail"]
    with lab.client("alice") as c:
        r = c.put(f"/api/users/{lab.ids['bob']}/password", **body)
        assert r.status_code == 403 and "students cannot" in r.json()["detail"]
    with lab.client("admin") as c:
        assert c.put("/api/users/999999/password", **body).status_code == 404
        r = c.put(f"/api/users/{lab.ids['bob']}/password", json={"new_password": "short"})
        assert r.status_code == 422
        assert c.put(f"/api/users/{lab.ids['bob']}/password",
                     json={"new_password": NEW_PASSWORD, "extra": 1}).status_code == 422
    assert lab.me_status(lab.tokens["bob"]) == 200  # none of the refused requests touched bob


def test_an_admin_resets_a_tutors_password(lab):
    tid = lab.ids["tutor2"]
    with lab.client("admin") as c:
        assert c.put(f"/api/users/{tid}/password",
                     json={"new_password": NEW_PASSWORD}).status_code == 204
    assert lab.me_status(lab.tokens["tutor2"]) == 401
    lab.tokens["tutor2"] = lab.login("tutor2", NEW_PASSWORD)


def test_deactivating_refuses_logins_and_keeps_the_attempts(lab):
    sid = _new_student(lab, "tutor", "leaver")
    token = lab.login("leaver", PASSWORD)
    with lab.client("tutor") as c:
        r = c.post("/api/sessions", json={"exercise": "box_practice", "student_id": sid})
        assert r.status_code == 201, r.text
        attempt, session = r.json()["attempt_id"], r.json()["session_id"]
        r = c.patch(f"/api/users/{sid}", json={"is_active": False})
        assert r.status_code == 200, r.text
        assert r.json()["is_active"] is False
    assert lab.me_status(token) == 401
    # told why, with the right password only (a wrong one reveals nothing)
    r = httpx.post(f"{lab.base_url}/api/auth/token", timeout=30,
                   data={"username": "leaver", "password": PASSWORD})
    assert r.status_code == 403 and "deactivated" in r.json()["detail"]
    assert _login_status(lab, "leaver", "not-the-password") == 401
    with lab.client("tutor") as c:
        # its live attempt was ended (its haptic client's token would drive it on)
        ended = c.get(f"/api/sessions/{session}").json()
        assert ended["attempt"]["status"] == "ended", ended
        assert ended["attempt"]["end_reason"] == "account deactivated by tutor 'tutor'"
        # still listed for the tutor, with the attempt in the student's report
        listed = {u["username"]: u for u in c.get("/api/users").json()}
        assert listed["leaver"]["is_active"] is False
        report = c.get(f"/api/reports/students/{sid}").json()
        assert attempt in [a["attempt_id"] for a in report["attempts"]]
        r = c.patch(f"/api/users/{sid}", json={"is_active": True})
        assert r.status_code == 200 and r.json()["is_active"] is True
    assert lab.me_status(token) == 401  # the token of before stays refused
    assert lab.me_status(lab.login("leaver", PASSWORD)) == 200


def test_renaming_and_the_rules_of_an_update(lab):
    with lab.client("tutor") as c:
        r = c.patch(f"/api/users/{lab.ids['alice']}", json={"full_name": "Alice Liddell"})
        assert r.status_code == 200 and r.json()["full_name"] == "Alice Liddell"
        assert r.json()["is_active"] is True
        assert c.patch(f"/api/users/{lab.ids['alice']}", json={}).status_code == 422
        assert c.patch(f"/api/users/{lab.ids['alice']}",
                       json={"full_name": "x" * 201}).status_code == 422
        assert c.patch(f"/api/users/{lab.ids['carol']}",
                       json={"is_active": False}).status_code == 403
        assert c.patch(f"/api/users/{lab.ids['tutor2']}",
                       json={"is_active": False}).status_code == 403
    with lab.client("admin") as c:
        r = c.patch(f"/api/users/{lab.ids['admin']}", json={"is_active": False})
        assert r.status_code == 409 and "your own account" in r.json()["detail"]
        assert c.get("/api/users/me").status_code == 200
        assert c.patch("/api/users/999999", json={"full_name": "n"}).status_code == 404
    assert lab.me_status(lab.tokens["carol"]) == 200
    assert lab.me_status(lab.tokens["tutor2"]) == 200


def test_an_attempt_keeps_who_ended_it(lab):
    sid = _new_student(lab, "tutor", "ender")
    lab.tokens["ender"] = lab.login("ender", PASSWORD)
    with lab.client("tutor") as c:
        r = c.post("/api/sessions", json={"exercise": "box_practice", "student_id": sid})
        assert r.status_code == 201, r.text
        by_tutor = r.json()["session_id"]
        assert c.post(f"/api/sessions/{by_tutor}/end").status_code == 200
    with lab.client("ender") as c:
        r = c.post("/api/sessions", json={"exercise": "box_practice"})
        assert r.status_code == 201, r.text
        by_student = r.json()["session_id"]
        assert c.post(f"/api/sessions/{by_student}/end").status_code == 200
    with lab.client("admin") as c:
        reasons = {a["session_id"]: a["end_reason"]
                   for a in c.get(f"/api/reports/students/{sid}").json()["attempts"]}
        csv = c.get(f"/api/reports/students/{sid}/csv").text.splitlines()
    assert reasons == {by_tutor: "ended by tutor 'tutor'", by_student: "ended by its student"}
    assert csv[0].split(",")[:5] == ["session_id", "student", "exercise", "status", "end_reason"]
    assert any("ended by tutor 'tutor'" in line for line in csv[1:])


def test_an_attempt_the_worker_ended_says_why_in_words(lab_and_worker):
    lab, worker = lab_and_worker
    with lab.client("ender") as c:
        sid = c.post("/api/sessions", json={"exercise": "box_practice"}).json()["session_id"]
        worker.end_by_itself(sid, "time_limit")
        deadline = time.monotonic() + 10.0
        while (attempt := c.get(f"/api/sessions/{sid}").json()["attempt"])["status"] != "ended":
            assert time.monotonic() < deadline, attempt
            time.sleep(0.1)
    assert attempt["end_reason"] == "the exercise's time ran out"
