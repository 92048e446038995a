"""Helpers shared by the solver tests."""

from __future__ import annotations

import time


def hold_back_partner_threads(solver, seconds: float) -> None:
    """Every host thread of the solver's steps but the first starts its launch this much
    later (a core busy with other work)."""
    parallel = solver._parallel

    def late(launches: list):
        return parallel([launches[0]] + [
            lambda launch=launch: (time.sleep(seconds), launch()) for launch in launches[1:]])

    solver._parallel = late
