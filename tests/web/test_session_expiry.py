"""An expired login in an open page, in real Chromium against the real hub: the page says
the login expired and goes to the login page, which brings the user back afterwards.
Three ways it runs out: the tab's own clock (the stored expiry passed, so no token is
sent and the hub answers 401), the hub's clock (the token is sent but refused), and a
page left open with nothing clicked."""

from __future__ import annotations

import re
import time

import pytest

from .conftest import PASSWORD
from .live_pages import end_attempt, expired_token, make_user, plant_auth
from .test_browser import login, new_page, start_exercise

pytestmark = pytest.mark.browser

STUDENT = "qa-expiry-student"


@pytest.fixture(scope="module")
def student_page(lab, browser):
    """The QA steps: log in as a student and start an exercise."""
    make_user(lab, STUDENT)
    page = new_page(browser, errors := [])
    start_exercise(page, lab.base_url, STUDENT)
    page.wait_for_function("window.__fillsim && window.__fillsim.frames > 2", timeout=120_000)
    page.errors = errors
    sid = page.evaluate("window.__fillsim.sessionId")
    yield page
    page.close()
    end_attempt(lab, sid)


def _on_login_page_saying_expired(page, back_to: str) -> None:
    page.wait_for_url("**/index.html?next=*", timeout=30_000)
    assert re.search(r"#login-expired$", page.url), page.url
    notice = page.locator("#login-expired")
    assert notice.is_visible()
    assert "login expired" in notice.text_content()
    # and logging in again goes back where the user was
    page.fill("#username", back_to[0])
    page.fill("#password", PASSWORD)
    page.click("#login-button")
    page.wait_for_url(f"**{back_to[1]}", timeout=30_000)


def test_dispense_after_the_tabs_login_ran_out(lab, student_page):
    page = student_page
    sid = page.evaluate("window.__fillsim.sessionId")
    plant_auth(page, token=expired_token(lab, STUDENT, "student"),
               expiresAt=int(time.time() * 1000) - 1000)
    page.click("#act-dispense")
    _on_login_page_saying_expired(page, (STUDENT, f"/student.html?session={sid}"))
    page.wait_for_function("window.__fillsim && window.__fillsim.frames > 2", timeout=60_000)
    assert page.evaluate("window.__fillsim.sessionId") == sid


def test_tutor_dashboard_when_the_hub_refuses_the_token(lab, browser):
    # The tab believes its login holds for an hour more; the hub's clock says it ran out.
    page = new_page(browser, [])
    login(page, lab.base_url, "tutor")
    page.wait_for_url("**/tutor.html*")
    page.wait_for_selector("#live-count:not(:empty)", timeout=30_000)
    plant_auth(page, token=expired_token(lab, "tutor", "tutor"),
               expiresAt=int(time.time() * 1000) + 3_600_000)
    _on_login_page_saying_expired(page, ("tutor", "/tutor.html"))  # the next poll
    page.close()


def test_open_page_goes_to_login_when_its_time_is_up(lab, student_page):
    # Nothing clicked: the page notices by itself when the login's lifetime is over.
    page = student_page
    sid = page.evaluate("window.__fillsim.sessionId")
    plant_auth(page, expiresAt=int(time.time() * 1000) + 8000)
    page.reload()
    page.wait_for_function("window.__fillsim !== undefined", timeout=8000)  # it had opened
    _on_login_page_saying_expired(page, (STUDENT, f"/student.html?session={sid}"))
    assert not page.errors, page.errors
