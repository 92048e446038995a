"""Migrations from an empty file, WAL and the per-connection pragmas, crash recovery."""

from __future__ import annotations

import sqlite3

import sqlalchemy as sa
from alembic import command
from fillsim.server.store import Store
from fillsim.server.store import attempts as attempt_queries
from fillsim.server.store import exercises as exercise_queries
from fillsim.server.store import users as user_queries
from fillsim.server.store.engine import alembic_config, current_revision, make_engine, migrate
from fillsim.server.store.tables import metadata

TABLES = {"users", "cohorts", "cohort_members", "exercises", "assignments", "attempts",
          "scores", "score_values", "samples", "events", "feedback"}


def test_upgrade_from_empty_then_again(tmp_path):
    engine = make_engine(tmp_path / "db.sqlite3")
    migrate(engine)
    migrate(engine)  # idempotent
    assert current_revision(engine) == "0005"
    names = set(sa.inspect(engine).get_table_names())
    assert TABLES <= names and "alembic_version" in names


def test_migrations_match_the_tables(tmp_path):
    """The schema alembic builds is the one tables.py declares (no pending autogenerate)."""
    from alembic.autogenerate import compare_metadata
    from alembic.migration import MigrationContext

    engine = make_engine(tmp_path / "db.sqlite3")
    migrate(engine)
    with engine.connect() as conn:
        diff = compare_metadata(MigrationContext.configure(conn), metadata)
    assert diff == []


def test_downgrade_to_base_and_back(tmp_path):
    engine = make_engine(tmp_path / "db.sqlite3")
    migrate(engine)
    with engine.connect() as conn:
        command.downgrade(alembic_config(conn), "base")
        conn.commit()
    assert not TABLES & set(sa.inspect(engine).get_table_names())
    migrate(engine)
    assert TABLES <= set(sa.inspect(engine).get_table_names())


def test_wal_and_pragmas(tmp_path):
    path = tmp_path / "db.sqlite3"
    engine = make_engine(path)
    migrate(engine)
    with engine.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert conn.exec_driver_sql("PRAGMA synchronous").scalar() == 1  # NORMAL
        assert conn.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
    raw = sqlite3.connect(path)  # WAL is a property of the file, seen by any reader
    assert raw.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    raw.close()


def test_foreign_keys_enforced(tmp_path):
    engine = make_engine(tmp_path / "db.sqlite3")
    migrate(engine)
    with engine.begin() as conn:
        try:
            attempt_queries.create(conn, "sess-x", 12345, 1, None)
        except sa.exc.IntegrityError:
            conn.rollback()
        else:
            raise AssertionError("an attempt of a missing user was stored")


def test_open_marks_live_attempts_interrupted(tmp_path):
    path = tmp_path / "db.sqlite3"
    store = Store.open(path)
    with store.engine.begin() as conn:
        uid = user_queries.create_user(conn, "sam", "hash", "student")
        ex = exercise_queries.by_name(conn, "box_practice")
        live = attempt_queries.create(conn, "live-1", uid, ex.id, "w")
        done = attempt_queries.create(conn, "done-1", uid, ex.id, "w")
        attempt_queries.finish(conn, done, "ended", "", {"overall": 0.8}, 1.0)
    store.writer.close()
    store.engine.dispose()  # as if the process died here
    store = Store.open(path)
    with store.engine.connect() as conn:
        rows = dict(conn.exec_driver_sql("SELECT id, status FROM attempts").all())
        assert rows == {live: "interrupted", done: "ended"}
        assert attempt_queries.scores_of(conn, done).overall == 0.8
    store.close()
