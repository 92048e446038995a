"""`fillsim admin reset-password`: the way back in when a lab's only admin forgot their
password, run on the GPU host against the real SQLite file (the command in a subprocess,
the password on stdin)."""

from __future__ import annotations

from pathlib import Path

import pytest
from fillsim.server.api.security import verify_password
from fillsim.server.store import Store
from fillsim.server.store import users as user_queries
from test_cli_errors import fillsim, refused

FIRST = "first-password-1"
SECOND = "second-password-2"


@pytest.fixture
def data_dir(tmp_path: Path) -> Path:
    proc = fillsim("admin", "create-admin", "--username", "root", "--data-dir", str(tmp_path),
                   stdin=f"{FIRST}\n")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return tmp_path


def _user(data_dir: Path, username: str):
    store = Store.open(data_dir / "fillsim.sqlite3")
    try:
        with store.engine.connect() as conn:
            return user_queries.by_username(conn, username)
    finally:
        store.close()


def test_reset_password_sets_a_new_one_and_ends_older_tokens(data_dir):
    before = _user(data_dir, "root")
    proc = fillsim("admin", "reset-password", "--username", "root", "--data-dir",
                   str(data_dir), stdin=f"{SECOND}\n")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "new password for 'root'" in proc.stdout
    after = _user(data_dir, "root")
    assert verify_password(SECOND, after.password_hash)
    assert not verify_password(FIRST, after.password_hash)
    assert after.token_version == before.token_version + 1


def test_reset_password_can_reactivate(data_dir):
    root_id = _user(data_dir, "root").id
    store = Store.open(data_dir / "fillsim.sqlite3")
    try:
        with store.engine.begin() as conn:
            user_queries.update_user(conn, root_id, is_active=False)
    finally:
        store.close()
    proc = fillsim("admin", "reset-password", "--username", "root", "--data-dir",
                   str(data_dir), stdin=f"{SECOND}\n")
    assert proc.returncode == 0 and "still deactivated" in proc.stdout, proc.stdout
    assert not _user(data_dir, "root").is_active
    proc = fillsim("admin", "reset-password", "--username", "root", "--activate",
                   "--data-dir", str(data_dir), stdin=f"{SECOND}\n")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert _user(data_dir, "root").is_active


def test_reset_password_refuses_bad_input(data_dir):
    refused(fillsim("admin", "reset-password", "--username", "nobody", "--data-dir",
                    str(data_dir), stdin=f"{SECOND}\n"), 1, "no user 'nobody'")
    refused(fillsim("admin", "reset-password", "--username", "root", "--data-dir",
                    str(data_dir), stdin="short\n"), 2, "refused: password")
    assert verify_password(FIRST, _user(data_dir, "root").password_hash)  # unchanged
