"""Shared fixtures of the solver validation tests.

The tests run on Warp's CPU device by default; FILLSIM_SOLVER_DEVICE=cuda runs them on a GPU.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

warp = pytest.importorskip("warp")
warp.config.quiet = True


@pytest.fixture(scope="session")
def device() -> str:
    return os.environ.get("FILLSIM_SOLVER_DEVICE", "cpu")


@pytest.fixture(scope="session")
def agree_to_rounding():
    """Checks two runs of the same scene whose sums were taken in another order."""
    return _agree_to_rounding


def _agree_to_rounding(serial, other, h) -> None:
    # Same physics, sums in another order. After one step (an epoch: every particle walks
    # the grid) the states agree to float rounding; later, to a small drift.
    end = serial[-1]
    first_s, first_t = serial[0], other[0]
    assert np.abs(first_s.positions - first_t.positions).max() <= 1e-6 * h
    assert np.array_equal(first_s.bonded, first_t.bonded)
    assert np.array_equal(first_s.touching_wall, first_t.touching_wall)
    fs, ft = np.asarray(first_s.tool_force), np.asarray(first_t.tool_force)
    assert np.linalg.norm(fs - ft) <= 1e-3 * np.linalg.norm(fs) + 1e-9
    end_t = other[-1]
    assert np.abs(end.positions - end_t.positions).max() <= 1e-2 * h
    assert np.mean(end.bonded != end_t.bonded) <= 0.01
    fe, fte = np.asarray(end.tool_force), np.asarray(end_t.tool_force)
    assert np.linalg.norm(fe - fte) <= 0.05 * np.linalg.norm(fe)
