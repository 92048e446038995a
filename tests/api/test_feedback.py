"""A tutor's written feedback on an attempt: its tutors and admins write it, its student
reads it in the progress report, nobody else sees it. Real hub over HTTP, a fake worker
over zenoh, a real SQLite file."""

from __future__ import annotations

import csv
import io
import time

import pytest
from fillsim.schemas.api import NotesChanged
from websockets.sync.client import connect

from .conftest import own_lab

NOTE = "Good margins. Condense the second increment harder before you cure it."


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    with own_lab(tmp_path_factory.mktemp("feedback"), "notelab", "w-note") as (hub, _):
        yield hub


def _finished_attempt(lab, student: str) -> str:
    with lab.client(student) as c:
        r = c.post("/api/sessions", json={"exercise": "box_practice"})
        assert r.status_code == 201, r.text
        sid = r.json()["session_id"]
        assert c.post(f"/api/sessions/{sid}/end").status_code == 200
    return sid


@pytest.fixture(scope="module")
def alices(lab):
    return _finished_attempt(lab, "alice")


def test_the_tutor_writes_and_the_student_reads_it_in_the_report(lab, alices):
    with lab.client("tutor") as c:
        r = c.post(f"/api/sessions/{alices}/feedback", json={"text": f"  {NOTE}\n"})
        assert r.status_code == 201, r.text
        note = r.json()
    assert (note["text"], note["author"], note["author_role"], note["session_id"]) == (
        NOTE, "tutor", "tutor", alices)
    with lab.client("alice") as c:
        assert c.get(f"/api/sessions/{alices}/feedback").json() == [note]
        progress = c.get(f"/api/reports/students/{lab.ids['alice']}").json()
        counts = {a["session_id"]: a["feedback_count"] for a in progress["attempts"]}
        assert counts[alices] == 1
        # every view of the attempt counts it alike
        listed = {a["session_id"]: a["feedback_count"] for a in c.get("/api/sessions").json()}
        assert listed[alices] == 1
        assert c.get(f"/api/sessions/{alices}").json()["attempt"]["feedback_count"] == 1
        assert c.get(f"/api/sessions/{alices}/series").json()["attempt"]["feedback_count"] == 1
        # the student reads it and cannot write or delete feedback
        assert c.post(f"/api/sessions/{alices}/feedback",
                      json={"text": "I did!"}).status_code == 403
        assert c.delete(f"/api/sessions/{alices}/feedback/{note['id']}").status_code == 403
    with lab.client("tutor") as c:
        # the tutor's CSV of the student's attempts keeps it (the cell as written)
        r = c.get(f"/api/reports/students/{lab.ids['alice']}/csv")
        table = list(csv.DictReader(io.StringIO(r.text)))
        assert {row["session_id"]: row["feedback"] for row in table}[alices] == f"tutor: {NOTE}"
        assert c.delete(f"/api/sessions/{alices}/feedback/{note['id']}").status_code == 204
        assert c.get(f"/api/sessions/{alices}/feedback").json() == []


def test_nobody_outside_the_students_tutors_sees_or_writes_it(lab, alices):
    with lab.client("tutor") as c:
        note = c.post(f"/api/sessions/{alices}/feedback", json={"text": NOTE}).json()
    for other in ("bob", "tutor2", "carol"):  # a classmate, another cohort's tutor and student
        with lab.client(other) as c:
            assert c.get(f"/api/sessions/{alices}/feedback").status_code == 403, other
            assert c.post(f"/api/sessions/{alices}/feedback",
                          json={"text": "x"}).status_code == 403, other
            assert c.delete(f"/api/sessions/{alices}/feedback/{note['id']}"
                            ).status_code == 403, other
    with lab.client() as anonymous:
        assert anonymous.get(f"/api/sessions/{alices}/feedback").status_code == 401
    with lab.client("alice") as c:
        assert [n["id"] for n in c.get(f"/api/sessions/{alices}/feedback").json()] == [
            note["id"]]


