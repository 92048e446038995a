"""Migration 0004 (feedback) upgrades a database in use without losing rows, and feedback
follows its attempt and outlives its author."""

from __future__ import annotations

import sqlalchemy as sa
from alembic import command
from fillsim.server.store import exercises as exercise_queries
from fillsim.server.store import feedback as feedback_queries
from fillsim.server.store.engine import alembic_config, current_revision, make_engine, migrate


def _rows_of_0003(conn: sa.Connection) -> int:
    exercise_queries.sync_builtin(conn)
    ex_id = exercise_queries.by_name(conn, "box_practice").id
    for name, role in (("sam", "student"), ("kim", "tutor")):
        conn.exec_driver_sql(
            "INSERT INTO users (username, full_name, role, password_hash, is_active, "
            f"created_at) VALUES ('{name}', '', '{role}', 'hash', 1, 1.0)")
    conn.exec_driver_sql(
        "INSERT INTO attempts (session_id, student_id, exercise_id, worker_id, status, "
        f"started_at, end_reason) VALUES ('s-old', 1, {ex_id}, 'w', 'ended', 2.0, '')")
    return 1


def test_upgrade_from_0003_keeps_attempts_and_takes_feedback(tmp_path):
    engine = make_engine(tmp_path / "db.sqlite3")
    migrate(engine, "0003")
    with engine.begin() as conn:
        attempt_id = _rows_of_0003(conn)
    migrate(engine, "0004")
    assert current_revision(engine) == "0004"
    with engine.begin() as conn:
        assert conn.exec_driver_sql("SELECT session_id, status FROM attempts").all() == [
            ("s-old", "ended")]
        conn.exec_driver_sql(
            "INSERT INTO feedback (attempt_id, author_id, text, created_at) "
            f"VALUES ({attempt_id}, 2, 'Condense the second layer harder.', 3.0)")
        assert conn.exec_driver_sql("SELECT count(*) FROM feedback").scalar() == 1
    with engine.connect() as conn:  # and back: the attempts stay, the feedback table goes
        command.downgrade(alembic_config(conn), "0003")
        conn.commit()
    assert "feedback" not in sa.inspect(engine).get_table_names()
    with engine.connect() as conn:
        assert conn.exec_driver_sql("SELECT session_id FROM attempts").all() == [("s-old",)]


def test_feedback_outlives_its_author_and_goes_with_its_attempt(tmp_path):
    engine = make_engine(tmp_path / "db.sqlite3")
    migrate(engine)
    with engine.begin() as conn:
        attempt_id = _rows_of_0003(conn)
        note = feedback_queries.add(conn, attempt_id, 2, "Good adaptation at the margins.")
        conn.exec_driver_sql("DELETE FROM users WHERE username = 'kim'")
        kept = feedback_queries.by_id(conn, note)
        assert (kept.text, kept.author_id, kept.author_username) == (
            "Good adaptation at the margins.", None, None)
        conn.exec_driver_sql("DELETE FROM attempts WHERE id = 1")
        assert feedback_queries.by_id(conn, note) is None


def test_upgrade_to_0005_keeps_notes_as_new_to_their_students(tmp_path):
    engine = make_engine(tmp_path / "db.sqlite3")
    migrate(engine, "0004")
    with engine.begin() as conn:
        attempt_id = _rows_of_0003(conn)
        conn.exec_driver_sql(
            "INSERT INTO feedback (attempt_id, author_id, text, created_at, edited_at) "
            f"VALUES ({attempt_id}, 2, 'Cure each layer.', 3.0, 4.0)")
    migrate(engine)
    assert current_revision(engine) == "0005"
    with engine.begin() as conn:
        (note,) = feedback_queries.of_attempt(conn, attempt_id)
        assert (note.text, note.edited_at, note.read_at) == ("Cure each layer.", 4.0, None)
        assert feedback_queries.counts(conn, [attempt_id]) == {attempt_id: (1, 1)}
        feedback_queries.mark_read(conn, attempt_id)
        assert feedback_queries.counts(conn, [attempt_id]) == {attempt_id: (1, 0)}
    with engine.connect() as conn:  # and back: the note stays, its read time goes
        command.downgrade(alembic_config(conn), "0004")
        conn.commit()
    with engine.connect() as conn:
        assert conn.exec_driver_sql("SELECT text, edited_at FROM feedback").all() == [
            ("Cure each layer.", 4.0)]
        inspector = sa.inspect(conn)
        assert "read_at" not in {c["name"] for c in inspector.get_columns("feedback")}
        # the rebuilt table keeps its ties: the note goes with its attempt, outlives its author
        assert {(fk["referred_table"], fk["options"].get("ondelete"))
                for fk in inspector.get_foreign_keys("feedback")} == {
            ("attempts", "CASCADE"), ("users", "SET NULL")}
