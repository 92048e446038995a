"""The cohort report from attempts put straight into the store (no simulation): each
student's overall result is the Scores' pass/repair/fail band (last and most common, who
needs attention first), and the distributions are the graded items with their units,
not every number of the Scores JSON."""

from __future__ import annotations

import time

import pytest
import sqlalchemy as sa
from fillsim.schemas.scores import (
    Band,
    BandLimits,
    CondensationStats,
    Criterion,
    ScoreItem,
    Scores,
    VoidStats,
)
from fillsim.server.store import attempts as attempt_queries
from fillsim.server.store import exercises as exercise_queries
from fillsim.server.store.tables import attempts, scores

from .conftest import PASSWORD, start_hub

CAVITY_M3 = 2.28e-8
# name: (unit, pass_at, repair_at, higher_is_better), as an exercise file grades them
GRADED = {
    "fill_fraction": ("1", 0.95, 0.85, True),
    "void_fraction": ("1", 0.005, 0.02, False),
    "increments_over_limit": ("count", 0.0, 1.0, False),
    "time_used_fraction": ("1", 1.0, 1.25, False),
}
WORST = {Band.PASS: 0, Band.REPAIR: 1, Band.FAIL: 2}


def scores_json(fill: float, void: float = 0.0, over_limit: int = 0,
                time_used: float = 0.5) -> dict:
    """A whole Scores JSON as the exercise layer writes it (validated by the model)."""
    values = {"fill_fraction": fill, "void_fraction": void,
              "increments_over_limit": float(over_limit), "time_used_fraction": time_used}
    items = []
    for name, (unit, pass_at, repair_at, higher) in GRADED.items():
        limits = BandLimits(pass_at=pass_at, repair_at=repair_at, higher_is_better=higher)
        items.append(ScoreItem(name=name, value=values[name], unit=unit,
                               criterion=Criterion.TECHNIQUE, band=limits.grade(values[name]),
                               limits=limits))
    overall = max((i.band for i in items), key=WORST.__getitem__)
    return Scores(
        cavity_volume_m3=CAVITY_M3, fill_fraction=min(fill, 1.0),
        voids=VoidStats(count=1 if void else 0, total_volume_m3=void * CAVITY_M3,
                        largest_volume_m3=void * CAVITY_M3),
        overfill_volume_m3=0.0, overhang_volume_m3=0.0, stray_particles=0,
        wall_adaptation=0.9, increments=[], increments_over_limit=over_limit,
        increment_limit_m=0.002,
        condensation=CondensationStats(contact_time_s=1.0, mean_pressure_pa=3e5,
                                       peak_pressure_pa=5e5, peak_force_n=2.0,
                                       in_range_fraction=0.8, range_pa=(2e5, 9e5),
                                       excessive_events=0),
        time_used_s=time_used * 600.0, time_limit_s=600.0, items=items, overall=overall,
    ).model_dump(mode="json")


PASSING = {"fill": 0.97}
REPAIRING = {"fill": 0.9}
FAILING = {"fill": 0.5, "void": 0.03, "over_limit": 2}


def record(conn, student_id: int, exercise_id: int, started_at: float,
           result: dict | None, status: str = "ended") -> int:
    aid = attempt_queries.create(conn, f"s-{student_id}-{started_at}", student_id,
                                 exercise_id, "fake-1")
    conn.execute(attempts.update().where(attempts.c.id == aid).values(started_at=started_at))
    if status != "running":
        data = scores_json(**result) if result is not None else None
        attempt_queries.finish(conn, aid, status, "command", data, started_at + 60.0)
    return aid


