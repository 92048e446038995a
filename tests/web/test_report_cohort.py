"""The progress report in headless Chromium against the real hub (no worker: the attempts
are put straight into the store): the cohort table shows each student's last and most
common band and flags the failing one; the distributions are the graded items in display
units with sane bins; a single attempt's fraction trend starts at 0; a student opening
another student's report is told plainly and gets nothing to export or print."""

from __future__ import annotations

import threading
import time

import httpx
import pytest

from fillsim.ports import free_port

from .conftest import PASSWORD, _skip_reason
from .test_browser import login, new_page

pytestmark = pytest.mark.browser

CAVITY_M3 = 2.2797690848863823e-08
# The graded items of the demo's failing attempt (class1_fill, a short run): what the
# exercise layer writes, units and limits included.
LIMITS = {
    "fill_fraction": ("1", 0.95, 0.85, True),
    "void_fraction": ("1", 0.005, 0.02, False),
    "overfill_fraction": ("1", 0.05, 0.15, False),
    "overhang_fraction": ("1", 0.01, 0.05, False),
    "wall_adaptation": ("1", 0.95, 0.85, True),
    "increments_over_limit": ("count", 0.0, 1.0, False),
    "excessive_force_events": ("count", 0.0, 3.0, False),
    "min_cured_fraction": ("1", 0.99, 0.9, True),
    "time_used_fraction": ("1", 1.0, 1.25, False),
}
DEMO_FAIL = {"fill_fraction": 0.0, "void_fraction": 0.0, "overfill_fraction": 0.0,
             "overhang_fraction": 0.0, "wall_adaptation": 0.0, "increments_over_limit": 0.0,
             "excessive_force_events": 0.0, "min_cured_fraction": 0.0,
             "time_used_fraction": 0.0027733333333332124}
GOOD = {"fill_fraction": 0.97, "void_fraction": 0.002, "overfill_fraction": 0.01,
        "overhang_fraction": 0.0, "wall_adaptation": 0.97, "increments_over_limit": 0.0,
        "excessive_force_events": 0.0, "min_cured_fraction": 1.0, "time_used_fraction": 0.5}
HEAVY_HANDED = {**GOOD, "excessive_force_events": 1.0}  # needs repair


def scores_json(values: dict[str, float]) -> dict:
    from fillsim.schemas.scores import (
        BandLimits,
        CondensationStats,
        Criterion,
        ScoreItem,
        Scores,
        VoidStats,
    )

    items = []
    for name, (unit, pass_at, repair_at, higher) in LIMITS.items():
        lim = BandLimits(pass_at=pass_at, repair_at=repair_at, higher_is_better=higher)
        items.append(ScoreItem(name=name, value=values[name], unit=unit,
                               criterion=Criterion.TECHNIQUE, band=lim.grade(values[name]),
                               limits=lim))
    worst = {"pass": 0, "repair": 1, "fail": 2}
    return Scores(
        cavity_volume_m3=CAVITY_M3, fill_fraction=values["fill_fraction"],
        voids=VoidStats(count=0, total_volume_m3=0.0, largest_volume_m3=0.0),
        overfill_volume_m3=0.0, overhang_volume_m3=0.0, stray_particles=0,
        wall_adaptation=values["wall_adaptation"], increments=[], increments_over_limit=0,
        increment_limit_m=0.002,
        condensation=CondensationStats(contact_time_s=0.0, mean_pressure_pa=0.0,
                                       peak_pressure_pa=0.0, peak_force_n=0.0,
                                       in_range_fraction=0.0, range_pa=(2e5, 9e5),
                                       excessive_events=0),
        time_used_s=1.664, time_limit_s=600.0, items=items,
        overall=max((i.band for i in items), key=worst.__getitem__),
    ).model_dump(mode="json")


class ReportLab:
    def __init__(self, base_url: str, app) -> None:
        self.base_url, self.app, self.ids = base_url, app, {}

    def client(self, username: str) -> httpx.Client:
        r = httpx.post(f"{self.base_url}/api/auth/token",
                       data={"username": username, "password": PASSWORD}, timeout=30)
        r.raise_for_status()
        return httpx.Client(base_url=self.base_url, timeout=30,
                            headers={"Authorization": f"Bearer {r.json()['access_token']}"})


