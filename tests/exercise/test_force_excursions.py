"""Excessive-force excursions: hysteresis and the 10 ms means both counts are made on."""

from __future__ import annotations

import numpy as np
import pytest
from fillsim.server.exercise.force_excursions import (
    CONTROL_SAMPLES,
    RELEASE_SHARE,
    ExcursionCounter,
    count_excursions,
    window_means,
)


def up(*magnitudes):
    return [(0.0, 0.0, m) for m in magnitudes]


def test_an_excursion_ends_only_below_the_release_share():
    limit = 2.0
    just_under = RELEASE_SHARE * limit + 0.01
    run = up(0, 2.5, just_under, 2.5, just_under, 2.5, 0)
    assert count_excursions(run, limit, samples=1) == 1
    assert count_excursions(up(0, 2.5, RELEASE_SHARE * limit - 0.01, 2.5, 0), limit,
                            samples=1) == 2
    assert count_excursions(up(*[limit] * 5), limit, samples=1) == 0  # at it is not over it


def test_a_jolt_shorter_than_the_control_window_is_not_a_press():
    # 10 ms samples at 1 N against a 1.5 N limit: a 10 ms jolt to 2.5 N lifts the 50 ms
    # trailing mean to 1.3 N (not counted), a 20 ms one to 1.6 N (counted).
    assert CONTROL_SAMPLES == 5
    assert count_excursions(up(1, 1, 1, 1, 2.5, 1, 1, 1, 1), 1.5) == 0
    assert count_excursions(up(1, 1, 1, 2.5, 2.5, 1, 1, 1, 1), 1.5) == 1
    # a sustained 100 ms press over the limit, one excursion; lateral jitter that cancels
    # over 50 ms is not force the student applies
    assert count_excursions(up(*[2.0] * 10, 0, 0, 0, 0, 0), 1.5) == 1
    jitter = [(2.0 * (-1) ** k, 0.0, 0.5) for k in range(20)]
    assert count_excursions(jitter, 1.5, samples=1) == 1 and count_excursions(jitter, 1.5) == 0


def test_counter_says_which_sample_started_an_excursion_and_resets():
    c = ExcursionCounter(samples=1)
    started = [c.update(f, 1.0) for f in up(0.5, 1.2, 1.3, 0.1, 1.4)]
    assert started == [False, True, False, False, True] and c.count == 2
    assert c.magnitude == pytest.approx(1.4)
    five = ExcursionCounter()  # the trailing mean over 5 samples, zeros before the first
    five.update((0.0, 0.0, 5.0), 10.0)
    np.testing.assert_allclose(five.mean, (0.0, 0.0, 1.0))
    for _ in range(5):
        five.update((1.0, 0.0, 2.0), 10.0)
    np.testing.assert_allclose(five.mean, (1.0, 0.0, 2.0))
    c.reset()
    assert c.count == 0 and not c.over and not c.mean.any()
    assert c.update((0.0, 1.2, 0.0), 1.0)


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