@pytest.fixture(scope="module")
def cohort(tmp_path_factory):
    """Cohort R of `tutor`: ada fail, fail, pass; ben pass, repair; cara nothing; dan one
    fail scored before scores.band existed (the column NULL); eve one running attempt; fay
    pass. zed, of another cohort, passes."""
    hub, server, thread = start_hub(tmp_path_factory.mktemp("reports"), "reportlab")
    with hub.client("admin") as admin:
        for name in ("tutor", "tutor2"):
            r = admin.post("/api/users", json={"username": name, "password": PASSWORD,
                                               "role": "tutor"})
            assert r.status_code == 201, r.text
            hub.tokens[name] = hub.login(name, PASSWORD)
    for tutor, cohort_name, names in (("tutor", "R", ("ada", "ben", "cara", "dan", "eve", "fay")),
                                      ("tutor2", "Z", ("zed",))):
        with hub.client(tutor) as c:
            cid = hub.ids[cohort_name] = c.post("/api/cohorts", json={"name": cohort_name}
                                                ).json()["id"]
            for name in names:
                r = c.post("/api/users", json={"username": name, "password": PASSWORD,
                                               "cohort_id": cid})
                assert r.status_code == 201, r.text
                hub.ids[name] = r.json()["id"]
    t0 = time.time() - 86_400
    plan = {"ada": [FAILING, FAILING, PASSING], "ben": [PASSING, REPAIRING],
            "dan": [FAILING], "fay": [PASSING], "zed": [PASSING]}
    with hub.app.state.store.engine.begin() as conn:
        ex = exercise_queries.by_name(conn, "box_practice")
        ids = {name: [record(conn, hub.ids[name], ex.id, t0 + 3600 * i, result)
                      for i, result in enumerate(results)] for name, results in plan.items()}
        # dan's attempt predates migration 0002: its band only in the Scores JSON
        dan = ids["dan"][0]
        conn.execute(scores.update().where(scores.c.attempt_id == dan).values(band=None))
        assert conn.execute(sa.select(scores.c.band, scores.c.overall)
                            .where(scores.c.attempt_id == dan)).one() == (None, None)
        record(conn, hub.ids["eve"], ex.id, t0, None, status="running")
    with hub.client("tutor") as c:
        r = c.get(f"/api/reports/cohorts/{hub.ids['R']}")
        assert r.status_code == 200, r.text
    yield hub, r.json()
    server.should_exit = True
    thread.join(15)


def test_students_by_band_worst_first(cohort):
    _, report = cohort
    rows = {s["student"]["username"]: s for s in report["students"]}
    assert [s["student"]["username"] for s in report["students"]] == \
        ["dan", "ben", "ada", "fay", "cara", "eve"]
    assert rows["ada"]["last_band"] == "pass" and rows["ada"]["common_band"] == "fail"
    assert rows["ada"]["bands"] == {"fail": 2, "pass": 1}
    assert (rows["ada"]["attempts"], rows["ada"]["finished"]) == (3, 3)
    # a tie for the most common band goes to the worse one
    assert rows["ben"]["last_band"] == "repair" and rows["ben"]["common_band"] == "repair"
    assert rows["dan"]["last_band"] == "fail" and rows["dan"]["bands"] == {"fail": 1}
    assert rows["cara"] == {**rows["cara"], "attempts": 0, "last_band": None,
                            "common_band": None, "bands": {}}
    assert (rows["eve"]["attempts"], rows["eve"]["finished"], rows["eve"]["last_band"]) == \
        (1, 0, None)
    for s in report["students"]:  # no numbers that are always null
        assert "last_overall" not in s and "mean_overall" not in s


def test_distributions_are_the_graded_items(cohort):
    _, report = cohort
    names = [d["name"] for d in report["scores"]]
    assert names == list(GRADED)  # the exercise layer's order; no constants, copies, SI raw
    dist = {d["name"]: d for d in report["scores"]}
    assert {n: d["unit"] for n, d in dist.items()} == {n: g[0] for n, g in GRADED.items()}
    fill = dist["fill_fraction"]
    assert fill["count"] == 7  # ada 3, ben 2, dan 1, fay 1; not zed of another cohort
    assert fill["values"] == sorted([0.5, 0.5, 0.97, 0.97, 0.9, 0.5, 0.97])
    assert fill["min"] == 0.5 and fill["max"] == 0.97 and fill["median"] == 0.9
    assert dist["increments_over_limit"]["values"] == [0, 0, 0, 0, 2, 2, 2]
    # each item's own band per attempt, counted: where the cohort is weak at a glance
    assert fill["bands"] == {"fail": 3, "pass": 3, "repair": 1}  # 0.5 < 0.85 <= 0.9 < 0.95
    assert dist["void_fraction"]["bands"] == {"pass": 4, "fail": 3}  # 0.03 > 0.02: fail
    assert dist["increments_over_limit"]["bands"] == {"pass": 4, "fail": 3}  # 2 > 1


def test_openapi_documents_the_band_fields(cohort):
    hub, _ = cohort
    with hub.client() as c:
        schemas = c.get("/api/openapi.json").json()["components"]["schemas"]
    summary = schemas["StudentSummary"]
    assert set(summary["properties"]) == {"student", "attempts", "finished", "last_band",
                                          "common_band", "bands"}
    assert "band" in summary["description"]
    assert "unit" in schemas["ScoreDistribution"]["required"]


def test_students_and_other_tutors_get_no_cohort_report(cohort):
    hub, _ = cohort
    hub.tokens["ada"] = hub.login("ada", PASSWORD)
    with hub.client("ada") as c:
        assert c.get(f"/api/reports/cohorts/{hub.ids['R']}").status_code == 403
        assert c.get(f"/api/reports/students/{hub.ids['ben']}").status_code == 403
    with hub.client("tutor2") as c:
        assert c.get(f"/api/reports/cohorts/{hub.ids['R']}").status_code == 403


