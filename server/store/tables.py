"""SQLAlchemy Core tables of the lab database (the schema alembic migrates to).

Times are UTC seconds since the epoch (REAL) for wall clock, simulated seconds for `t`.
"""

from __future__ import annotations

import sqlalchemy as sa

metadata = sa.MetaData(
    naming_convention={
        "ix": "ix_%(column_0_label)s",
        "uq": "uq_%(table_name)s_%(column_0_name)s",
        "ck": "ck_%(table_name)s_%(constraint_name)s",
        "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
        "pk": "pk_%(table_name)s",
    }
)

ROLES = ("student", "tutor", "admin")
ATTEMPT_STATUSES = ("running", "paused", "ended", "idle_ended", "interrupted", "failed")

users = sa.Table(
    "users",
    metadata,
    sa.Column("id", sa.Integer, primary_key=True),
    sa.Column("username", sa.String(64), nullable=False, unique=True),
    sa.Column("full_name", sa.String(200), nullable=False, server_default=""),
    sa.Column("role", sa.String(16), nullable=False),
    sa.Column("password_hash", sa.String(255), nullable=False),  # Argon2 (pwdlib)
    sa.Column("is_active", sa.Boolean, nullable=False, server_default=sa.true()),
    sa.Column("created_at", sa.Float, nullable=False),
    # Bumped by a password change: access tokens carry the version they were issued at,
    # and one of an older version is refused.
    sa.Column("token_version", sa.Integer, nullable=False, server_default="0"),
    sa.CheckConstraint("role IN ('student', 'tutor', 'admin')", name="role"),
)

# Access tokens given up before their expiry (logout), by their jti claim; a row can go
# once expires_at has passed, as the token is refused for its age from then on.
revoked_tokens = sa.Table(
    "revoked_tokens",
    metadata,
    sa.Column("jti", sa.String(64), primary_key=True),
    sa.Column("user_id", sa.ForeignKey("users.id", ondelete="CASCADE"), nullable=False),
    sa.Column("expires_at", sa.Float, nullable=False),
    sa.Index("ix_revoked_tokens_expires_at", "expires_at"),
)

cohorts = sa.Table(
    "cohorts",
    metadata,
    sa.Column("id", sa.Integer, primary_key=True),
    sa.Column("name", sa.String(100), nullable=False, unique=True),
    sa.Column("lab", sa.String(64), nullable=False),
    sa.Column("created_at", sa.Float, nullable=False),
)

cohort_members = sa.Table(
    "cohort_members",
    metadata,
    sa.Column("cohort_id", sa.ForeignKey("cohorts.id", ondelete="CASCADE"), primary_key=True),
    sa.Column("user_id", sa.ForeignKey("users.id", ondelete="CASCADE"), primary_key=True),
    sa.Column("added_at", sa.Float, nullable=False),
    sa.Index("ix_cohort_members_user", "user_id"),
)

exercises = sa.Table(
    "exercises",
    metadata,
    sa.Column("id", sa.Integer, primary_key=True),
    sa.Column("name", sa.String(64), nullable=False, unique=True),
    sa.Column("title", sa.String(200), nullable=False),
    sa.Column("description", sa.Text, nullable=False, server_default=""),
    sa.Column("material", sa.String(64), nullable=False, server_default=""),
    sa.Column("time_limit_s", sa.Float, nullable=True),
    sa.Column("available", sa.Boolean, nullable=False, server_default=sa.true()),
)

assignments = sa.Table(
    "assignments",
    metadata,
    sa.Column("id", sa.Integer, primary_key=True),
    sa.Column("exercise_id", sa.ForeignKey("exercises.id", ondelete="CASCADE"), nullable=False),
    sa.Column("cohort_id", sa.ForeignKey("cohorts.id", ondelete="CASCADE"), nullable=False),
    sa.Column("created_by", sa.ForeignKey("users.id", ondelete="SET NULL"), nullable=True),
    sa.Column("created_at", sa.Float, nullable=False),
    sa.Column("due_at", sa.Float, nullable=True),
    sa.UniqueConstraint("exercise_id", "cohort_id", name="uq_assignment_exercise_cohort"),
)

