"""The tutor dashboard's Students card, in real Chromium against the real hub: the tutor
adds a student to their cohort, gives them a new password, deactivates them (their login
is refused, the start-attempt list drops them) and reactivates them; each step checked
against the hub over HTTP, not only in the page."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import httpx
import pytest

from .conftest import PASSWORD
from .test_browser import login, new_page

pytestmark = pytest.mark.browser

NEW = "qa-roster-new"
NEW_PASSWORD = "roster-new-pass-9"


def _login_status(lab, username: str, password: str) -> int:
    return httpx.post(f"{lab.base_url}/api/auth/token", timeout=30,
                      data={"username": username, "password": password}).status_code


@contextmanager
def dashboard(lab, browser, username: str) -> Iterator:
    """The dashboard logged in as `username`; no script error on it by the end."""
    page = new_page(browser, errors := [])
    try:
        login(page, lab.base_url, username)
        page.wait_for_url("**/tutor.html*")
        yield page
        assert not errors, errors
    finally:
        page.close()


def _start_options(page) -> list[str]:
    return page.eval_on_selector_all("#start-student option", "os => os.map(o => o.textContent)")


def test_a_tutor_manages_a_cohorts_students(lab, browser, shots):
    with dashboard(lab, browser, "tutor") as page:
        page.wait_for_selector("#students tr[data-user='student']", timeout=30_000)
        assert "Ada Student" in page.text_content("#students tr[data-user='student']")
        assert page.get_attribute("#students tr[data-user='student'] a", "href") == \
            f"/report.html?student={lab.ids['student']}"

        page.fill("#new-username", NEW)
        page.fill("#new-fullname", "QA Roster")
        page.fill("#new-password", PASSWORD)
        page.click("#add-student-form button[type=submit]")
        row = f"#students tr[data-user='{NEW}']"
        page.wait_for_selector(row, timeout=15_000)
        assert "added QA Roster" in page.text_content("#roster-status")
        assert _login_status(lab, NEW, PASSWORD) == 200
        page.wait_for_function(
            "() => [...document.querySelectorAll('#start-student option')]"
            ".some(o => o.textContent === 'QA Roster')", timeout=10_000)

        page.fill("#new-username", "student")  # taken: the hub's reason is shown
        page.fill("#new-password", PASSWORD)
        page.click("#add-student-form button[type=submit]")
        page.wait_for_function(
            "() => document.querySelector('#roster-status').textContent.includes('taken')",
            timeout=10_000)

        page.click(f"{row} button.reset")
        page.fill("#reset-password", NEW_PASSWORD)
        page.click("#password-form button[type=submit]")
        page.wait_for_function(
            "() => document.querySelector('#roster-status').textContent"
            ".startsWith('new password set for QA Roster')", timeout=10_000)
        assert page.is_hidden("#password-form")
        assert _login_status(lab, NEW, PASSWORD) == 401
        assert _login_status(lab, NEW, NEW_PASSWORD) == 200

        page.once("dialog", lambda d: d.accept())
        page.click(f"{row} button.deactivate")
        page.wait_for_selector(f"{row}.inactive", timeout=10_000)
        assert "deactivated" in page.text_content(row)
        assert _login_status(lab, NEW, NEW_PASSWORD) == 403
        page.wait_for_function(
            "() => ![...document.querySelectorAll('#start-student option')]"
            ".some(o => o.textContent === 'QA Roster')", timeout=10_000)
        shots(page, "tutor-roster")
        other = new_page(browser, other_errors := [])  # the student at a lab PC is told why
        other.goto(f"{lab.base_url}/index.html")
        other.fill("#username", NEW)
        other.fill("#password", NEW_PASSWORD)
        other.click("#login-button")
        other.wait_for_function(
            "() => document.querySelector('#login-error').textContent.includes('deactivated')",
            timeout=10_000)
        other.close()
        assert not other_errors, other_errors

        page.click(f"{row} button.reactivate")
        page.wait_for_selector(f"{row}:not(.inactive)", timeout=10_000)
        assert _login_status(lab, NEW, NEW_PASSWORD) == 200
        assert "QA Roster" in _start_options(page)

        # out of the cohort (left the course): the account stays, the tutor's lists lose it
        page.once("dialog", lambda d: d.accept())
        page.click(f"{row} button.remove")
        page.wait_for_selector(row, state="detached", timeout=10_000)
        assert "QA Roster removed from" in page.text_content("#roster-status")
        page.wait_for_function(
            "() => ![...document.querySelectorAll('#start-student option')]"
            ".some(o => o.textContent === 'QA Roster')", timeout=10_000)
        with lab.client("tutor") as c:
            cohort = c.get(f"/api/cohorts/{lab.ids['cohort']}").json()
        assert NEW not in [m["username"] for m in cohort["members"]]
        assert _login_status(lab, NEW, NEW_PASSWORD) == 200


def test_a_new_tutor_makes_a_cohort_and_fills_it(lab, browser):
    """A tutor without a cohort yet (start of term) is told so, makes one, and the new
    cohort is picked here and offered for assignments; with a second one, a student moves
    from one to the other."""
    with lab.client("admin") as c:
        r = c.post("/api/users", json={"username": "qa-roster-tutor", "password": PASSWORD,
                                       "role": "tutor"})
        assert r.status_code == 201, r.text
    with dashboard(lab, browser, "qa-roster-tutor") as page:
        page.wait_for_selector("#no-students:not([hidden])", timeout=30_000)
        assert "make one below" in page.text_content("#no-students")
        assert page.is_hidden("#add-student-form")
        page.fill("#new-cohort", "qa-roster-year-1")
        page.click("#new-cohort-form button[type=submit]")
        page.wait_for_selector("#add-student-form:not([hidden])", timeout=10_000)
        assert page.eval_on_selector("#roster-cohort",
                                     "s => s.selectedOptions[0].textContent") == "qa-roster-year-1"
        assert "qa-roster-year-1" in page.eval_on_selector_all(
            "#assign-cohort option", "os => os.map(o => o.textContent)")
        assert page.is_hidden("#new-role-label")  # a tutor adds students only
        page.fill("#new-username", "qa-roster-first")
        page.fill("#new-password", PASSWORD)
        page.click("#add-student-form button[type=submit]")
        page.wait_for_selector("#students tr[data-user='qa-roster-first']", timeout=10_000)
        with lab.client("qa-roster-tutor") as c:
            cohort = next(x for x in c.get("/api/cohorts").json()
                          if x["name"] == "qa-roster-year-1")
            members = c.get(f"/api/cohorts/{cohort['id']}").json()["members"]
        assert {m["username"]: m["role"] for m in members} == {
            "qa-roster-tutor": "tutor", "qa-roster-first": "student"}
        assert page.query_selector("#students select.move") is None  # nowhere to move to

        # a second cohort, and the student moved into it from the first
        page.fill("#new-cohort", "qa-roster-year-2")
        page.click("#new-cohort-form button[type=submit]")
        page.wait_for_function(
            "() => document.querySelector('#roster-status').textContent"
            ".includes('qa-roster-year-2 made')", timeout=10_000)
        page.select_option("#roster-cohort", label="qa-roster-year-1")
        row = "#students tr[data-user='qa-roster-first']"
        page.wait_for_selector(f"{row} select.move", timeout=10_000)
        page.select_option(f"{row} select.move", label="qa-roster-year-2")
        page.wait_for_selector(row, state="detached", timeout=10_000)
        assert "moved to qa-roster-year-2" in page.text_content("#roster-status")
        with lab.client("qa-roster-tutor") as c:
            ids = {x["name"]: x["id"] for x in c.get("/api/cohorts").json()}
            in_cohort = {name: [m["username"] for m in c.get(f"/api/cohorts/{cid}").json()[
                "members"]] for name, cid in ids.items()}
        assert "qa-roster-first" in in_cohort["qa-roster-year-2"]
        assert "qa-roster-first" not in in_cohort["qa-roster-year-1"]

        # a typo mended: the cohort renamed here and in the assignment picker
        page.select_option("#roster-cohort", label="qa-roster-year-2")
        page.wait_for_selector(row, timeout=10_000)
        page.once("dialog", lambda d: d.accept("qa-roster-year-2b"))
        page.click("#rename-cohort")
        page.wait_for_function(
            "() => document.querySelector('#roster-status').textContent"
            ".includes('is now qa-roster-year-2b')", timeout=10_000)
        assert "qa-roster-year-2b" in page.eval_on_selector_all(
            "#assign-cohort option", "os => os.map(o => o.textContent)")
        # a cohort with a student stays, and the page says why
        page.once("dialog", lambda d: d.accept())
        page.click("#delete-cohort")
        page.wait_for_function(
            "() => document.querySelector('#roster-status').textContent"
            ".includes('still has 1 student')", timeout=10_000)
        # the emptied one goes, from every picker
        page.select_option("#roster-cohort", label="qa-roster-year-1")
        page.wait_for_selector("#no-students:not([hidden])", timeout=10_000)
        page.once("dialog", lambda d: d.accept())
        page.click("#delete-cohort")
        page.wait_for_function(
            "() => document.querySelector('#roster-status').textContent"
            ".includes('qa-roster-year-1 deleted')", timeout=10_000)
        for picker in ("#roster-cohort", "#assign-cohort"):
            assert "qa-roster-year-1" not in page.eval_on_selector_all(
                f"{picker} option", "os => os.map(o => o.textContent)")
        with lab.client("qa-roster-tutor") as c:
            assert sorted(x["name"] for x in c.get("/api/cohorts").json()) == [
                "qa-roster-year-2b"]


def test_an_admin_sees_and_adds_a_cohorts_tutors(lab, browser):
    with dashboard(lab, browser, "admin") as page:
        page.select_option("#roster-cohort", label="year-2")
        page.wait_for_selector("#students tr[data-user='tutor']", timeout=30_000)
        assert "tutor · active" in page.text_content("#students tr[data-user='tutor']")
        page.fill("#new-username", "qa-roster-cotutor")
        page.fill("#new-password", PASSWORD)
        page.select_option("#new-role", "tutor")
        page.click("#add-student-form button[type=submit]")
        page.wait_for_selector("#students tr[data-user='qa-roster-cotutor']", timeout=10_000)
        with lab.client("qa-roster-cotutor") as c:  # logs in, and teaches year-2
            assert "year-2" in [x["name"] for x in c.get("/api/cohorts").json()]


def test_an_admin_sees_every_account(lab, browser):
    """Under "every account" an admin sees accounts in no cohort too (a tutor just made),
    adds one there without a cohort, and has no buttons against their own row."""
    with lab.client("admin") as c:
        r = c.post("/api/users", json={"username": "qa-roster-loner", "password": PASSWORD,
                                       "role": "tutor"})
        assert r.status_code == 201, r.text
    with dashboard(lab, browser, "admin") as page:
        page.select_option("#roster-cohort", label="every account")
        loner = "#students tr[data-user='qa-roster-loner']"
        page.wait_for_selector(loner, timeout=30_000)
        assert "tutor · active" in page.text_content(loner)
        assert page.query_selector(f"{loner} button.deactivate") is not None
        assert page.query_selector(f"{loner} select.move") is None
        own = "#students tr[data-user='admin']"
        assert "admin · active" in page.text_content(own)
        assert page.query_selector(f"{own} button") is None
        page.fill("#new-username", "qa-roster-free")
        page.fill("#new-password", PASSWORD)
        page.click("#add-student-form button[type=submit]")
        page.wait_for_selector("#students tr[data-user='qa-roster-free']", timeout=10_000)
        with lab.client("qa-roster-free") as c:  # a student of no cohort yet
            assert c.get("/api/cohorts").json() == []
