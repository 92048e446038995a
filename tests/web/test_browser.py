"""The web app in real headless Chromium against the real hub and a real worker: log in as
student and tutor, the live view draws particles (canvas pixels), frames keep arriving, a
mouse drag moves the tool and the force gauge follows, the tutor sees and opens the
session, and the finished attempt shows in the progress report with its plots."""

from __future__ import annotations

import pytest

from .conftest import PASSWORD, ROOT, copy_to_docs

pytestmark = pytest.mark.browser

# Pixels of a canvas unlike the view's background (optionally paste colours only): the
# page-side counter shared with the Firefox driver.
COUNT_PIXELS = "\n".join(
    line for line in (ROOT / "web" / "tests" / "helpers" / "count_pixels.js").read_text()
    .splitlines() if not line.startswith("//"))  # the bare function, as Playwright wants it


# The live view keeps its drawing buffer (for COUNT_PIXELS) only when asked to.
CAPTURE = "window.__fillsimCapture = true;"


def new_page(browser, errors: list):
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    page.add_init_script(CAPTURE)
    page.on("pageerror", lambda e: errors.append(str(e)))
    return page


def login(page, base_url: str, username: str) -> None:
    page.goto(f"{base_url}/index.html")
    page.fill("#username", username)
    page.fill("#password", PASSWORD)
    page.click("#login-button")


def tutor_page(browser, lab, path: str):
    """A new page logged in as the tutor (landing on the dashboard), then at `path`."""
    page = new_page(browser, [])
    login(page, lab.base_url, "tutor")
    page.wait_for_url("**/tutor.html*")
    page.goto(f"{lab.base_url}{path}")
    return page


def start_exercise(page, base_url: str, username: str, exercise: str = "box_practice") -> None:
    """Log in as a student and start an attempt (or land on the live one)."""
    login(page, base_url, username)
    page.wait_for_url("**/student.html*")
    page.wait_for_selector("#picker:not([hidden]), #live:not([hidden])", timeout=30_000)
    if page.is_visible("#picker"):
        page.select_option("#exercise", exercise)
        page.click("#start-form button")


@pytest.fixture(scope="module")
def student_page(lab, browser):
    errors: list[str] = []
    page = new_page(browser, errors)
    start_exercise(page, lab.base_url, "student")
    page.wait_for_function("window.__fillsim && window.__fillsim.frames > 5", timeout=120_000)
    page.errors = errors
    yield page
    page.close()


def test_login_wrong_password_is_refused(lab, browser):
    page = new_page(browser, [])
    page.goto(f"{lab.base_url}/index.html")
    page.fill("#username", "student")
    page.fill("#password", "not-the-password")
    page.click("#login-button")
    page.wait_for_function("document.querySelector('#login-error').textContent.length > 0")
    assert "index.html" in page.url
    page.close()


def test_student_view_draws_particles(student_page, shots):
    page = student_page
    page.click("#act-dispense")
    page.wait_for_function("window.__fillsim.store.summary().present > 0", timeout=60_000)
    page.wait_for_timeout(1500)
    warm = page.evaluate(COUNT_PIXELS, ["#view canvas", True])
    assert warm > 200, f"only {warm} paste-coloured pixels in the live view"
    # hide everything but the filling: what is left on the canvas is particles
    page.evaluate("""() => { const f = window.__fillsim; f.live.setToothVisible(false);
        f.live.setWallVisible(false); f.live.tool.visible = false; f.view.requestRender(); }""")
    page.wait_for_timeout(500)
    only_filling = page.evaluate(COUNT_PIXELS, ["#view canvas", False])
    assert only_filling > 200, f"filling particles cover only {only_filling} pixels"
    shots(page, "student-filling-only")
    page.evaluate("""() => { const f = window.__fillsim; f.live.setToothVisible(true);
        f.live.setWallVisible(true); f.live.tool.visible = true; f.view.requestRender(); }""")
    page.wait_for_timeout(500)
    assert page.text_content("[data-hud=connection]").startswith("live")
    assert not page.errors, page.errors