def test_only_its_author_or_an_admin_deletes_it(lab, alices):
    bobs = _finished_attempt(lab, "bob")
    with lab.client("admin") as c:
        admins = c.post(f"/api/sessions/{alices}/feedback", json={"text": "Seen. Well done."})
        assert admins.status_code == 201 and admins.json()["author_role"] == "admin"
    with lab.client("tutor") as c:
        assert c.delete(f"/api/sessions/{alices}/feedback/{admins.json()['id']}"
                        ).json()["detail"] == "only its author or an admin can delete feedback"
        own = c.post(f"/api/sessions/{alices}/feedback", json={"text": NOTE}).json()
        # a note is deleted through its own attempt only
        assert c.delete(f"/api/sessions/{bobs}/feedback/{own['id']}").status_code == 404
    with lab.client("admin") as c:
        assert c.delete(f"/api/sessions/{alices}/feedback/{own['id']}").status_code == 204
        assert c.delete(f"/api/sessions/{alices}/feedback/{own['id']}").status_code == 404
        left = {n["id"] for n in c.get(f"/api/sessions/{alices}/feedback").json()}
    assert admins.json()["id"] in left and own["id"] not in left


def test_its_author_corrects_it_and_nobody_else(lab, alices):
    with lab.client("tutor") as c:
        note = c.post(f"/api/sessions/{alices}/feedback", json={"text": "Good margns."}).json()
        assert note["edited_at"] is None
        r = c.patch(f"/api/sessions/{alices}/feedback/{note['id']}",
                    json={"text": " Good margins. "})
        assert r.status_code == 200, r.text
        fixed = r.json()
        assert fixed["text"] == "Good margins." and fixed["edited_at"] >= note["created_at"]
        assert (fixed["id"], fixed["created_at"], fixed["author"]) == (
            note["id"], note["created_at"], note["author"])
        assert c.patch(f"/api/sessions/{alices}/feedback/{note['id']}",
                       json={"text": "  "}).status_code == 422
    for other in ("admin", "alice"):  # the words stay the author's (an admin deletes)
        with lab.client(other) as c:
            assert c.patch(f"/api/sessions/{alices}/feedback/{note['id']}",
                           json={"text": "Rewritten."}).status_code == 403, other
    with lab.client("alice") as c:
        seen = {n["id"]: n["text"] for n in c.get(f"/api/sessions/{alices}/feedback").json()}
    assert seen[note["id"]] == "Good margins."


@pytest.mark.parametrize("body", [
    {"text": ""}, {"text": "   \n "}, {"text": "x" * 4001}, {"text": 42}, {},
    {"text": NOTE, "author_id": 1},
])
def test_bad_feedback_is_refused_with_a_clear_error(lab, alices, body):
    with lab.client("tutor") as c:
        before = len(c.get(f"/api/sessions/{alices}/feedback").json())
        r = c.post(f"/api/sessions/{alices}/feedback", json=body)
        assert r.status_code == 422, r.text
        assert r.json()["detail"], r.text
        assert len(c.get(f"/api/sessions/{alices}/feedback").json()) == before


def test_feedback_on_no_such_attempt_is_404(lab):
    with lab.client("tutor") as c:
        r = c.post("/api/sessions/no-such-session/feedback", json={"text": NOTE})
        assert r.status_code == 404 and r.json()["detail"] == "no such session"


def _unread(client, sid: str) -> tuple[int, int]:
    """(notes, new to the student) of an attempt in each view of it, which must agree."""
    views = [
        next(a for a in client.get("/api/sessions").json() if a["session_id"] == sid),
        client.get(f"/api/sessions/{sid}").json()["attempt"],
        client.get(f"/api/sessions/{sid}/series").json()["attempt"],
    ]
    seen = {(a["feedback_count"], a["feedback_unread"]) for a in views}
    assert len(seen) == 1, seen
    return seen.pop()


