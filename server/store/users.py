"""Queries on users, cohorts and their membership (who may see whom)."""

from __future__ import annotations

import time

import sqlalchemy as sa
from fillsim.server.store.tables import cohort_members, cohorts, users


def create_user(
    conn: sa.Connection, username: str, password_hash: str, role: str, full_name: str = ""
) -> int:
    result = conn.execute(
        users.insert().values(
            username=username, password_hash=password_hash, role=role,
            full_name=full_name, created_at=time.time(),
        )
    )
    return int(result.inserted_primary_key[0])


def by_username(conn: sa.Connection, username: str) -> sa.Row | None:
    return conn.execute(sa.select(users).where(users.c.username == username)).first()


def by_id(conn: sa.Connection, user_id: int) -> sa.Row | None:
    return conn.execute(sa.select(users).where(users.c.id == user_id)).first()


def set_password(conn: sa.Connection, user_id: int, password_hash: str) -> None:
    """A new password; every access token issued before it is refused from now on."""
    conn.execute(users.update().where(users.c.id == user_id).values(
        password_hash=password_hash, token_version=users.c.token_version + 1))


def update_user(conn: sa.Connection, user_id: int, full_name: str | None = None,
                is_active: bool | None = None) -> None:
    """Rename or (de)activate an account. Deactivating also refuses every access token
    issued before it, so reactivating later does not revive them; attempts stay."""
    values: dict = {}
    if full_name is not None:
        values["full_name"] = full_name
    if is_active is not None:
        values["is_active"] = is_active
        if not is_active:
            values["token_version"] = users.c.token_version + 1
    if values:
        conn.execute(users.update().where(users.c.id == user_id).values(**values))


def count_admins(conn: sa.Connection) -> int:
    return int(conn.execute(
        sa.select(sa.func.count()).select_from(users).where(users.c.role == "admin")
    ).scalar_one())


def cohort_ids_of(conn: sa.Connection, user_id: int) -> list[int]:
    rows = conn.execute(
        sa.select(cohort_members.c.cohort_id).where(cohort_members.c.user_id == user_id)
    )
    return [r[0] for r in rows]


def student_ids_in(cohort_ids) -> sa.Select:
    """Ids of the students (not the tutors) of these cohorts: a list of ids or a subquery."""
    return (
        sa.select(cohort_members.c.user_id)
        .join(users, users.c.id == cohort_members.c.user_id)
        .where(cohort_members.c.cohort_id.in_(cohort_ids), users.c.role == "student")
    )


def students_of_tutor(conn: sa.Connection, tutor_id: int) -> sa.Select:
    """Ids of the students in any cohort the tutor belongs to (a subquery)."""
    mine = sa.select(cohort_members.c.cohort_id).where(cohort_members.c.user_id == tutor_id)
    return student_ids_in(mine)


def tutor_sees_student(conn: sa.Connection, tutor_id: int, student_id: int) -> bool:
    query = students_of_tutor(conn, tutor_id).where(cohort_members.c.user_id == student_id)
    return conn.execute(query.limit(1)).first() is not None


def create_cohort(conn: sa.Connection, name: str, lab: str) -> int:
    result = conn.execute(cohorts.insert().values(name=name, lab=lab, created_at=time.time()))
    return int(result.inserted_primary_key[0])


def rename_cohort(conn: sa.Connection, cohort_id: int, name: str) -> None:
    conn.execute(cohorts.update().where(cohorts.c.id == cohort_id).values(name=name))


def delete_cohort(conn: sa.Connection, cohort_id: int) -> None:
    """The cohort, its memberships and its assignments (foreign keys cascade); attempts
    belong to students and stay."""
    conn.execute(cohorts.delete().where(cohorts.c.id == cohort_id))


def cohort_by_id(conn: sa.Connection, cohort_id: int) -> sa.Row | None:
    return conn.execute(sa.select(cohorts).where(cohorts.c.id == cohort_id)).first()


def is_member(conn: sa.Connection, cohort_id: int, user_id: int) -> bool:
    row = conn.execute(
        sa.select(cohort_members.c.user_id).where(
            cohort_members.c.cohort_id == cohort_id, cohort_members.c.user_id == user_id
        )
    ).first()
    return row is not None


def add_member(conn: sa.Connection, cohort_id: int, user_id: int) -> None:
    if not is_member(conn, cohort_id, user_id):
        conn.execute(
            cohort_members.insert().values(
                cohort_id=cohort_id, user_id=user_id, added_at=time.time()
            )
        )


def remove_member(conn: sa.Connection, cohort_id: int, user_id: int) -> bool:
    result = conn.execute(
        cohort_members.delete().where(
            cohort_members.c.cohort_id == cohort_id, cohort_members.c.user_id == user_id
        )
    )
    return bool(result.rowcount)


def members(conn: sa.Connection, cohort_id: int) -> list[sa.Row]:
    return list(conn.execute(
        sa.select(users)
        .join(cohort_members, cohort_members.c.user_id == users.c.id)
        .where(cohort_members.c.cohort_id == cohort_id)
        .order_by(users.c.role, users.c.username)
    ))