def test_live_view_keeps_its_drawing_buffer_only_when_asked(lab, browser, student_page):
    # Users get a swap without a copy; the tests' pages ask to keep the buffer.
    attr = ("window.__fillsim.view.renderer.getContext().getContextAttributes()"
            ".preserveDrawingBuffer")
    assert student_page.evaluate(attr) is True
    ctx = browser.new_context(viewport={"width": 1280, "height": 800})
    page = ctx.new_page()  # no init script: as a student's browser
    start_exercise(page, lab.base_url, "student")  # lands on the live attempt
    page.wait_for_function("window.__fillsim && window.__fillsim.view", timeout=60_000)
    assert page.evaluate(attr) is False
    ctx.close()


def test_gauge_marks_the_band_the_worker_scores(lab, student_page):
    """The HUD's clinical band is the scene's: the material's condensation pressure on the
    session's own tool face, its red zone from the limit of the excessive-force events."""
    sid = student_page.evaluate("window.__fillsim.sessionId")
    with lab.client("tutor") as c:
        scene = c.get(f"/api/sessions/{sid}").json()["scene"]
    low, high = scene["force_range_n"]
    assert high == scene["excessive_force_n"]
    shown = student_page.evaluate("window.__fillsim.hud.gauge.range")
    assert shown == {"low": low, "high": high, "excessive": high}
    label = student_page.text_content(".gauge-label")
    assert label == f"clinical {float(f'{low:.2g}'):g}–{float(f'{high:.2g}'):g} N", label


def test_frames_keep_arriving(student_page):
    page = student_page
    first = page.evaluate("[window.__fillsim.frames, window.__fillsim.lastFrame.seq]")
    # a stream, not a rate: on a CPU worker of a busy 2-core box frames come a few a second
    try:
        page.wait_for_function(f"window.__fillsim.frames > {first[0] + 5}", timeout=10_000)
    finally:
        later = page.evaluate("[window.__fillsim.frames, window.__fillsim.lastFrame.seq]")
    assert later[0] > first[0] + 5, f"frames {first} -> {later}"
    assert later[1] > first[1]
    # the page acknowledges what it applied (the hub's flow control), and the hub took it
    acks, refused, received = page.evaluate(
        "[window.__fillsim.stream.acksSent, window.__fillsim.stream.refusedReceipts,"
        " window.__fillsim.stream.framesReceived]")
    assert acks >= received - 1 and acks > 5 and refused == 0, (acks, refused, received)


def test_stream_reconnects_after_a_drop(student_page):
    page = student_page
    statics = page.evaluate("window.__fillsim.statics")
    page.evaluate("window.__fillsim.stream.ws.close()")  # as when the server goes away
    page.wait_for_function(f"window.__fillsim.statics > {statics}", timeout=30_000)
    frames = page.evaluate("window.__fillsim.frames")
    page.wait_for_function(f"window.__fillsim.frames > {frames} + 5", timeout=30_000)
    assert page.text_content("[data-hud=connection]").startswith("live")


def test_mouse_drag_moves_tool_and_gauge_responds(student_page, shots):
    page = student_page
    before = page.evaluate("window.__fillsim.live.tool.position.toArray()")
    gauge_before = float(page.get_attribute(".gauge", "data-value"))
    x, y = page.evaluate("""() => { const f = window.__fillsim;
        const s = f.view.toScreen(f.live.tool.position); return [s.x, s.y]; }""")
    page.mouse.move(x, y)
    page.mouse.down()
    for i in range(1, 16):
        page.mouse.move(x + 3 * i, y + 2 * i)
        page.wait_for_timeout(40)
    page.mouse.up()
    # and down into the material with the keyboard
    for _ in range(12):
        page.keyboard.press("q")
        page.wait_for_timeout(60)
    page.wait_for_function(
        """(b) => { const p = window.__fillsim.live.tool.position;
            return Math.hypot(p.x - b[0], p.y - b[1], p.z - b[2]) > 1e-4; }""",
        arg=before,
        timeout=20_000,
    )
    page.wait_for_function(
        f"Math.abs(parseFloat(document.querySelector('.gauge').dataset.value) - {gauge_before})"
        " > 1e-4",
        timeout=20_000,
    )
    assert page.evaluate("window.__fillsim.sender.sent") > 0
    path = shots(page, "student-live-view")
    copy_to_docs(path)