def test_a_note_is_new_to_the_student_until_they_open_it_and_again_once_corrected(lab):
    sid = _finished_attempt(lab, "alice")
    with lab.client("tutor") as c:
        first = c.post(f"/api/sessions/{sid}/feedback", json={"text": "Good margins."}).json()
        c.post(f"/api/sessions/{sid}/feedback", json={"text": NOTE})
        assert first["read_at"] is None
        # the tutor's own look is not the student's
        r = c.post(f"/api/sessions/{sid}/feedback/read")
        assert r.status_code == 403
        assert r.json()["detail"] == "only the attempt's student marks its feedback read"
        assert _unread(c, sid) == (2, 2)
    with lab.client("bob") as c:  # a classmate sees nothing of it
        assert c.post(f"/api/sessions/{sid}/feedback/read").status_code == 403
    with lab.client("alice") as c:
        assert _unread(c, sid) == (2, 2)
        progress = c.get(f"/api/reports/students/{lab.ids['alice']}").json()
        assert {a["session_id"]: a["feedback_unread"] for a in progress["attempts"]}[sid] == 2
        r = c.post(f"/api/sessions/{sid}/feedback/read")
        assert r.status_code == 200, r.text
        read = r.json()
        assert [n["text"] for n in read] == ["Good margins.", NOTE]
        assert all(n["read_at"] >= n["created_at"] for n in read)
        assert _unread(c, sid) == (2, 0)
        # reading again keeps the time they first read it
        assert c.post(f"/api/sessions/{sid}/feedback/read").json() == read
    with lab.client("tutor") as c:
        # the tutor sees when it was read; a correction is new to the student again
        assert [n["read_at"] for n in c.get(f"/api/sessions/{sid}/feedback").json()] == [
            n["read_at"] for n in read]
        fixed = c.patch(f"/api/sessions/{sid}/feedback/{first['id']}",
                        json={"text": "Good margins, well adapted."}).json()
        assert fixed["read_at"] is None
        c.post(f"/api/sessions/{sid}/feedback", json={"text": "See me about the cure."})
    with lab.client("alice") as c:
        assert _unread(c, sid) == (3, 2)
        notes = c.get(f"/api/sessions/{sid}/feedback").json()
        assert [n["read_at"] is None for n in notes] == [True, False, True]
    with lab.client() as anonymous:
        assert anonymous.post(f"/api/sessions/{sid}/feedback/read").status_code == 401
    with lab.client("alice") as c:
        assert c.post("/api/sessions/no-such-session/feedback/read").status_code == 404


def _next_text(ws) -> str:
    """The next text message of a frames socket (its binary STATIC and FRAMEs skipped)."""
    end = time.monotonic() + 10.0
    while time.monotonic() < end:
        message = ws.recv(timeout=10)
        if isinstance(message, str):
            return message
    raise AssertionError("no text message on the frames socket within 10 s")


def _texts_within(ws, seconds: float) -> list[str]:
    """The text messages a frames socket brings in the next `seconds` (its frames go on)."""
    end = time.monotonic() + seconds
    texts = []
    while (left := end - time.monotonic()) > 0:
        try:
            message = ws.recv(timeout=left)
        except TimeoutError:
            break
        if isinstance(message, str):
            texts.append(message)
    return texts


def test_the_live_views_are_told_at_once_when_the_notes_change(lab):
    """Each frame socket of a live attempt gets a NotesChanged text whenever its notes
    change: a tutor's note, its student's reading (only when something was new), a
    correction, a deletion. A view asks for the notes then, not at its next poll."""
    with lab.client("bob") as c:
        r = c.post("/api/sessions", json={"exercise": "box_practice"})
        assert r.status_code == 201, r.text
        sid = r.json()["session_id"]
    url = lab.base_url.replace("http://", "ws://") + f"/api/sessions/{sid}/frames?token="
    try:
        with connect(url + lab.tokens["bob"], open_timeout=10) as student, \
                connect(url + lab.tokens["tutor"], open_timeout=10) as tutor:
            for ws in (student, tutor):
                assert isinstance(ws.recv(timeout=10), bytes)  # STATIC: the socket is set up
            with lab.client("tutor") as c:
                note = c.post(f"/api/sessions/{sid}/feedback", json={"text": NOTE}).json()
            for ws in (student, tutor):
                assert NotesChanged.model_validate_json(_next_text(ws)).notes == 1
            with lab.client("bob") as c:
                assert c.post(f"/api/sessions/{sid}/feedback/read").status_code == 200
                assert c.post(f"/api/sessions/{sid}/feedback/read").status_code == 200  # none new
            assert NotesChanged.model_validate_json(_next_text(tutor)).notes == 2
            with lab.client("tutor") as c:
                c.patch(f"/api/sessions/{sid}/feedback/{note['id']}", json={"text": "Better."})
                assert c.delete(f"/api/sessions/{sid}/feedback/{note['id']}").status_code == 204
            # the second reading changed nothing and told nothing: from 2 to 4 (changes
            # that come close together may fold into one message: the count says how many)
            told = [NotesChanged.model_validate_json(m).notes for m in _texts_within(tutor, 1.5)]
            assert told and told[-1] == 4 and told == sorted(set(told)), told
    finally:
        with lab.client("bob") as c:
            assert c.post(f"/api/sessions/{sid}/end").status_code == 200
