"""Errors of the hub with the HTTP status the API answers them with."""

from __future__ import annotations

from typing import Any


class HubError(Exception):
    status_code = 409

    def __init__(self, detail: str) -> None:
        super().__init__(detail)
        self.detail = detail


class NoWorker(HubError):
    status_code = 503  # nothing to place a session on: try again later


class WorkerFailed(HubError):
    status_code = 503  # the worker refused or did not answer


class NotLive(HubError):
    status_code = 409  # the session has ended (or never ran on this hub)


class StudentBusy(HubError):
    """The student already has a live session (`live`), or one is being started for them
    (`live` None): a student holds at most one simulation slot at a time."""

    status_code = 409

    def __init__(self, detail: str, live: Any = None) -> None:
        super().__init__(detail)
        self.live = live  # the LiveSession holding the slot, once it is placed