def test_tutor_sees_and_opens_the_session(lab, browser, student_page, shots):
    sid = student_page.evaluate("window.__fillsim.sessionId")
    page = new_page(browser, [])
    login(page, lab.base_url, "tutor")
    page.wait_for_url("**/tutor.html*")
    card = f".session-card[data-session='{sid}']"
    page.wait_for_selector(card, timeout=30_000)
    assert "Ada Student" in page.text_content(card) or "student" in page.text_content(card)
    page.wait_for_function(
        f"window.__fillsim.cards.get('{sid}') && window.__fillsim.cards.get('{sid}').frame",
        timeout=30_000,
    )
    page.wait_for_timeout(1000)
    assert page.evaluate(COUNT_PIXELS, [f"{card} canvas", False]) > 500, "blank thumbnail"
    shots(page, "tutor-dashboard", full_page=True)
    page.click(card)
    page.wait_for_url(f"**/student.html?session={sid}")
    page.wait_for_function("window.__fillsim && window.__fillsim.frames > 5", timeout=60_000)
    for button in ("#act-dispense", "#act-cure", "#act-reset"):
        assert page.is_hidden(button), f"a watching tutor got the student's {button}"
    shots(page, "tutor-watching")

    # the tutor pauses the attempt (a word with the student) and resumes it
    page.click("#act-pause")
    page.wait_for_function("document.querySelector('#act-pause').textContent === 'Resume'",
                           timeout=30_000)
    with lab.client("tutor") as c:
        assert c.get(f"/api/sessions/{sid}").json()["attempt"]["status"] == "paused"
    # the student reads who paused it, and cannot resume it over the API either
    student_page.wait_for_function(
        "(document.querySelector('.warning-paused')?.textContent ?? '')"
        ".includes(\"paused by tutor 'tutor'\")", timeout=30_000)
    with lab.client("student") as c:
        assert c.post(f"/api/sessions/{sid}/resume").status_code == 403
    page.click("#act-pause")
    page.wait_for_function("document.querySelector('#act-pause').textContent === 'Pause'",
                           timeout=30_000)
    student_page.wait_for_selector(".warning-paused", state="detached", timeout=30_000)
    with lab.client("tutor") as c:
        assert c.get(f"/api/sessions/{sid}").json()["attempt"]["status"] == "running"
    assert page.is_visible("#act-end")
    page.close()