@pytest.fixture(scope="module")
def two_exercises(cohort):
    """The cohort above plus cara's first attempt, of another exercise (class1_molar): a
    failing one. Added after the fixture's own report, for the tests below only."""
    hub, _ = cohort
    with hub.app.state.store.engine.begin() as conn:
        ex = exercise_queries.by_name(conn, "class1_molar")
        record(conn, hub.ids["cara"], ex.id, time.time() - 600, {"fill": 0.4})
    return hub


def test_a_cohort_report_narrows_to_one_exercise(two_exercises):
    hub = two_exercises
    url = f"/api/reports/cohorts/{hub.ids['R']}"
    with hub.client("tutor") as c:
        pooled = c.get(url).json()
        box = c.get(url, params={"exercise": "box_practice"}).json()
        molar = c.get(url, params={"exercise": "class1_molar"}).json()
    # what the report can narrow to: the exercises the cohort's students attempted
    assert pooled["exercise"] is None
    assert [(e["name"], e["attempts"]) for e in pooled["exercises"]] == \
        [("box_practice", 8), ("class1_molar", 1)]  # eve's running attempt counts; zed's not
    assert pooled["exercises"] == box["exercises"] == molar["exercises"]

    def fill(report):
        return next(d for d in report["scores"] if d["name"] == "fill_fraction")["values"]

    def students(report):
        return {s["student"]["username"]: (s["attempts"], s["last_band"])
                for s in report["students"]}

    assert fill(pooled) == sorted([0.5, 0.5, 0.97, 0.97, 0.9, 0.5, 0.97, 0.4])
    assert box["exercise"] == "box_practice"
    assert fill(box) == sorted([0.5, 0.5, 0.97, 0.97, 0.9, 0.5, 0.97])
    assert students(box)["cara"] == (0, None) and students(box)["ada"] == (3, "pass")
    assert molar["exercise"] == "class1_molar" and fill(molar) == [0.4]
    assert students(molar)["cara"] == (1, "fail") and students(molar)["ada"] == (0, None)
    # every student of the cohort keeps a line, the one with something to look at first
    assert molar["students"][0]["student"]["username"] == "cara"
    assert len(molar["students"]) == len(pooled["students"])


def test_a_cohort_csv_narrows_to_one_exercise(two_exercises):
    hub = two_exercises
    url = f"/api/reports/cohorts/{hub.ids['R']}/csv"
    with hub.client("tutor") as c:
        pooled = c.get(url)
        molar = c.get(url, params={"exercise": "class1_molar"})
    assert pooled.status_code == molar.status_code == 200
    rows = molar.text.strip().splitlines()
    assert len(rows) == 2 and "class1_molar" in rows[1] and "cara" in rows[1]
    assert len(pooled.text.strip().splitlines()) == 1 + 9  # every attempt of R's students
    assert "cohort-" in molar.headers["content-disposition"]
    assert "class1_molar" in molar.headers["content-disposition"]


def test_a_cohort_report_of_an_unknown_exercise_is_refused(two_exercises):
    hub = two_exercises
    url = f"/api/reports/cohorts/{hub.ids['R']}"
    with hub.client("tutor") as c:
        unknown = c.get(url, params={"exercise": "class9_nothing"})
        malformed = c.get(url, params={"exercise": "two words"})
        csv_unknown = c.get(f"{url}/csv", params={"exercise": "class9_nothing"})
    assert unknown.status_code == 404 and "class9_nothing" in unknown.json()["detail"]
    assert csv_unknown.status_code == 404
    assert malformed.status_code == 422


def test_a_tutors_own_attempts_stay_out_of_the_cohort_report(two_exercises):
    """Tutors may start attempts for themselves, and a cohort's tutor is one of its
    members: such a try is neither a student's line nor in a distribution or the CSV."""
    hub = two_exercises
    url = f"/api/reports/cohorts/{hub.ids['R']}"
    with hub.client("tutor") as c:
        before = c.get(url).json()
        csv_before = c.get(f"{url}/csv").text
        tutor_id = c.get("/api/users/me").json()["id"]
    with hub.app.state.store.engine.begin() as conn:
        ex = exercise_queries.by_name(conn, "box_practice")
        record(conn, tutor_id, ex.id, time.time() - 60, {"fill": 0.1})
    with hub.client("tutor") as c:
        after = c.get(url).json()
        csv_after = c.get(f"{url}/csv").text
    assert after["scores"] == before["scores"] and after["exercises"] == before["exercises"]
    assert after["students"] == before["students"]
    assert csv_after == csv_before
