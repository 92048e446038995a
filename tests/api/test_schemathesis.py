"""REST fuzzed from the hub's own OpenAPI schema (schemathesis CLI): never a 5xx, and
every response matches its documented schema. Runs as admin (widest reach) against a hub
of its own with a roomy fake worker, so placement never runs out of slots."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from fillsim.zenoh_session import open_session

from .conftest import start_hub
from .fake_worker import FakeWorker

MAX_EXAMPLES = 6  # per operation: keeps the run to a minute or two on two cores


@pytest.fixture(scope="module")
def fuzz_hub(tmp_path_factory):
    hub, server, thread = start_hub(tmp_path_factory.mktemp("fuzz"), "fuzzlab")
    session = open_session("peer", connect=[hub.zenoh_endpoint])
    fake = FakeWorker(session, "fuzzlab", "fuzz-w", max_sessions=10_000).start()
    assert hub.app.state.hub.directory.wait_for_workers(1, timeout_s=15)
    yield hub
    fake.close()
    session.close()
    server.should_exit = True
    thread.join(15)


def test_no_server_errors(fuzz_hub, tmp_path):
    st = Path(sys.executable).with_name("schemathesis")
    cmd = [
        str(st), "run", f"{fuzz_hub.base_url}/api/openapi.json",
        "--checks", "not_a_server_error,response_schema_conformance",
        "--phases", "examples,coverage,fuzzing", "--max-examples", str(MAX_EXAMPLES),
        "--seed", "1", "--workers", "1", "--no-shrink", "--request-timeout", "30",
        "--suppress-health-check", "all", "--no-color",
        "-H", f"Authorization: Bearer {fuzz_hub.tokens['admin']}",
        # logout would revoke this token and leave every later operation a 401
        # (tests/api/test_token_revocation.py covers it)
        "--exclude-operation-id", "logout",
    ]
    env = dict(os.environ, SCHEMATHESIS_HOOKS="")
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=400, env=env,
                            cwd=tmp_path)
    assert result.returncode == 0, result.stdout[-8000:] + result.stderr[-2000:]
    # The store is still whole after the fuzzing.
    with fuzz_hub.app.state.store.engine.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA integrity_check").scalar() == "ok"