def test_a_watching_tutors_note_reaches_the_live_student(lab, browser, student_page):
    """A tutor watching a live attempt writes a note; the student's view shows it at once
    as written (text, not HTML), marked new; the tutor's view then says the student read
    it; it is the attempt's feedback, kept for its report. "At once": both views learn of
    the change on their frame sockets (NotesChanged), well before their 15 s poll."""
    sid = student_page.evaluate("window.__fillsim.sessionId")
    assert student_page.is_hidden("#live-notes")  # no notes yet, and no box for a student
    page = tutor_page(browser, lab, f"/student.html?session={sid}")
    page.wait_for_selector("#live-note-form:not([hidden])", timeout=30_000)
    page.click("#live-note-send")  # nothing written yet: said so, nothing sent
    page.wait_for_function("document.querySelector('#live-note-status').textContent"
                           " === 'Write the note first.'")
    note = "Condense the <i>distal</i> corner first."
    page.fill("#live-note-text", note)
    page.click("#live-note-send")
    page.wait_for_selector("#live-note-list li", timeout=30_000)
    assert page.input_value("#live-note-text") == ""
    student_page.wait_for_selector("#live-notes:not([hidden]) #live-note-list li.unread",
                                   timeout=8_000)
    assert student_page.evaluate("window.__fillsim.notes.told") >= 1  # pushed, not polled
    assert student_page.text_content("#live-note-list li .feedback-text") == note
    assert student_page.locator("#live-note-list i").count() == 0  # shown as text
    assert student_page.text_content("#live-note-list li .new-note") == "New"
    assert student_page.is_hidden("#live-note-form")
    page.wait_for_function("(document.querySelector('#live-note-list li .hint')?.textContent"
                           " ?? '').includes('· read by the student ')", timeout=8_000)
    assert page.evaluate("window.__fillsim.notes.told") >= 2  # its own note, then the reading
    with lab.client("tutor") as c:
        notes = c.get(f"/api/sessions/{sid}/feedback").json()
        assert [n["text"] for n in notes] == [note] and notes[0]["read_at"] is not None
        # the report tests after this one start from an attempt without feedback
        assert c.delete(f"/api/sessions/{sid}/feedback/{notes[0]['id']}").status_code == 204
    page.close()


def test_finished_attempt_in_report(lab, browser, student_page, shots):
    page = student_page
    sid = page.evaluate("window.__fillsim.sessionId")
    page.once("dialog", lambda d: d.accept())
    page.click("#act-end")
    page.wait_for_function("document.querySelector('#action-status').textContent.includes('End')")
    with lab.client("student") as c:
        for _ in range(120):
            a = c.get(f"/api/sessions/{sid}").json()["attempt"]
            if a["status"] != "running" and a["status"] != "paused":
                break
            page.wait_for_timeout(500)
    page.goto(f"{lab.base_url}/report.html")
    row = f"#attempts tbody tr[data-session='{sid}']"
    page.wait_for_selector(row, timeout=30_000)
    page.wait_for_selector("#attempt-section:not([hidden])", timeout=30_000)
    page.wait_for_function("window.__fillsim.forceChart !== undefined", timeout=30_000)
    # the report says how the attempt ended, and who ended it
    assert page.get_attribute(f"{row} td:nth-child(3)", "title") == "ended by its student"
    assert "ended by its student" in page.text_content("#attempt-title")
    page.wait_for_timeout(800)
    drawn = page.evaluate("""() => { const c = document.querySelector('#force-chart');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        let n = 0; for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n++; return n; }""")
    assert drawn > 1000, "the force plot is empty"
    n_points = page.evaluate("window.__fillsim.forceChart.data.datasets[0].data.length")
    assert n_points > 10, "the force plot has no samples"
    # its band is the one the attempt's scene was scored with, kept from its start
    with lab.client("student") as c:
        events = c.get(f"/api/sessions/{sid}/series").json()["events"]
    low, high = next(e for e in events if e["kind"] == "started")["data"]["force_range_n"]
    assert page.evaluate("window.__fillsim.range") == {"low": low, "high": high,
                                                       "excessive": high}
    shots(page, "report", full_page=True)


