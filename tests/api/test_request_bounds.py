"""Numbers that reach the physics are bounded where the message is defined: an absurd
cure light (the QA report's [1e300, 0, 0.01]) is a clear 422 at the API and never reaches
a worker; the hub-worker messages refuse it too, and an old recording of such a cure still
replays (without it)."""

from __future__ import annotations

import time

import pytest
from fillsim.schemas.control import ReplayEvent, SessionCommand
from fillsim.server.hub.replay import build_spec
from pydantic import ValidationError

from .conftest import own_lab


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    with own_lab(tmp_path_factory.mktemp("bounds"), "boundslab", "w-b") as (hub, fake):
        with hub.client("alice") as c:
            r = c.post("/api/sessions", json={"exercise": "box_practice"})
            assert r.status_code == 201, r.text
        sid = r.json()["session_id"]
        yield hub, sid, fake
        with hub.client("alice") as c:
            c.post(f"/api/sessions/{sid}/end")


def _cures(hub, sid: str) -> int:
    """Cure events the worker reported for the session (the recorder stores them)."""
    hub.app.state.store.writer.flush()
    with hub.client("alice") as c:
        events = c.get(f"/api/sessions/{sid}/series").json()["events"]
    return sum(1 for e in events if e["kind"] == "cure")


@pytest.mark.parametrize(("body", "field"), [
    ({"light_position": [1e300, 0, 0.01], "light_direction": [0, 0, -1]}, "light_position"),
    ({"light_position": [0, 0, -10.5], "light_direction": [0, 0, -1]}, "light_position"),
    ({"light_position": [0, 0, 0.02], "light_direction": [0, 0, -1e300]}, "light_direction"),
    ({"light_position": [0, 0, 0.02], "light_direction": [0, 2e3, 0]}, "light_direction"),
])
def test_cure_out_of_bounds_is_422_and_reaches_no_worker(lab, body, field):
    hub, sid, _ = lab
    cures_before = _cures(hub, sid)
    with hub.client("alice") as c:
        r = c.post(f"/api/sessions/{sid}/cure", json=body)
        assert r.status_code == 422, r.text
        errors = r.json()["detail"]
        assert errors[0]["loc"][:2] == ["body", field]
        assert "less than or equal" in errors[0]["msg"] or \
            "greater than or equal" in errors[0]["msg"]
        ok = c.post(f"/api/sessions/{sid}/cure",
                    json={"light_position": [0, 0, 0.02], "light_direction": [0, 0, -1]})
        assert ok.status_code == 200, ok.text  # the session goes on
    deadline = time.monotonic() + 5
    while _cures(hub, sid) < cures_before + 1 and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.2)
    assert _cures(hub, sid) == cures_before + 1  # the worker saw the good cure only


def test_pose_keeps_its_bounds(lab):
    hub, sid, _ = lab
    with hub.client("alice") as c:
        r = c.post(f"/api/sessions/{sid}/pose", json={"position": [0, 11, 0]})
        assert r.status_code == 422 and r.json()["detail"][0]["loc"][:2] == ["body", "position"]


@pytest.mark.parametrize("fields", [
    {"action": "cure", "light_position": (1e300, 0.0, 0.01)},
    {"action": "cure", "light_direction": (0.0, 0.0, 1e300)},
    {"action": "seek", "time_s": 1e300},
])
def test_worker_commands_refuse_what_the_api_refuses(fields):
    with pytest.raises(ValidationError):
        SessionCommand(session_id="s-1234", **fields)
    with pytest.raises(ValidationError):
        ReplayEvent(t=0.1, kind="cure", light_position=(0.0, 1e300, 0.0))


def test_recorded_out_of_bounds_cure_is_left_out_of_a_replay():
    events = [
        {"t": 0.1, "kind": "cure", "data": {"light_position": [1e300, 0, 0.01],
                                           "light_direction": [0, 0, -1]}},
        {"t": 0.2, "kind": "cure", "data": {"light_position": [0, 0, 0.02],
                                           "light_direction": [0, 0, -1]}},
    ]
    spec = build_spec("s-old", [], events)
    assert [(e.t, e.light_position) for e in spec.events] == [(0.2, (0.0, 0.0, 0.02))]
