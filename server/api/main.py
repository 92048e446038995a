"""The hub's FastAPI app: `create_app(settings)` wires zenoh, the store and the hub.

REST and WebSockets under /api (OpenAPI at /api/openapi.json, operation ids = function
names, stable for generated clients); the web app at /, npm packages at /vendor/, the
generated schemas at /schemas/.
"""

from __future__ import annotations

import logging
from contextlib import asynccontextmanager

import sqlalchemy as sa
import zenoh
from fastapi import APIRouter, FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.middleware.cors import CORSMiddleware
from fastapi.responses import JSONResponse
from fastapi.routing import APIRoute
from fastapi.staticfiles import StaticFiles
from fillsim.server.api.metrics import make_registry
from fillsim.server.api.routes import (
    auth,
    cohorts,
    exercises,
    feedback,
    live,
    ops,
    replays,
    reports,
    sessions,
    users,
)
from fillsim.server.hub import Hub, HubError
from fillsim.server.settings import Settings
from fillsim.server.store import Store

from fillsim.zenoh_session import open_session

log = logging.getLogger(__name__)


def _operation_id(route: APIRoute) -> str:
    return route.name


def api_router() -> APIRouter:
    router = APIRouter(prefix="/api")
    for module in (auth, users, cohorts, exercises, sessions, feedback, replays, reports, ops,
                   live):
        router.include_router(module.router)
    return router


def create_app(settings: Settings, zenoh_session: zenoh.Session | None = None) -> FastAPI:
    """The app; pass `zenoh_session` to share one (a worker in this process), else it opens
    its own from the settings."""

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        session = zenoh_session or open_session(
            settings.zenoh_mode, settings.zenoh_connect, settings.zenoh_listen,
            settings.zenoh_config_file,
        )
        store = Store.open(settings.db_path)
        hub = Hub(session, settings.lab, store, settings.rpc_timeout_s)
        hub.start()
        app.state.store, app.state.hub = store, hub
        app.state.metrics = make_registry(hub)
        log.info("hub of lab %s ready, database %s", settings.lab, settings.db_path)
        try:
            yield
        finally:
            hub.close()
            n = store.interrupt_live("server stopped before the attempt ended")
            if n:
                log.warning("%d running attempt(s) marked interrupted", n)
            store.close()
            if zenoh_session is None:
                session.close()

    app = FastAPI(
        title="FillSim lab hub",
        version="0.1.0",
        openapi_url="/api/openapi.json",
        docs_url="/api/docs",
        redoc_url=None,
        generate_unique_id_function=_operation_id,
        lifespan=lifespan,
    )
    app.state.settings = settings
    if settings.cors_origins:
        app.add_middleware(CORSMiddleware, allow_origins=settings.cors_origins,
                           allow_credentials=True, allow_methods=["*"], allow_headers=["*"])

    @app.exception_handler(RequestValidationError)
    async def invalid_request(_: Request, exc: RequestValidationError) -> JSONResponse:
        # Without the offending input: it may be NaN/inf (not JSON) or a password.
        detail = [{"loc": list(e.get("loc", ())), "msg": str(e.get("msg", "")),
                   "type": str(e.get("type", ""))} for e in exc.errors()]
        return JSONResponse({"detail": detail}, status_code=422)

    @app.exception_handler(HubError)
    async def hub_error(_: Request, exc: HubError) -> JSONResponse:
        return JSONResponse({"detail": exc.detail}, status_code=exc.status_code)

    @app.exception_handler(sa.exc.IntegrityError)
    async def integrity_error(_: Request, exc: sa.exc.IntegrityError) -> JSONResponse:
        return JSONResponse({"detail": "conflicts with existing data"}, status_code=409)

    @app.exception_handler(sa.exc.OperationalError)
    async def database_busy(_: Request, exc: sa.exc.OperationalError) -> JSONResponse:
        log.warning("database error: %s", exc.orig)
        return JSONResponse({"detail": "the database is busy; try again"}, status_code=503,
                            headers={"Retry-After": "1"})

    app.include_router(api_router())
    _mount_static(app, settings)
    return app


def _mount_static(app: FastAPI, settings: Settings) -> None:
    web = settings.web_dir
    if (web / "node_modules").is_dir():
        app.mount("/vendor", StaticFiles(directory=web / "node_modules"), name="vendor")
    if settings.schemas_dir.is_dir():
        app.mount("/schemas", StaticFiles(directory=settings.schemas_dir), name="schemas")
    if web.is_dir():
        app.mount("/", StaticFiles(directory=web, html=True), name="web")