def test_tutor_feedback_reaches_the_students_report(lab, browser, student_page, shots):
    """The tutor writes feedback under the finished attempt in the report; the student's
    start page says it is new and links it; the student reads it in the report as written
    (text, not HTML), marked new that once; the tutor then sees that it was read."""
    with lab.client("student") as c:
        sid = [a for a in c.get("/api/sessions").json()
               if a["status"] not in ("running", "paused")][-1]["session_id"]
    note = "Good margins.\nCondense the <b>second</b> increment harder."
    page = tutor_page(browser, lab, f"/report.html?student={lab.ids['student']}&session={sid}")
    page.wait_for_selector("#feedback-form:not([hidden])", timeout=30_000)
    page.click("#feedback-add")  # nothing written yet: said so, nothing saved
    page.wait_for_function("document.querySelector('#feedback-status').textContent"
                           " === 'Write the feedback first.'")
    page.fill("#feedback-text", note.replace("margins", "margns"))
    page.click("#feedback-add")
    page.wait_for_selector("#feedback-list li", timeout=30_000)
    assert page.input_value("#feedback-text") == ""
    # a typo: its author corrects it in the same box
    page.click("#feedback-list li button:text('Edit')")
    assert page.input_value("#feedback-text") == note.replace("margins", "margns")
    assert page.text_content("#feedback-add") == "Save changes"
    page.fill("#feedback-text", note)
    page.click("#feedback-add")
    page.wait_for_function("document.querySelector('#feedback-list li .hint')"
                           ".textContent.includes('(edited)')", timeout=30_000)
    assert page.text_content("#feedback-list li .feedback-text") == note
    assert page.text_content("#feedback-add") == "Add feedback" and page.is_hidden(
        "#feedback-cancel")
    assert page.text_content(f"#attempts tr[data-session='{sid}'] .feedback-count") == (
        "1 note (1 unread)")
    assert "tutor Dr Tutor" in page.text_content("#feedback-list li .hint")
    assert "not read by the student yet" in page.text_content("#feedback-list li .hint")
    # the dashboard's finished attempts count it too
    page.goto(f"{lab.base_url}/tutor.html")
    page.wait_for_selector(f"#finished tr[data-session='{sid}']", timeout=30_000)
    assert "1 note (1 unread)" in page.text_content(f"#finished tr[data-session='{sid}']")
    page.close()

    student = student_page
    # the start page tells the student that new feedback waits, and where
    student.goto(f"{lab.base_url}/student.html")
    student.wait_for_selector("#feedback-notice:not([hidden])", timeout=30_000)
    assert student.text_content("#feedback-notice-title") == "New feedback from your tutors"
    assert student.get_attribute("#feedback-attempts a", "href") == f"/report.html?session={sid}"
    assert student.text_content("#feedback-attempts a").endswith("box_practice: 1 note (1 new)")
    student.click("#feedback-attempts a")
    student.wait_for_selector("#feedback-list li", timeout=30_000)
    assert student.text_content("#feedback-list li .feedback-text") == note
    assert student.locator("#feedback-list b").count() == 0  # shown as text
    assert student.is_hidden("#feedback-form") and student.is_hidden("#no-feedback")
    assert student.locator("#feedback-list button").count() == 0  # not theirs to delete
    assert student.text_content("#feedback-list li.unread .new-note") == "New"
    shots(student, "report-feedback", full_page=True)
    # opened: read, and no longer new in the table, on reload or on the start page
    count_cell = f"#attempts tr[data-session='{sid}'] .feedback-count"
    student.wait_for_function(f"document.querySelector(\"{count_cell}\")?.textContent"
                              " === '1 note'", timeout=30_000)
    student.reload()
    student.wait_for_selector("#feedback-list li", timeout=30_000)
    assert student.locator("#feedback-list li.unread").count() == 0
    student.goto(f"{lab.base_url}/student.html")
    student.wait_for_selector("#feedback-notice:not([hidden])", timeout=30_000)
    assert student.text_content("#feedback-notice-title") == "Feedback from your tutors"
    assert student.text_content("#feedback-attempts a").endswith("box_practice: 1 note")
    # and the tutor sees that the student read it
    page = tutor_page(browser, lab, f"/report.html?student={lab.ids['student']}&session={sid}")
    page.wait_for_selector("#feedback-list li", timeout=30_000)
    assert "read by the student " in page.text_content("#feedback-list li .hint")
    assert "not read" not in page.text_content("#feedback-list li .hint")
    assert page.text_content(f"#attempts tr[data-session='{sid}'] .feedback-count") == "1 note"
    page.close()
