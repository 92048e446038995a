"""What the student view says about a session it cannot show or that has ended, and its
start card's layout, in real Chromium against the real hub and worker: a stream refused
for good (4403) is not announced as reconnecting and the actions stop; a tutor watching
an attempt ends it from the view and is pointed at that student's report; the Start
button stays inside its card whatever the exercises' titles."""

from __future__ import annotations

import pytest

from .live_pages import end_attempt, make_user, start_attempt
from .test_browser import login, new_page

pytestmark = pytest.mark.browser

OWNER, OTHER = "qa-owner", "qa-other"


@pytest.fixture(scope="module")
def owners_session(lab):
    make_user(lab, OWNER)
    sid = start_attempt(lab, OWNER)
    yield sid
    end_attempt(lab, sid)


def test_someone_elses_session_is_refused_for_good(lab, browser, owners_session):
    make_user(lab, OTHER)
    page = new_page(browser, errors := [])
    login(page, lab.base_url, OTHER)
    page.wait_for_url("**/student.html*")
    page.goto(f"{lab.base_url}/student.html?session={owners_session}")
    page.wait_for_selector(".warning-refused", timeout=30_000)
    assert page.text_content("[data-hud=connection]").startswith("refused")
    warnings = page.text_content("[data-hud=warnings]")
    assert "You can't view this session" in page.text_content(".warning-refused")
    assert "reconnecting" not in warnings, warnings
    for button in ("#act-dispense", "#act-cure", "#act-reset", "#act-end"):
        assert page.is_disabled(button), f"{button} still enabled"
    page.keyboard.press("d")  # the keyboard shortcut does nothing either
    page.wait_for_timeout(500)
    assert page.text_content("#action-status") == ""
    assert "index.html" not in page.url  # the login holds: no trip to the login page
    assert not errors, errors
    page.close()


def test_tutor_watching_an_attempt_that_ends_gets_the_students_report(
        lab, browser, owners_session):
    page = new_page(browser, errors := [])
    login(page, lab.base_url, "tutor")
    page.wait_for_url("**/tutor.html*")
    page.goto(f"{lab.base_url}/student.html?session={owners_session}")
    page.wait_for_function("window.__fillsim && window.__fillsim.frames > 2", timeout=120_000)
    asked = []
    page.once("dialog", lambda d: (asked.append(d.message), d.accept()))
    page.click("#act-end")  # the tutor ends it from the watch view
    ended = page.wait_for_selector(".warning-ended", timeout=60_000)
    assert OWNER in asked[0] and "scored" in asked[0], asked
    text = ended.text_content()
    assert "your" not in text.lower(), text
    assert OWNER in text, text
    href = ended.query_selector("a").get_attribute("href")
    assert href == f"/report.html?student={lab.ids[OWNER]}&session={owners_session}", href
    assert page.is_disabled("#act-end") and page.is_disabled("#act-pause")  # all over
    # and why, once the hub recorded it: the tutor ended it
    page.wait_for_function(
        "() => document.querySelector('.warning-ended').textContent"
        ".includes(\"has ended (ended by tutor 'tutor')\")", timeout=30_000)
    assert not errors, errors
    page.close()


@pytest.mark.parametrize("width,height", [(1280, 720), (420, 800)])
def test_start_button_stays_inside_its_card(lab, browser, width, height):
    make_user(lab, "qa-picker")  # no live attempt: the page offers the exercises
    page = browser.new_page(viewport={"width": width, "height": height})
    login(page, lab.base_url, "qa-picker")
    page.wait_for_selector("#picker:not([hidden])", timeout=30_000)
    titles = page.eval_on_selector_all("#exercise option", "os => os.map(o => o.textContent)")
    assert max(map(len, titles)) > 60, titles  # the long title that pushed it out
    card = page.locator("#picker").bounding_box()
    for sel in ("#start-form button", "#exercise"):
        box = page.locator(sel).bounding_box()
        assert card["x"] <= box["x"] and box["x"] + box["width"] <= card["x"] + card["width"], (
            sel, box, card)
    assert page.locator("#start-form button").bounding_box()["width"] > 40  # not squeezed
    page.close()
