"""One live session per student: asking again re-attaches to it, anything else while it
lives is a 409 naming it, ending it frees the student; one student cannot fill a worker."""

from __future__ import annotations

import threading

import httpx
import pytest

from .conftest import own_lab

SLOTS = 8  # the lab of the QA report: one worker of 8 sessions


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    with own_lab(tmp_path_factory.mktemp("limits"), "limitlab", "w-8",
                 max_sessions=SLOTS) as (hub, _):
        yield hub


def _live_of(hub, who: str) -> list[str]:
    with hub.client("admin") as c:
        rows = c.get("/api/sessions", params={"live": True, "student_id": hub.ids[who]}).json()
    return [r["session_id"] for r in rows]


def _end(hub, who: str, sid: str) -> None:
    with hub.client(who) as c:
        assert c.post(f"/api/sessions/{sid}/end").status_code == 200


def test_a_student_asking_again_gets_the_same_session(lab):
    with lab.client("alice") as c:
        first = c.post("/api/sessions", json={"exercise": "box_practice"})
        assert first.status_code == 201, first.text
        for _ in range(SLOTS):  # the QA report's loop: every call used to take a slot
            again = c.post("/api/sessions", json={"exercise": "box_practice"})
            assert again.status_code == 200, again.text
            assert again.json()["session_id"] == first.json()["session_id"]
            assert again.json()["token_hex"] == first.json()["token_hex"]
    assert _live_of(lab, "alice") == [first.json()["session_id"]]
    assert len(lab.app.state.hub.registry) == 1
    with lab.client("bob") as c:  # the others still find a slot
        r = c.post("/api/sessions", json={"exercise": "box_practice"})
        assert r.status_code == 201, r.text
    _end(lab, "bob", r.json()["session_id"])
    _end(lab, "alice", first.json()["session_id"])


def test_another_start_while_live_is_409_naming_it_until_ended(lab):
    with lab.client("alice") as c:
        r = c.post("/api/sessions", json={"exercise": "box_practice"})
        assert r.status_code == 201, r.text
        sid = r.json()["session_id"]
        other = c.post("/api/sessions", json={"exercise": "class1_molar"})
        assert other.status_code == 409, other.text
        assert sid in other.json()["detail"]
        assert other.headers["location"] == f"/api/sessions/{sid}"
    with lab.client("tutor") as c:  # a tutor starting one for her: told which one she has
        r = c.post("/api/sessions", json={"exercise": "box_practice",
                                          "student_id": lab.ids["alice"]})
        assert r.status_code == 409 and sid in r.json()["detail"]
    _end(lab, "alice", sid)
    with lab.client("alice") as c:
        r = c.post("/api/sessions", json={"exercise": "class1_molar"})
        assert r.status_code == 201, r.text
        assert r.json()["session_id"] != sid
    assert _live_of(lab, "alice") == [r.json()["session_id"]]
    _end(lab, "alice", r.json()["session_id"])


def test_a_tutors_session_for_a_student_is_theirs_to_reattach(lab):
    with lab.client("tutor") as c:
        r = c.post("/api/sessions", json={"exercise": "box_practice",
                                          "student_id": lab.ids["bob"]})
        assert r.status_code == 201, r.text
    with lab.client("bob") as c:
        again = c.post("/api/sessions", json={"exercise": "box_practice"})
        assert again.status_code == 200 and again.json()["session_id"] == r.json()["session_id"]
    _end(lab, "bob", r.json()["session_id"])


def test_concurrent_starts_of_one_student_place_one_session(lab):
    codes: list[int] = []
    sids: set[str] = set()
    lock = threading.Lock()

    def start() -> None:
        r = httpx.post(f"{lab.base_url}/api/sessions", json={"exercise": "box_practice"},
                       headers={"Authorization": f"Bearer {lab.tokens['carol']}"}, timeout=30)
        with lock:
            codes.append(r.status_code)
            if r.status_code in (200, 201):
                sids.add(r.json()["session_id"])

    threads = [threading.Thread(target=start) for _ in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    assert codes.count(201) == 1 and set(codes) <= {200, 201, 409}, codes
    assert _live_of(lab, "carol") == list(sids)
    _end(lab, "carol", sids.pop())
