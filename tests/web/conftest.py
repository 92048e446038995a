"""Fixtures of the browser tests: the real hub (create_app served by uvicorn on a free
loopback port, its zenoh router on another, a real SQLite file), a real simulation worker
(Warp on the CPU, box_practice at a small scale) joined over zenoh, a tutor with a cohort
and a student, and Debian's Chromium driven by Playwright (no browser download)."""

from __future__ import annotations

import shutil
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import pytest

from fillsim.ports import free_port

from .chromium import CHROMIUM, CHROMIUM_ARGS  # noqa: F401 - also imported from here

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "test-artifacts" / "web"
LAB = "weblab"
PASSWORD = "web-test-password-1"
WORKER_SCALE = 0.12  # particles enough to see, few enough for Warp's CPU device


def _skip_reason() -> str | None:
    if not Path(CHROMIUM).exists():
        return f"{CHROMIUM} missing (apt-get install chromium)"
    if not (ROOT / "web" / "node_modules" / "three").is_dir():
        return "web/node_modules missing (cd web && npm ci)"
    try:
        import playwright.sync_api  # noqa: F401
        from fillsim.server.api.main import create_app  # noqa: F401
        from fillsim.server.worker import Worker  # noqa: F401
    except ImportError as exc:
        return f"server or playwright not importable: {exc}"
    return None


@dataclass
class LabServer:
    base_url: str
    zenoh_endpoint: str
    app: object
    ids: dict[str, int] = field(default_factory=dict)

    def token(self, username: str) -> str:
        r = httpx.post(
            f"{self.base_url}/api/auth/token",
            data={"username": username, "password": PASSWORD},
            timeout=30,
        )
        r.raise_for_status()
        return r.json()["access_token"]

    def client(self, username: str) -> httpx.Client:
        return httpx.Client(
            base_url=self.base_url,
            timeout=30,
            headers={"Authorization": f"Bearer {self.token(username)}"},
        )


def _populate(lab: LabServer) -> None:
    from fillsim.server.api.security import hash_password
    from fillsim.server.store import users as user_queries

    with lab.app.state.store.engine.begin() as conn:
        lab.ids["admin"] = user_queries.create_user(conn, "admin", hash_password(PASSWORD), "admin")
    with lab.client("admin") as admin:
        r = admin.post(
            "/api/users",
            json={
                "username": "tutor",
                "password": PASSWORD,
                "role": "tutor",
                "full_name": "Dr Tutor",
            },
        )
        assert r.status_code == 201, r.text
        lab.ids["tutor"] = r.json()["id"]
    with lab.client("tutor") as tutor:
        r = tutor.post("/api/cohorts", json={"name": "year-2"})
        assert r.status_code == 201, r.text
        lab.ids["cohort"] = r.json()["id"]
        r = tutor.post(
            "/api/users",
            json={
                "username": "student",
                "password": PASSWORD,
                "full_name": "Ada Student",
                "cohort_id": lab.ids["cohort"],
            },
        )
        assert r.status_code == 201, r.text
        lab.ids["student"] = r.json()["id"]


@pytest.fixture(scope="session")
def lab(tmp_path_factory) -> Iterator[LabServer]:
    reason = _skip_reason()
    if reason:
        pytest.skip(reason)
    import uvicorn
    from fillsim.server.api.main import create_app
    from fillsim.server.settings import Settings
    from fillsim.server.worker import Worker, WorkerSettings

    from fillsim.zenoh_session import open_session

    zport, hport = free_port(), free_port()
    endpoint = f"tcp/127.0.0.1:{zport}"
    settings = Settings(
        environment="test",
        secret_key="w" * 48,
        data_dir=tmp_path_factory.mktemp("lab"),
        lab=LAB,
        zenoh_mode="router",
        zenoh_listen=[endpoint],
        rpc_timeout_s=10.0,
    )
    app = create_app(settings)
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=hport, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started:
        if time.monotonic() > deadline or not thread.is_alive():
            raise RuntimeError("the hub did not start")
        time.sleep(0.05)
    z = open_session("client", connect=[endpoint])
    worker = Worker(
        z,
        LAB,
        "web-1",
        settings=WorkerSettings(
            tick_hz=1000.0,
            substeps=8,  # dt 125 us: inside the calibrated pastes' bound at this scale (237 us)
            max_sessions=4,  # the Chromium, Firefox and no-WebGL students and a replay
            scale=WORKER_SCALE,
            idle_pause_after_s=120.0,
            idle_end_after_s=300.0,
        ),
    ).start()
    assert app.state.hub.directory.wait_for_workers(1, timeout_s=30), "worker not seen"
    lab = LabServer(f"http://127.0.0.1:{hport}", endpoint, app)
    _populate(lab)
    yield lab
    worker.close()
    z.close()
    server.should_exit = True
    thread.join(15)


@pytest.fixture(scope="session")
def browser():
    reason = _skip_reason()
    if reason:
        pytest.skip(reason)
    from playwright.sync_api import sync_playwright

    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture(scope="session")
def shots():
    """Save a page's screenshot as test-artifacts/web/<name>.png."""
    ARTIFACTS.mkdir(parents=True, exist_ok=True)

    def save(page, name: str, **kw) -> Path:
        path = ARTIFACTS / f"{name}.png"
        page.screenshot(path=str(path), **kw)
        return path

    return save


def copy_to_docs(path: Path) -> None:
    """Keep one good live-view picture for the README."""
    dest = ROOT / "docs" / "img" / "live-view.png"
    dest.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(path, dest)