@pytest.fixture(scope="module")
def reports_lab(tmp_path_factory):
    """A hub with a tutor's cohort: ada (the demo's one failing attempt), ben (one attempt
    to repair, then a good one); no worker, the attempts written to the store."""
    reason = _skip_reason()
    if reason:
        pytest.skip(reason)
    import uvicorn
    from fillsim.server.api.main import create_app
    from fillsim.server.api.security import hash_password
    from fillsim.server.settings import Settings
    from fillsim.server.store import attempts as attempt_queries
    from fillsim.server.store import exercises as exercise_queries
    from fillsim.server.store import users as user_queries
    from fillsim.server.store.tables import attempts

    zport, hport = free_port(), free_port()
    settings = Settings(environment="test", secret_key="r" * 48,
                        data_dir=tmp_path_factory.mktemp("reports-lab"), lab="reportweb",
                        zenoh_mode="router", zenoh_listen=[f"tcp/127.0.0.1:{zport}"])
    app = create_app(settings)
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=hport,
                                           log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started:
        assert time.monotonic() < deadline and thread.is_alive(), "the hub did not start"
        time.sleep(0.05)
    lab = ReportLab(f"http://127.0.0.1:{hport}", app)
    with app.state.store.engine.begin() as conn:
        user_queries.create_user(conn, "admin", hash_password(PASSWORD), "admin")
    with lab.client("admin") as admin:
        r = admin.post("/api/users", json={"username": "tutor", "password": PASSWORD,
                                           "role": "tutor"})
        assert r.status_code == 201, r.text
        r = admin.post("/api/users", json={"username": "zed", "password": PASSWORD})
        assert r.status_code == 201, r.text  # a student in no cohort of the tutor's
        lab.ids["zed"] = r.json()["id"]
    with lab.client("tutor") as tutor:
        cid = lab.ids["cohort"] = tutor.post("/api/cohorts", json={"name": "Demo lab"}
                                             ).json()["id"]
        for name, full in (("ada", "Ada Fail"), ("ben", "Ben Good")):
            r = tutor.post("/api/users", json={"username": name, "password": PASSWORD,
                                               "full_name": full, "cohort_id": cid})
            assert r.status_code == 201, r.text
            lab.ids[name] = r.json()["id"]
    t0 = time.time() - 86_400
    with app.state.store.engine.begin() as conn:
        ex = exercise_queries.by_name(conn, "box_practice")
        for i, (name, values) in enumerate((("ada", DEMO_FAIL), ("ben", HEAVY_HANDED),
                                                    ("ben", GOOD))):
            sid = f"web-report-{i}"
            aid = attempt_queries.create(conn, sid, lab.ids[name], ex.id, "none")
            conn.execute(attempts.update().where(attempts.c.id == aid)
                         .values(started_at=t0 + 3600 * i))
            attempt_queries.finish(conn, aid, "ended", "command", scores_json(values),
                                   t0 + 3600 * i + 60)
            lab.ids[f"session-{name}"] = sid
    yield lab
    server.should_exit = True
    thread.join(15)


def open_report(browser, lab, username: str, query: str, errors: list):
    page = new_page(browser, errors)
    login(page, lab.base_url, username)
    page.wait_for_url(lambda url: "/index.html" not in url, timeout=30_000)  # logged in
    page.wait_for_timeout(300)
    errors.clear()  # the landing page (a live view with no worker) is not under test
    page.goto(f"{lab.base_url}/report.html{query}")
    return page


CHART = """([score, type]) => { const c = window.__fillsim.charts.find((x) =>
    x.canvas.dataset.score === score && x.config.type === type);
  return c ? { labels: c.data.labels, data: c.data.datasets[0].data, min: c.scales.y.min,
               max: c.scales.y.max, x: c.options.scales.x?.title?.text ?? "" } : null; }"""


