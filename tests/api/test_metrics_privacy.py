"""/api/metrics is scraped without a login (deploy/README.md, Monitoring): it names no
session or student, per-session figures come per worker."""

from __future__ import annotations

import time

import httpx
import pytest

from .conftest import own_lab


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    with own_lab(tmp_path_factory.mktemp("metrics"), "metricslab", "w-m") as (hub, _):
        yield hub


def test_anonymous_scrape_names_no_session(lab):
    sids = []
    for who in ("alice", "bob"):
        with lab.client(who) as c:
            r = c.post("/api/sessions", json={"exercise": "box_practice"})
            assert r.status_code == 201, r.text
            sids.append(r.json()["session_id"])
    step = 'fillsim_session_step_time_us{quantile="0.99",worker="w-m"} 90.0'
    deadline = time.monotonic() + 10  # the directory polls the worker's stats every 2 s
    while True:
        text = httpx.get(f"{lab.base_url}/api/metrics", timeout=30).text  # no token
        if step in text or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    assert step in text, text
    assert 'fillsim_session_missed_ticks{worker="w-m"} 0.0' in text
    assert "fillsim_live_sessions 2.0" in text
    for secret in (*sids, "alice", "bob", 'session="'):
        assert secret not in text
    for who, sid in zip(("alice", "bob"), sids, strict=True):
        with lab.client(who) as c:
            assert c.post(f"/api/sessions/{sid}/end").status_code == 200
