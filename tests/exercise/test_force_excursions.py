"""Excessive-force excursions: hysteresis and the 10 ms means both counts are made on."""

from __future__ import annotations

import numpy as np
import pytest
from fillsim.server.exercise.force_excursions import (
    RELEASE_SHARE,
    ExcursionCounter,
    count_excursions,
    window_means,
)


def test_an_excursion_ends_only_below_the_release_share():
    limit = 2.0
    just_under = RELEASE_SHARE * limit + 0.01
    assert count_excursions([0, 2.5, just_under, 2.5, just_under, 2.5, 0], limit) == 1
    assert count_excursions([0, 2.5, RELEASE_SHARE * limit - 0.01, 2.5, 0], limit) == 2
    assert count_excursions([limit] * 5, limit) == 0  # at the limit is not over it


def test_counter_says_which_sample_started_an_excursion_and_resets():
    c = ExcursionCounter()
    started = [c.update(m, 1.0) for m in (0.5, 1.2, 1.3, 0.1, 1.4)]
    assert started == [False, True, False, False, True] and c.count == 2
    c.reset()
    assert c.count == 0 and not c.over and c.update(1.2, 1.0)


def test_window_means_of_a_1_khz_log_and_a_100_hz_log():
    t = np.arange(0, 0.1, 0.001)
    v = np.where(np.arange(100) % 10 == 0, 10.0, 0.0)  # one tick in ten
    tw, mw = window_means(t, v)
    assert len(tw) == 10  # windows of 10 ms from the first sample
    np.testing.assert_allclose(mw, 1.0)  # each holds one spike
    np.testing.assert_allclose(tw, t[9::10])  # stamped with their last sample
    assert np.all(np.diff(tw) > 0)
    t100 = np.arange(0, 1.0, 0.01) + 1e-9 * np.random.default_rng(1).standard_normal(100)
    v100 = np.random.default_rng(2).standard_normal((100, 3))
    tw, mw = window_means(t100, v100)
    np.testing.assert_array_equal(tw, t100)  # one sample per window: unchanged
    np.testing.assert_allclose(mw, v100)


def test_window_means_of_nothing():
    tw, mw = window_means(np.zeros(0), np.zeros((0, 3)))
    assert tw.shape == (0,) and mw.shape == (0, 3)
    with pytest.raises(ValueError):
        window_means(np.zeros(3), np.zeros(4))