def test_cohort_flags_the_failing_student(reports_lab, browser, shots):
    lab = reports_lab
    errors: list[str] = []
    page = open_report(browser, lab, "tutor",
                       f"?student={lab.ids['ada']}&session={lab.ids['session-ada']}", errors)
    page.wait_for_selector("#cohort-students tbody tr", timeout=30_000)
    rows = page.eval_on_selector_all(
        "#cohort-students tbody tr",
        "rs => rs.map(r => [...r.cells].map(c => [c.textContent, c.className]))")
    assert [r[0][0] for r in rows] == ["Ada Fail", "Ben Good"]  # who needs attention first
    ada, ben = rows
    assert ada[3] == ["fail", "grade-fail"]  # last band
    assert ada[4] == ["fail (1 of 1)", "grade-fail"]  # most common band
    assert ada[5] == ["failing: last attempt failed", "attention"]
    # a tie for the most common band goes to the worse; the latest passed: nothing to flag
    assert [c[0] for c in ben[1:]] == ["2", "2", "pass", "repair (1 of 2)", ""]
    heads = page.eval_on_selector_all("#cohort-students thead th",
                                      "hs => hs.map(h => h.textContent)")
    assert heads == ["Student", "Attempts", "Finished", "Last band", "Most common band",
                     "Needs attention"]

    # Distributions: the nine graded items, in display units, no raw or constant fields.
    page.wait_for_function("document.querySelectorAll('#distributions canvas').length === 9")
    titles = page.eval_on_selector_all("#distributions h3", "hs => hs.map(h => h.textContent)")
    assert [t.split(":")[0] for t in titles] == list(LIMITS)
    assert titles[0] == "fill_fraction: median 97 % (n=3) · 2 of 3 pass"  # ada's failed
    assert titles[5] == "increments_over_limit: median 0 (n=3) · 3 of 3 pass"
    assert not any(n in " ".join(titles) for n in ("time_limit_s", "cavity_volume_m3", "items."))
    fill = page.evaluate(CHART, ["fill_fraction", "bar"])
    assert fill["x"] == "%" and sum(fill["data"]) == 3
    assert fill["labels"][0].startswith("0") and fill["labels"][-1].endswith("100")
    forces = page.evaluate(CHART, ["excessive_force_events", "bar"])
    assert forces["labels"] == ["0", "1"] and forces["data"] == [2, 1]
    overhang = page.evaluate(CHART, ["overhang_fraction", "bar"])  # every value the same
    assert overhang["labels"] == ["0"] and overhang["data"] == [3]

    # Ada's one attempt: fraction trends start at 0 and reach the band limits, not -1..1 %.
    page.wait_for_selector("#trends canvas[data-score='void_fraction']")
    voids = page.evaluate(CHART, ["void_fraction", "line"])
    assert voids["data"] == [0] and voids["min"] == 0 and 2 <= voids["max"] <= 5
    fill_trend = page.evaluate(CHART, ["fill_fraction", "line"])
    assert fill_trend["min"] == 0 and fill_trend["max"] == 100
    counts = page.evaluate(CHART, ["increments_over_limit", "line"])
    assert counts["min"] == 0 and counts["max"] >= 1
    assert page.is_enabled("#export-student") and page.is_visible("#print")
    assert page.is_hidden("#report-denied")
    shots(page, "report-cohort", full_page=True)
    assert not errors, errors
    page.close()


def test_student_sees_only_their_own_report(reports_lab, browser, shots):
    lab = reports_lab
    errors: list[str] = []
    page = open_report(browser, lab, "ada", f"?student={lab.ids['ben']}", errors)
    page.wait_for_selector("#report-denied:not([hidden])", timeout=30_000)
    assert page.text_content("#denied-text") == "You can only see your own reports."
    assert page.is_visible("#denied-own a")
    for button in ("#export-student", "#export-series", "#print"):
        assert page.is_hidden(button) and page.is_disabled(button), button
    assert page.is_hidden("#student-section") and page.is_hidden("#trends-section")
    assert page.is_hidden("#pickers")  # nothing left in it for a student
    assert "not one of your students" not in page.content()
    shots(page, "report-denied")
    page.click("#denied-own a")  # back to her own report
    page.wait_for_selector("#attempts tbody tr")
    assert page.text_content("#student-name") == "Attempts of Ada Fail"
    assert page.is_enabled("#export-student") and page.is_visible("#print")
    assert page.is_hidden("#report-denied")
    assert not errors, errors
    page.close()


def test_tutor_is_told_a_student_is_not_theirs(reports_lab, browser):
    lab = reports_lab
    errors: list[str] = []
    page = open_report(browser, lab, "tutor", f"?student={lab.ids['zed']}", errors)
    page.wait_for_selector("#report-denied:not([hidden])", timeout=30_000)
    assert "not in one of your cohorts" in page.text_content("#denied-text")
    assert page.is_hidden("#denied-own")
    assert page.is_hidden("#export-student") and page.is_disabled("#export-student")
    page.wait_for_selector("#cohort-students tbody tr")  # the cohort view stays, printable
    assert page.is_visible("#print") and page.is_enabled("#print")
    assert not errors, errors
    page.close()


