"""The tutor dashboard's connection health and its tables, in real Chromium against the
real hub and worker: the poses/s figure is the client's rate in wall-clock time (the
simulated clock of a worker slower than real time inflated it), and an empty
"Finished attempts" table says so."""

from __future__ import annotations

import re
import threading
import time

import pytest

from .live_pages import end_attempt, make_user, start_attempt
from .test_browser import login, new_page

pytestmark = pytest.mark.browser

STUDENT = "qa-health-student"
POSE_HZ = 20.0  # what the stand-in client sends


def _poses_received(lab, sid: str) -> tuple[float, int, float]:
    """(wall time, the worker's poses_received, its sim_time) of a session."""
    with lab.client("tutor") as c:
        stats = c.get(f"/api/sessions/{sid}").json()["stats"]
    return time.monotonic(), stats["poses_received"], stats["sim_time"]


def test_poses_per_second_is_per_wall_second(lab, browser):
    make_user(lab, STUDENT)
    sid = start_attempt(lab, STUDENT)
    stop = threading.Event()

    def client() -> None:  # a stand-in for the student's device, at a steady wall rate
        with lab.client(STUDENT) as c:
            tool = c.get(f"/api/sessions/{sid}").json()["live"]["tool_position"]
            due = time.monotonic()
            while not stop.is_set():
                c.post(f"/api/sessions/{sid}/pose", json={"position": tool})
                # steady: a stall (a busy CI box) is not caught up in a burst, which the
                # page's short window would read as a faster client than the test's 6 s
                due = max(due + 1 / POSE_HZ, time.monotonic())
                time.sleep(max(0.0, due - time.monotonic()))

    sender = threading.Thread(target=client, daemon=True)
    sender.start()
    page = new_page(browser, errors := [])
    try:
        login(page, lab.base_url, "tutor")
        page.wait_for_url("**/tutor.html*")
        health = f".session-card[data-session='{sid}'] .health"
        page.wait_for_selector(health, timeout=30_000)
        # Pause the attempt: its simulated clock stops, the poses go on (as on a worker far
        # slower than real time), and a figure over simulated time runs away.
        with lab.client("tutor") as c:
            assert c.post(f"/api/sessions/{sid}/pause").status_code == 200
        time.sleep(4)
        t0, n0, sim0 = _poses_received(lab, sid)
        page.wait_for_timeout(6000)  # three polls
        shown = page.text_content(health)
        t1, n1, sim1 = _poses_received(lab, sid)
        assert shown.startswith("paused by tutor 'tutor' · "), shown  # who paused it
        wall_rate = (n1 - n0) / (t1 - t0)
        m = re.search(r"(\d+) poses/s", shown)
        assert m, shown
        assert wall_rate > 5, (wall_rate, "the stand-in client did not get its poses through")
        assert 0.6 * wall_rate <= int(m.group(1)) <= 1.5 * wall_rate, (shown, wall_rate,
                                                                      sim0, sim1)
        assert not errors, errors
    finally:
        stop.set()
        sender.join(10)
        page.close()
        end_attempt(lab, sid)


def test_empty_finished_table_says_so(lab, browser):
    make_user(lab, "qa-new-tutor", role="tutor")  # no cohort, so no attempts to see
    page = new_page(browser, [])
    login(page, lab.base_url, "qa-new-tutor")
    page.wait_for_url("**/tutor.html*")
    page.wait_for_selector("#no-finished:not([hidden])", timeout=30_000)
    assert "No finished attempts" in page.text_content("#no-finished")
    assert page.locator("#finished tbody tr").count() == 0
    page.close()


def test_finished_table_with_rows_hides_the_empty_text(lab, browser):
    make_user(lab, STUDENT)
    end_attempt(lab, start_attempt(lab, STUDENT))  # at least one finished attempt
    page = new_page(browser, [])
    login(page, lab.base_url, "tutor")
    page.wait_for_url("**/tutor.html*")
    page.wait_for_selector("#finished tbody tr", timeout=30_000)
    assert page.is_hidden("#no-finished")
    page.close()
