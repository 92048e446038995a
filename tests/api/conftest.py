"""Fixtures: the real hub app served by uvicorn on a free loopback port, its zenoh router on
another, a real SQLite file in tmp, a fake worker joined over zenoh, users of each role."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

import httpx
import pytest
import uvicorn
from fillsim.server.api.main import create_app
from fillsim.server.api.security import hash_password
from fillsim.server.settings import Settings
from fillsim.server.store import users as user_queries

from fillsim.ports import free_port
from fillsim.zenoh_session import open_session

from .fake_worker import FakeWorker

ADMIN_PASSWORD = "admin-password-1"
PASSWORD = "student-password-1"


@dataclass
class Hub:
    base_url: str
    zenoh_endpoint: str
    settings: Settings
    app: object
    tokens: dict[str, str] = field(default_factory=dict)
    ids: dict[str, int] = field(default_factory=dict)

    def client(self, who: str | None = None) -> httpx.Client:
        headers = {"Authorization": f"Bearer {self.tokens[who]}"} if who else {}
        return httpx.Client(base_url=self.base_url, headers=headers, timeout=30)

    def me_status(self, token: str) -> int:
        """What GET /api/users/me answers this bearer token: 200 while it holds."""
        return httpx.get(f"{self.base_url}/api/users/me", timeout=30,
                         headers={"Authorization": f"Bearer {token}"}).status_code

    def login(self, username: str, password: str) -> str:
        r = httpx.post(f"{self.base_url}/api/auth/token",
                       data={"username": username, "password": password}, timeout=30)
        r.raise_for_status()
        return r.json()["access_token"]


def start_hub(tmp_path, lab: str) -> tuple[Hub, uvicorn.Server, threading.Thread]:
    zport, hport = free_port(), free_port()
    endpoint = f"tcp/127.0.0.1:{zport}"
    settings = Settings(
        environment="test", secret_key="t" * 48, data_dir=tmp_path, lab=lab,
        zenoh_mode="router", zenoh_listen=[endpoint], rpc_timeout_s=2.0,
    )
    app = create_app(settings)
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=hport,
                                           log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started:
        if time.monotonic() > deadline or not thread.is_alive():
            raise RuntimeError("the hub did not start")
        time.sleep(0.05)
    hub = Hub(f"http://127.0.0.1:{hport}", endpoint, settings, app)
    with app.state.store.engine.begin() as conn:
        hub.ids["admin"] = user_queries.create_user(conn, "admin", hash_password(ADMIN_PASSWORD),
                                                    "admin")
    hub.tokens["admin"] = hub.login("admin", ADMIN_PASSWORD)
    return hub, server, thread


def populate(hub: Hub) -> None:
    """tutor (cohort A) with students alice and bob; carol in cohort B with tutor2."""
    with hub.client("admin") as admin:
        for name in ("tutor", "tutor2"):
            r = admin.post("/api/users", json={"username": name, "password": PASSWORD,
                                               "role": "tutor"})
            assert r.status_code == 201, r.text
            hub.ids[name] = r.json()["id"]
    for name in ("tutor", "tutor2"):
        hub.tokens[name] = hub.login(name, PASSWORD)
    for tutor, cohort, students in (("tutor", "A", ("alice", "bob")),
                                    ("tutor2", "B", ("carol",))):
        with hub.client(tutor) as c:
            r = c.post("/api/cohorts", json={"name": f"cohort-{cohort}"})
            assert r.status_code == 201, r.text
            cohort_id = hub.ids[f"cohort-{cohort}"] = r.json()["id"]
            for s in students:
                r = c.post("/api/users", json={"username": s, "password": PASSWORD,
                                               "cohort_id": cohort_id})
                assert r.status_code == 201, r.text
                hub.ids[s] = r.json()["id"]
                hub.tokens[s] = hub.login(s, PASSWORD)


@pytest.fixture(scope="package")
def hub(tmp_path_factory) -> Iterator[Hub]:
    hub, server, thread = start_hub(tmp_path_factory.mktemp("hub"), "testlab")
    populate(hub)
    yield hub
    server.should_exit = True
    thread.join(15)


@pytest.fixture(scope="package")
def worker(hub: Hub) -> Iterator[FakeWorker]:
    session = open_session("peer", connect=[hub.zenoh_endpoint])
    fake = FakeWorker(session, hub.settings.lab, "fake-1").start()
    assert hub.app.state.hub.directory.wait_for_workers(1, timeout_s=15), "worker not seen"
    yield fake
    fake.close()
    session.close()


@contextmanager
def own_lab(tmp_path, lab: str, worker_id: str, **worker_options) -> Iterator[
        tuple[Hub, FakeWorker]]:
    """A hub of its own (populated) with one fake worker, for tests whose changes (revoked
    tokens, live sessions, a full worker) must not leak into the package's shared hub."""
    hub, server, thread = start_hub(tmp_path, lab)
    populate(hub)
    session = open_session("peer", connect=[hub.zenoh_endpoint])
    fake = FakeWorker(session, lab, worker_id, **worker_options).start()
    try:
        assert hub.app.state.hub.directory.wait_for_workers(1, timeout_s=15), "worker not seen"
        yield hub, fake
    finally:
        fake.close()
        session.close()
        server.should_exit = True
        thread.join(15)