def test_tutor_narrows_the_cohort_to_one_exercise(reports_lab, browser, shots):
    """Ada also passed a Class I molar once (added here, after the tests above): pooled
    with the practice box the distributions say little, so the tutor picks one exercise;
    the pick stays in the page's address. Her trends show one exercise at a time too."""
    from fillsim.server.store import attempts as attempt_queries
    from fillsim.server.store import exercises as exercise_queries

    lab = reports_lab
    with lab.app.state.store.engine.begin() as conn:
        ex = exercise_queries.by_name(conn, "class1_molar")
        aid = attempt_queries.create(conn, "web-report-molar", lab.ids["ada"], ex.id, "none")
        attempt_queries.finish(conn, aid, "ended", "command", scores_json(GOOD), time.time())
    errors: list[str] = []
    page = open_report(browser, lab, "tutor", f"?student={lab.ids['ada']}", errors)
    page.wait_for_selector("#cohort-exercise-pick:not([hidden])", timeout=30_000)
    options = page.eval_on_selector_all("#cohort-exercise option",
                                        "os => os.map(o => [o.value, o.textContent])")
    molar = "Class I occlusal composite, lower first molar"
    assert options == [["", "all exercises"],
                       ["box_practice", "Practice box cavity (3 attempts)"],
                       ["class1_molar", f"{molar} (1 attempt)"]]
    assert "pool 2 exercises" in page.text_content("#pooled-exercises")
    page.wait_for_function("document.querySelector('#distributions h3')?.textContent"
                           ".endsWith('(n=4) · 3 of 4 pass')")

    page.select_option("#cohort-exercise", "class1_molar")
    page.wait_for_function("document.querySelector('#distributions h3')?.textContent"
                           " === 'fill_fraction: median 97 % (n=1) · 1 of 1 pass'", timeout=30_000)
    rows = page.eval_on_selector_all(
        "#cohort-students tbody tr", "rs => rs.map(r => [...r.cells].map(c => c.textContent))")
    assert rows[0][:4] == ["Ada Fail", "1", "1", "pass"]  # her failed box is not in it
    assert rows[1][:2] == ["Ben Good", "0"]
    assert page.is_hidden("#pooled-exercises")
    assert page.text_content("#distributions-title").endswith("lower first molar")
    assert "exercise=class1_molar" in page.url
    shots(page, "report-cohort-exercise", full_page=True)

    page.reload()  # the address keeps the pick
    page.wait_for_function("document.querySelector('#distributions h3')?.textContent"
                           " === 'fill_fraction: median 97 % (n=1) · 1 of 1 pass'", timeout=30_000)
    assert page.input_value("#cohort-exercise") == "class1_molar"
    page.select_option("#cohort-exercise", "")
    page.wait_for_function("document.querySelector('#distributions h3')?.textContent"
                           ".endsWith('(n=4) · 3 of 4 pass')", timeout=30_000)
    assert "exercise=" not in page.url

    # an address naming an exercise the cohort has not attempted: said so, not a blank pick
    page.goto(f"{lab.base_url}/report.html?student={lab.ids['ada']}&exercise=class2_mo_matrix")
    page.wait_for_function("document.querySelector('#cohort-exercise')?.value"
                           " === 'class2_mo_matrix'", timeout=30_000)
    assert page.eval_on_selector("#cohort-exercise", "s => s.selectedOptions[0].textContent") \
        == "Class II MO composite with matrix band (0 attempts)"
    assert page.text_content("#no-distributions") == \
        "No scored attempts of this exercise in this cohort yet."
    assert page.is_visible("#no-distributions")

    # Ada's own trends: one exercise at a time, the latest attempt's first
    page.wait_for_selector("#trend-exercise-pick:not([hidden])")
    assert page.input_value("#trend-exercise") == "class1_molar"
    assert page.text_content("#trends-title") == f"Score trends: {molar}"
    assert page.evaluate(CHART, ["fill_fraction", "line"])["data"] == [97]
    page.select_option("#trend-exercise", "box_practice")
    assert page.text_content("#trends-title") == "Score trends: Practice box cavity"
    assert page.evaluate(CHART, ["fill_fraction", "line"])["data"] == [0]
    page.select_option("#trend-exercise", "")
    assert page.text_content("#trends-title") == "Score trends (all exercises)"
    assert page.evaluate(CHART, ["fill_fraction", "line"])["data"] == [0, 97]
    assert len(page.query_selector_all("#trends canvas[data-score='fill_fraction']")) == 1
    assert len(page.query_selector_all("#attempts tbody tr")) == 2  # the table keeps both

    # from a cohort narrowed to the practice box, her report opens on its trends
    page.select_option("#cohort-exercise", "box_practice")
    page.wait_for_function("location.search.includes('exercise=box_practice')")
    page.click(f"#cohort-students tbody tr[data-student='{lab.ids['ada']}']")
    page.wait_for_function("document.querySelector('#trend-exercise')?.value === 'box_practice'",
                           timeout=30_000)
    assert page.evaluate(CHART, ["fill_fraction", "line"])["data"] == [0]
    assert not errors, errors
    page.close()
