"""`fillsim admin`: create the first admin (and more) without any default password, and
give an account a new password on the GPU host itself (the way back in for a lab whose
only admin forgot theirs).

The password comes from stdin when it is not a terminal (`echo pw | fillsim admin ...`),
else from a prompt asked twice; it is never an argument, so it stays out of shell history
and process lists.
"""

from __future__ import annotations

import argparse
import getpass
import sys

from fillsim.server.settings import Settings

MIN_PASSWORD = 8


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    create = sub.add_parser("create-admin", help="create an admin user")
    create.add_argument("--username", required=True)
    create.add_argument("--full-name", default="")
    create.add_argument("--data-dir", default=None, help="folder of the database")
    reset = sub.add_parser("reset-password", help="give an account a new password")
    reset.add_argument("--username", required=True)
    reset.add_argument("--activate", action="store_true",
                       help="also reactivate the account if it was deactivated")
    reset.add_argument("--data-dir", default=None, help="folder of the database")
    migrate = sub.add_parser("migrate", help="bring the database to the latest schema")
    migrate.add_argument("--data-dir", default=None)


def _read_password() -> str:
    if not sys.stdin.isatty():
        return sys.stdin.readline().rstrip("\r\n")
    first = getpass.getpass("password: ")
    if getpass.getpass("again: ") != first:
        raise SystemExit("the passwords differ")
    return first


def _valid_password(password: str) -> str | None:
    """The reason a new password is refused (the API's rules), or None."""
    from fillsim.schemas.api import PasswordReset
    from pydantic import ValidationError

    try:
        PasswordReset(new_password=password)
    except ValidationError as exc:
        return exc.errors()[0]["msg"]
    return None


def _reset_password(store, username: str, activate: bool) -> int:
    from fillsim.server.api.security import hash_password
    from fillsim.server.store import users as user_queries

    with store.engine.connect() as conn:
        user = user_queries.by_username(conn, username)
    if user is None:
        print(f"no user {username!r}", file=sys.stderr)
        return 1
    password = _read_password()
    reason = _valid_password(password)
    if reason is not None:
        print(f"refused: password: {reason}", file=sys.stderr)
        return 2
    with store.engine.begin() as conn:
        user_queries.set_password(conn, user.id, hash_password(password))
        if activate:
            user_queries.update_user(conn, user.id, is_active=True)
    state = "active" if activate or user.is_active else "still deactivated (--activate)"
    print(f"new password for {username!r} ({user.role}, {state}); "
          "its earlier logins are refused from now on")
    return 0


def run(args: argparse.Namespace) -> int:
    from fillsim.schemas.api import UserCreate
    from fillsim.server.api.security import hash_password
    from fillsim.server.store import Store
    from fillsim.server.store import users as user_queries

    overrides = {"data_dir": args.data_dir} if args.data_dir else {}
    settings = Settings(**overrides)
    store = Store.open(settings.db_path)
    try:
        if args.action == "migrate":
            print(f"database {settings.db_path} is at the latest schema")
            return 0
        if args.action == "reset-password":
            return _reset_password(store, args.username, args.activate)
        password = _read_password()
        try:
            body = UserCreate(username=args.username, password=password,
                              full_name=args.full_name, role="admin")
        except ValueError as exc:
            print(f"refused: {exc.errors()[0]['loc'][-1]}: {exc.errors()[0]['msg']}",
                  file=sys.stderr)
            return 2
        with store.engine.begin() as conn:
            if user_queries.by_username(conn, body.username) is not None:
                print(f"user {body.username!r} exists", file=sys.stderr)
                return 1
            user_id = user_queries.create_user(conn, body.username,
                                               hash_password(body.password), "admin",
                                               body.full_name)
        print(f"admin {body.username!r} created (id {user_id}) in {settings.db_path}")
        return 0
    finally:
        store.close()
