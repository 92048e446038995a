"""The `fillsim` command: one entry point, each subcommand imported only when it runs.

Lazy imports keep the thin client free of the GPU stack and the web server.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from fillsim.parent_watch import stop_with_parent

# subcommand -> (module, one-line help); each module defines add_arguments() and run().
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("fillsim.demo", "run server, a simulated student and the web view on this machine"),
    "serve": ("fillsim.server.command", "run the lab server (hub, worker or both)"),
    "client": ("fillsim.client.command", "run the haptic client beside a device"),
    "bench": ("fillsim.server.bench.command", "benchmark the SPH solver"),
    "admin": ("fillsim.server.api.admin_command", "administer users and the database"),
    "schemas": ("fillsim.schemas.command", "regenerate JSON Schema, layouts and test vectors"),
}


def _load(name: str):
    module_name, _ = SUBCOMMANDS[name]
    try:
        return importlib.import_module(module_name)
    except ImportError as exc:
        raise SystemExit(
            f"fillsim {name}: cannot import {module_name} ({exc}). "
            "Is the matching extra installed (pip install 'fillsim[server]')?"
        ) from exc


def main(argv: list[str] | None = None) -> int:
    stop_with_parent()
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(prog="fillsim", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (_, help_text) in SUBCOMMANDS.items():
        sub.add_parser(name, help=help_text, add_help=False)
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in SUBCOMMANDS:
        parser.print_help()
        return 0 if not argv or argv[0] in ("-h", "--help") else 2
    name = argv[0]
    module = _load(name)
    sub_parser = argparse.ArgumentParser(prog=f"fillsim {name}", description=SUBCOMMANDS[name][1])
    module.add_arguments(sub_parser)
    args = sub_parser.parse_args(argv[1:])
    try:
        return int(module.run(args) or 0)
    except OSError as exc:
        # A folder that cannot be made, a file that cannot be read, a port taken: the
        # user's setup, told in one line (a traceback would bury what to fix).
        where = f": {exc.filename}" if exc.filename else ""
        print(f"fillsim {name}: {exc.strerror or exc}{where}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
