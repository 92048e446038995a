"""A student's picker lists what their tutor assigned, in real Chromium against the real
hub: the tutor assigns an exercise due yesterday to the cohort, the student sees it as
overdue with that exercise preselected, starts it, and once the attempt has ended the
picker says it is done; the tutor then withdraws it on the dashboard."""

from __future__ import annotations

import time

import pytest

from .live_pages import end_attempt, make_user
from .test_browser import login, new_page

pytestmark = pytest.mark.browser

STUDENT = "qa-assigned-student"


def test_the_picker_lists_the_cohorts_assignments(lab, browser, shots):
    make_user(lab, STUDENT)
    with lab.client("tutor") as c:
        exercises = [e for e in c.get("/api/exercises").json() if e["available"]]
        target = exercises[-1]  # not the picker's first, so the preselection shows
        yesterday = (int(time.time()) // 86400 - 2) * 86400  # a UTC midnight, two days ago
        r = c.post("/api/assignments", json={"exercise": target["name"],
                                             "cohort_id": lab.ids["cohort"],
                                             "due_at": yesterday})
        assert r.status_code == 201, r.text
        assignment = r.json()["id"]
    page = new_page(browser, errors := [])
    sid = None
    try:
        login(page, lab.base_url, STUDENT)
        page.wait_for_url("**/student.html*")
        item = f"#assigned-list li[data-exercise='{target['name']}']"
        page.wait_for_selector(item, timeout=30_000)
        line = page.text_content(item)
        assert target["title"] in line and "overdue" in line, line
        shots(page, "student-assigned")
        # the most pressing to-do is preselected: the first row that is not done
        first_todo = page.get_attribute("#assigned-list li:not(.done)", "data-exercise")
        assert page.input_value("#exercise") == first_todo
        page.click(item)
        assert page.input_value("#exercise") == target["name"]
        page.click("#start-form button[type=submit]")
        page.wait_for_function("() => new URLSearchParams(location.search).get('session')",
                               timeout=60_000)
        sid = page.evaluate("new URLSearchParams(location.search).get('session')")
        end_attempt(lab, sid)
        page.goto(f"{lab.base_url}/student.html")
        page.wait_for_selector(f"{item}.done", timeout=30_000)
        assert "done" in page.text_content(item)
        # the tutor withdraws it on the dashboard: gone from the hub and the table
        tutor = new_page(browser, errors)
        login(tutor, lab.base_url, "tutor")
        tutor.wait_for_url("**/tutor.html*")
        row = f"#assignments tr[data-assignment='{assignment}']"
        tutor.click(f"{row} button.withdraw")
        tutor.wait_for_selector(row, state="detached", timeout=10_000)
        with lab.client("tutor") as c:
            assert assignment not in [a["id"] for a in c.get("/api/assignments").json()]
        tutor.close()
        assert not errors, errors
    finally:
        page.close()
        with lab.client("tutor") as c:
            c.delete(f"/api/assignments/{assignment}")
