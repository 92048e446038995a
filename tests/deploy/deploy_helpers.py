"""Shared by the deploy/ tests: where the deploy folder is, a free loopback port."""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DEPLOY = REPO / "deploy"


def read_env(name: str) -> dict[str, str]:
    """KEY=value lines; a value wholly in single quotes is taken literally."""
    out = {}
    for line in (DEPLOY / "env" / name).read_text().splitlines():
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        key, value = line.split("=", 1)
        value = value.strip()
        if len(value) >= 2 and value[0] == value[-1] == "'":
            value = value[1:-1]
        out[key.strip()] = value
    return out
