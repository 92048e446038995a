"""Renaming and deleting cohorts: a tutor's typo, a finished year. Deleting refuses while
students are in the cohort and never loses an attempt. Real hub over HTTP, real SQLite."""

from __future__ import annotations

import pytest

from .conftest import own_lab


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    with own_lab(tmp_path_factory.mktemp("cohorts"), "cohortlab", "w-coh") as (hub, _):
        yield hub


def _names(hub, who: str) -> list[str]:
    with hub.client(who) as c:
        return [k["name"] for k in c.get("/api/cohorts").json()]


def test_a_tutor_renames_their_cohort(lab):
    cid = lab.ids["cohort-A"]
    with lab.client("tutor") as c:
        r = c.patch(f"/api/cohorts/{cid}", json={"name": "  year-2 group A  "})
        assert r.status_code == 200, r.text
        assert r.json()["name"] == "year-2 group A"  # blanks around it dropped
        assert c.get(f"/api/cohorts/{cid}").json()["name"] == "year-2 group A"
        # its own name again is no conflict; another cohort's is
        assert c.patch(f"/api/cohorts/{cid}", json={"name": "year-2 group A"}).status_code == 200
        r = c.patch(f"/api/cohorts/{cid}", json={"name": "cohort-B"})
        assert r.status_code == 409 and "exists" in r.json()["detail"]
        for bad in ({"name": "   "}, {"name": "x" * 101}, {}, {"name": "ok", "lab": "other"}):
            assert c.patch(f"/api/cohorts/{cid}", json=bad).status_code == 422, bad
    assert "year-2 group A" in _names(lab, "alice")  # its students see the new name


def test_only_a_cohorts_tutors_and_admins_rename_or_delete_it(lab):
    cid = lab.ids["cohort-B"]
    for who, code in (("tutor", 403), ("alice", 403), ("carol", 403)):
        with lab.client(who) as c:
            assert c.patch(f"/api/cohorts/{cid}", json={"name": "mine"}).status_code == code
            assert c.delete(f"/api/cohorts/{cid}").status_code == code
    with lab.client("admin") as c:
        assert c.patch("/api/cohorts/999999", json={"name": "gone"}).status_code == 404
        assert c.delete("/api/cohorts/999999").status_code == 404
    assert "cohort-B" in _names(lab, "admin")


def test_a_cohort_with_students_is_not_deleted(lab):
    cid = lab.ids["cohort-B"]
    with lab.client("tutor2") as c:
        r = c.delete(f"/api/cohorts/{cid}")
        assert r.status_code == 409, r.text
        assert "1 student:" in r.json()["detail"] and "move or remove" in r.json()["detail"]
        members = [m["username"] for m in c.get(f"/api/cohorts/{cid}").json()["members"]]
    assert "carol" in members


def test_deleting_a_cohort_keeps_every_attempt(lab):
    with lab.client("tutor2") as c:
        r = c.post("/api/cohorts", json={"name": "typo-cohort"})
        assert r.status_code == 201, r.text
        typo = r.json()["id"]
        assert c.post("/api/assignments", json={"exercise": "box_practice",
                                                "cohort_id": typo}).status_code == 201
        assert c.delete(f"/api/cohorts/{typo}").status_code == 204
        assert c.get(f"/api/cohorts/{typo}").status_code == 404
        assert all(a["cohort_id"] != typo for a in c.get("/api/assignments").json())
    assert "typo-cohort" not in _names(lab, "tutor2")

    # a finished year: its student has an attempt, moves on, the cohort goes
    cid = lab.ids["cohort-B"]
    with lab.client("carol") as c:
        sid = c.post("/api/sessions", json={"exercise": "box_practice"}).json()["session_id"]
        assert c.post(f"/api/sessions/{sid}/end").status_code == 200
    with lab.client("admin") as c:
        assert c.delete(f"/api/cohorts/{cid}/members/{lab.ids['carol']}").status_code == 204
        assert c.delete(f"/api/cohorts/{cid}").status_code == 204
        report = c.get(f"/api/reports/students/{lab.ids['carol']}").json()
        assert sid in [a["session_id"] for a in report["attempts"]]
        assert c.get(f"/api/users/{lab.ids['tutor2']}").status_code == 200


def test_a_name_taken_meanwhile_is_a_conflict_not_a_crash(lab):
    """The table's unique constraint is what refuses a taken name, so two requests at
    once for the same name get a 409 for the second, not a 500."""
    from fastapi import HTTPException
    from fillsim.server.api.routes.cohorts import _name_unique
    from fillsim.server.store import users as user_queries

    with lab.client("tutor") as c:
        assert c.post("/api/cohorts", json={"name": "race-name"}).status_code == 201
    with lab.app.state.store.engine.connect() as conn:
        with pytest.raises(HTTPException) as refused, _name_unique():
            user_queries.create_cohort(conn, "race-name", "cohortlab")
        conn.rollback()
    assert refused.value.status_code == 409 and "exists" in refused.value.detail
