"""A tutor's pause is theirs to lift: the student sees who paused it and cannot resume,
reset or re-pause out of it; the worker's own idle pause stays the student's to lift.
Real hub over HTTP, a fake worker over zenoh, a real SQLite file."""

from __future__ import annotations

import time

import pytest

from .conftest import own_lab

TUTORS_PAUSE = "paused by tutor 'tutor'"


@pytest.fixture(scope="module")
def lab_and_worker(tmp_path_factory):
    with own_lab(tmp_path_factory.mktemp("pauses"), "pauselab", "w-pause") as both:
        yield both


@pytest.fixture
def attempt(lab_and_worker):
    """A live attempt of alice's (a student of 'tutor'), ended afterwards."""
    lab, _ = lab_and_worker
    with lab.client("alice") as c:
        r = c.post("/api/sessions", json={"exercise": "box_practice"})
        assert r.status_code == 201, r.text
        sid = r.json()["session_id"]
    yield sid
    with lab.client("admin") as c:
        c.post(f"/api/sessions/{sid}/end")


def _live(c, sid: str, **expect) -> dict:
    """The session's live state once its latest frame and the hub agree with expect."""
    deadline = time.monotonic() + 10.0
    while True:
        live = c.get(f"/api/sessions/{sid}").json()["live"] or {}
        if all(live.get(k) == v for k, v in expect.items()):
            return live
        assert time.monotonic() < deadline, (expect, live)
        time.sleep(0.05)


def test_the_student_cannot_lift_a_tutors_pause(lab_and_worker, attempt):
    lab, _ = lab_and_worker
    with lab.client("tutor") as c:
        assert c.post(f"/api/sessions/{attempt}/pause").status_code == 200
    with lab.client("alice") as c:
        _live(c, attempt, paused=True, pause_reason=TUTORS_PAUSE)  # what the HUD shows
        for action in ("resume", "reset", "pause"):
            r = c.post(f"/api/sessions/{attempt}/{action}")
            assert r.status_code == 403, (action, r.text)
            assert r.json()["detail"] == (f"this attempt was {TUTORS_PAUSE}: only a tutor or "
                                          "an admin can resume it")
        _live(c, attempt, paused=True, pause_reason=TUTORS_PAUSE)
    with lab.client("tutor") as c:
        assert c.post(f"/api/sessions/{attempt}/resume").status_code == 200
    with lab.client("alice") as c:
        assert _live(c, attempt, paused=False)["pause_reason"] is None
        # running again: the student's own pause and resume are theirs
        assert c.post(f"/api/sessions/{attempt}/pause").status_code == 200
        _live(c, attempt, paused=True, pause_reason="paused by its student")
        assert c.post(f"/api/sessions/{attempt}/resume").status_code == 200
        _live(c, attempt, paused=False)
    # the attempt's record keeps who paused and resumed it (the report marks them)
    expected = [("paused", TUTORS_PAUSE), ("resumed", "resumed by tutor 'tutor'"),
                ("paused", "paused by its student"), ("resumed", "resumed by its student")]
    deadline = time.monotonic() + 10.0
    with lab.client("tutor") as c:
        while True:
            events = c.get(f"/api/sessions/{attempt}/series").json()["events"]
            reasons = [(e["kind"], e["data"].get("reason")) for e in events
                       if e["kind"] in ("paused", "resumed")]
            if len(reasons) >= len(expected) or time.monotonic() > deadline:
                break
            time.sleep(0.1)
    assert reasons == expected


def test_an_admin_lifts_a_tutors_pause_and_a_tutor_takes_over_the_students(lab_and_worker,
                                                                           attempt):
    lab, _ = lab_and_worker
    with lab.client("alice") as c:
        assert c.post(f"/api/sessions/{attempt}/pause").status_code == 200
    with lab.client("tutor") as c:  # a tutor's pause over the student's holds it for them
        assert c.post(f"/api/sessions/{attempt}/pause").status_code == 200
        _live(c, attempt, paused=True, pause_reason=TUTORS_PAUSE)
    with lab.client("alice") as c:
        assert c.post(f"/api/sessions/{attempt}/resume").status_code == 403
    with lab.client("admin") as c:
        assert c.post(f"/api/sessions/{attempt}/resume").status_code == 200
        _live(c, attempt, paused=False)


def test_the_workers_idle_pause_is_the_students_and_never_replaces_a_tutors(lab_and_worker,
                                                                             attempt):
    lab, worker = lab_and_worker
    with lab.client("alice") as c:
        worker.pause_by_itself(attempt)
        live = _live(c, attempt, paused=True,
                     pause_reason="paused without tool input (moving the tool goes on)")
        worker.resume_by_pose(attempt)
        assert _live(c, attempt, paused=False)["pause_reason"] is None
        worker.pause_by_itself(attempt)
        _live(c, attempt, paused=True, pause_reason=live["pause_reason"])
        assert c.post(f"/api/sessions/{attempt}/resume").status_code == 200  # theirs to lift
        _live(c, attempt, paused=False)
    with lab.client("tutor") as c:
        assert c.post(f"/api/sessions/{attempt}/pause").status_code == 200
        worker.pause_by_itself(attempt)  # a late idle pause of the worker's own
        time.sleep(0.3)
        _live(c, attempt, paused=True, pause_reason=TUTORS_PAUSE)
    with lab.client("alice") as c:
        assert c.post(f"/api/sessions/{attempt}/resume").status_code == 403


def test_resetting_out_of_the_students_own_pause_runs_again_in_the_record(lab_and_worker,
                                                                           attempt):
    lab, _ = lab_and_worker
    with lab.client("alice") as c:
        assert c.post(f"/api/sessions/{attempt}/pause").status_code == 200
        _recorded_status(c, attempt, "paused")
        assert c.post(f"/api/sessions/{attempt}/reset").status_code == 200
        _recorded_status(c, attempt, "running")
        assert _live(c, attempt, paused=False)["pause_reason"] is None


def _recorded_status(c, sid: str, status: str) -> None:
    deadline = time.monotonic() + 10.0
    while (now := c.get(f"/api/sessions/{sid}").json()["attempt"]["status"]) != status:
        assert time.monotonic() < deadline, (status, now)
        time.sleep(0.05)