attempts = sa.Table(
    "attempts",
    metadata,
    sa.Column("id", sa.Integer, primary_key=True),
    sa.Column("session_id", sa.String(64), nullable=False, unique=True),
    sa.Column("student_id", sa.ForeignKey("users.id", ondelete="CASCADE"), nullable=False),
    sa.Column("exercise_id", sa.ForeignKey("exercises.id"), nullable=False),
    sa.Column("worker_id", sa.String(64), nullable=True),
    sa.Column("status", sa.String(16), nullable=False),
    sa.Column("started_at", sa.Float, nullable=False),
    sa.Column("ended_at", sa.Float, nullable=True),
    sa.Column("end_reason", sa.String(200), nullable=False, server_default=""),
    sa.CheckConstraint(
        "status IN ('running', 'paused', 'ended', 'idle_ended', 'interrupted', 'failed')",
        name="status",
    ),
    sa.Index("ix_attempts_student_started", "student_id", "started_at"),
    sa.Index("ix_attempts_status", "status"),
)

scores = sa.Table(
    "scores",
    metadata,
    sa.Column("attempt_id", sa.ForeignKey("attempts.id", ondelete="CASCADE"), primary_key=True),
    sa.Column("data", sa.JSON, nullable=False),  # the whole Scores model as JSON
    # The main numbers as columns, for sorting and distributions without JSON parsing.
    sa.Column("overall", sa.Float, nullable=True),
    sa.Column("fill", sa.Float, nullable=True),
    sa.Column("voids", sa.Float, nullable=True),
    sa.Column("overfill", sa.Float, nullable=True),
    sa.Column("max_force", sa.Float, nullable=True),
    sa.Column("recorded_at", sa.Float, nullable=False),
    sa.Column("band", sa.String(16), nullable=True),  # overall pass/repair/fail (0002)
)

score_values = sa.Table(
    "score_values",
    metadata,
    sa.Column("attempt_id", sa.ForeignKey("attempts.id", ondelete="CASCADE"), primary_key=True),
    sa.Column("name", sa.String(64), primary_key=True),
    sa.Column("value", sa.Float, nullable=False),
    sa.Index("ix_score_values_name", "name"),
)

samples = sa.Table(
    "samples",
    metadata,
    sa.Column("attempt_id", sa.ForeignKey("attempts.id", ondelete="CASCADE"), nullable=False),
    sa.Column("t", sa.Float, nullable=False),  # s of simulated time, 100 Hz
    sa.Column("px", sa.Float, nullable=False),
    sa.Column("py", sa.Float, nullable=False),
    sa.Column("pz", sa.Float, nullable=False),
    sa.Column("qx", sa.Float, nullable=False),
    sa.Column("qy", sa.Float, nullable=False),
    sa.Column("qz", sa.Float, nullable=False),
    sa.Column("qw", sa.Float, nullable=False),
    sa.Column("fx", sa.Float, nullable=False),
    sa.Column("fy", sa.Float, nullable=False),
    sa.Column("fz", sa.Float, nullable=False),
    sa.Index("ix_samples_attempt_t", "attempt_id", "t"),
)

events = sa.Table(
    "events",
    metadata,
    sa.Column("id", sa.Integer, primary_key=True),
    sa.Column("attempt_id", sa.ForeignKey("attempts.id", ondelete="CASCADE"), nullable=False),
    sa.Column("t", sa.Float, nullable=False),
    sa.Column("kind", sa.String(32), nullable=False),
    sa.Column("data", sa.JSON, nullable=False),
    sa.Column("wall_time", sa.Float, nullable=False),
    sa.Index("ix_events_attempt_t", "attempt_id", "t"),
)

# A tutor's written feedback on an attempt, read by its student in the progress report.
# The author may leave the lab (SET NULL): the feedback stays with the attempt.
feedback = sa.Table(
    "feedback",
    metadata,
    sa.Column("id", sa.Integer, primary_key=True),
    sa.Column("attempt_id", sa.ForeignKey("attempts.id", ondelete="CASCADE"), nullable=False),
    sa.Column("author_id", sa.ForeignKey("users.id", ondelete="SET NULL"), nullable=True),
    sa.Column("text", sa.Text, nullable=False),
    sa.Column("created_at", sa.Float, nullable=False),
    sa.Column("edited_at", sa.Float, nullable=True),  # its author's last correction
    # when the attempt's student opened it; None: new to them (never opened, or corrected
    # since)
    sa.Column("read_at", sa.Float, nullable=True),
    sa.Index("ix_feedback_attempt_created", "attempt_id", "created_at"),
)
