"""Settings of the lab server: one pydantic-settings object (env prefix FILLSIM_, .env).

Outside development it refuses unsafe defaults: no built-in secret key, no open CORS.
"""

from __future__ import annotations

import secrets
from pathlib import Path
from typing import Literal

from pydantic import Field, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

# server/settings.py -> the repository root holds web/ and schemas/generated/.
_REPO_ROOT = Path(__file__).resolve().parent.parent
MIN_SECRET_LENGTH = 32


class Settings(BaseSettings):
    model_config = SettingsConfigDict(
        env_prefix="FILLSIM_", env_file=".env", env_file_encoding="utf-8", extra="ignore"
    )

    environment: Literal["development", "test", "production"] = "development"
    secret_key: str = ""  # JWT signing key; required (>= 32 chars) outside development
    access_token_minutes: int = Field(default=12 * 60, ge=1, le=7 * 24 * 60)
    cors_origins: list[str] = Field(default_factory=list)

    data_dir: Path = Path("data")
    database_path: Path | None = None  # default: <data_dir>/fillsim.sqlite3
    lab: str = Field(default="lab", pattern=r"^[A-Za-z0-9_-]{1,64}$")

    zenoh_mode: Literal["peer", "client", "router"] = "router"
    zenoh_connect: list[str] = Field(default_factory=list)
    zenoh_listen: list[str] = Field(default_factory=lambda: ["tcp/0.0.0.0:7447"])
    zenoh_config_file: str | None = None
    # Endpoints a haptic client should connect to (returned at session start);
    # default: the listen endpoints with 0.0.0.0 replaced by the HTTP host.
    zenoh_public_endpoints: list[str] = Field(default_factory=list)

    tick_hz: float = Field(default=1000.0, gt=0.0, le=10_000.0)
    # the worker's solver shape (WorkerSettings.solver_shape): auto, launches or blocks
    solver_shape: Literal["auto", "launches", "blocks"] = "auto"
    idle_pause_s: float = Field(default=60.0, gt=0.0)
    idle_end_s: float = Field(default=300.0, gt=0.0)
    # A pause a tutor, a student or a replay's viewer asked for ends this long after the
    # request or the last pose (a forgotten pause gives its slot back).
    held_pause_end_s: float = Field(default=1800.0, gt=0.0)
    rpc_timeout_s: float = Field(default=5.0, gt=0.0, le=60.0)

    web_dir: Path = _REPO_ROOT / "web"
    schemas_dir: Path = _REPO_ROOT / "schemas" / "generated"

    @model_validator(mode="after")
    def _refuse_unsafe_defaults(self) -> Settings:
        if self.idle_end_s < self.idle_pause_s:
            raise ValueError("FILLSIM_IDLE_END_S must not be shorter than FILLSIM_IDLE_PAUSE_S")
        if self.environment == "development":
            if not self.secret_key:
                # A fresh key per process: tokens die with the process, never a fixed key.
                self.secret_key = secrets.token_urlsafe(32)
            return self
        if len(self.secret_key) < MIN_SECRET_LENGTH:
            raise ValueError(
                f"FILLSIM_SECRET_KEY must be set to at least {MIN_SECRET_LENGTH} characters "
                f"when FILLSIM_ENVIRONMENT={self.environment}"
            )
        if "*" in self.cors_origins:
            raise ValueError(
                "FILLSIM_CORS_ORIGINS must list origins explicitly (no '*') outside development"
            )
        return self

    @property
    def db_path(self) -> Path:
        return self.database_path or (self.data_dir / "fillsim.sqlite3")
