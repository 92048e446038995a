"""Migration 0003 (token revocation) upgrades a database in use without losing rows."""

from __future__ import annotations

import sqlalchemy as sa
from alembic import command
from fillsim.server.store import exercises as exercise_queries
from fillsim.server.store import tokens as token_queries
from fillsim.server.store import users as user_queries
from fillsim.server.store.engine import alembic_config, current_revision, make_engine, migrate


def test_upgrade_from_0002_keeps_users_and_attempts(tmp_path):
    engine = make_engine(tmp_path / "db.sqlite3")
    migrate(engine, "0002")
    with engine.begin() as conn:  # rows as the 0002 schema holds them
        exercise_queries.sync_builtin(conn)
        ex_id = exercise_queries.by_name(conn, "box_practice").id
        conn.exec_driver_sql(
            "INSERT INTO users (username, full_name, role, password_hash, is_active, "
            "created_at) VALUES ('sam', 'Sam', 'student', 'hash-1', 1, 1.0)")
        conn.exec_driver_sql(
            "INSERT INTO attempts (session_id, student_id, exercise_id, worker_id, status, "
            f"started_at, end_reason) VALUES ('s-old', 1, {ex_id}, 'w', 'ended', 2.0, '')")
    migrate(engine, "0003")
    assert current_revision(engine) == "0003"
    with engine.begin() as conn:
        sam = user_queries.by_username(conn, "sam")
        assert (sam.full_name, sam.password_hash, sam.token_version) == ("Sam", "hash-1", 0)
        assert conn.exec_driver_sql("SELECT session_id, status FROM attempts").all() == [
            ("s-old", "ended")]
        user_queries.set_password(conn, sam.id, "hash-2")
        assert user_queries.by_id(conn, sam.id).token_version == 1
        token_queries.revoke(conn, "jti-1", sam.id, 4e9)
        assert token_queries.is_revoked(conn, "jti-1")
    with engine.connect() as conn:  # and back: the users stay, the denylist goes
        command.downgrade(alembic_config(conn), "0002")
        conn.commit()
    assert "revoked_tokens" not in sa.inspect(engine).get_table_names()
    with engine.connect() as conn:
        assert conn.exec_driver_sql("SELECT username, password_hash FROM users").all() == [
            ("sam", "hash-2")]


def test_revoke_forgets_expired_tokens(tmp_path):
    engine = make_engine(tmp_path / "db.sqlite3")
    migrate(engine)
    with engine.begin() as conn:
        uid = user_queries.create_user(conn, "sam", "hash", "student")
        token_queries.revoke(conn, "gone", uid, 1.0)  # expired already: nothing to keep
        token_queries.revoke(conn, "kept", uid, 4e9)
        token_queries.revoke(conn, "kept", uid, 4e9)  # twice: no duplicate-key error
        rows = conn.exec_driver_sql("SELECT jti FROM revoked_tokens").all()
    assert rows == [("kept",)]
