"""Argument types shared by the subcommands: ports, zenoh endpoints, bounded numbers.

Each refuses a bad value at parse time with a message that says what is accepted, so a
mistyped flag never reaches a socket or the simulation (and never silently wraps, as a
port of 99999 would). Stdlib only: the thin client imports it too.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path

MAX_PORT = 65535
# zenoh's link protocols; those with a host:port address are checked further.
ZENOH_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws", "unixsock-stream", "unixpipe", "serial",
                   "vsock")
HOST_PORT_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws")


def port(allow_zero: bool = False) -> Callable[[str], int]:
    """An argparse type: a TCP/UDP port, 1-65535 (or 0 for 'a free one' if allowed)."""
    lowest = 0 if allow_zero else 1

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = -1
        if not lowest <= value <= MAX_PORT:
            extra = " (0: a free one)" if allow_zero else ""
            raise argparse.ArgumentTypeError(
                f"a port is a whole number {lowest}-{MAX_PORT}{extra}, not {text!r}")
        return value

    return parse


def number(lowest: float | None = None, highest: float | None = None,
           lowest_open: bool = False, what: str = "a number") -> Callable[[str], float]:
    """An argparse type: a finite float within the bounds (None: unbounded on that side);
    `what` names it in the error, e.g. "seconds" -> "expected seconds >= 0, not '-1'"."""
    low_sign = ">" if lowest_open else ">="

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        ok = math.isfinite(value)
        if ok and lowest is not None:
            ok = value > lowest if lowest_open else value >= lowest
        if ok and highest is not None:
            ok = value <= highest
        if not ok:
            bounds = [f"{low_sign} {lowest:g}" if lowest is not None else "",
                      f"<= {highest:g}" if highest is not None else ""]
            limits = " and ".join(b for b in bounds if b)
            raise argparse.ArgumentTypeError(f"expected {what} {limits}, not {text!r}")
        return value

    return parse


def whole_number(lowest: int, highest: int | None = None) -> Callable[[str], int]:
    """An argparse type: an integer >= lowest (and <= highest if given)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = lowest - 1
        if value < lowest or (highest is not None and value > highest):
            upper = f" and <= {highest}" if highest is not None else ""
            raise argparse.ArgumentTypeError(
                f"expected a whole number >= {lowest}{upper}, not {text!r}")
        return value

    return parse


def check_endpoint(text: str, listen: bool = False) -> str:
    """A zenoh endpoint `<protocol>/<address>` with a usable port; ValueError otherwise.

    zenoh itself accepts `tcp/host:99999` or an unknown protocol in its config and fails
    only when it tries the link, which a client reports as a link that never comes up.
    """
    proto, sep, rest = text.partition("/")
    address = rest.split("?", 1)[0].split("#", 1)[0]
    if not sep or not address or proto not in ZENOH_PROTOCOLS:
        raise ValueError(f"a zenoh endpoint is <protocol>/<address>, e.g. tcp/10.0.0.2:7447 "
                         f"(protocols: {', '.join(ZENOH_PROTOCOLS)}), not {text!r}")
    if proto in HOST_PORT_PROTOCOLS:
        host, colon, port_text = address.rpartition(":")
        lowest = 0 if listen else 1
        if not colon or not host or not port_text.isdigit() \
                or not lowest <= int(port_text) <= MAX_PORT:
            raise ValueError(f"a {proto} endpoint is {proto}/<host>:<port> with a port "
                             f"{lowest}-{MAX_PORT}, not {text!r}")
    return text


def endpoint(listen: bool = False) -> Callable[[str], str]:
    """An argparse type for check_endpoint."""

    def parse(text: str) -> str:
        try:
            return check_endpoint(text, listen)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return parse


def zenoh_config_file(text: str) -> str:
    """An argparse type: a zenoh config file that exists (zenoh's own error for a missing
    one names no file, and a client reads it as an unreachable router)."""
    if not Path(text).is_file():
        raise argparse.ArgumentTypeError(f"no zenoh config file at {text!r}")
    return text
