"""Rounded time stamps (yawtune/io/timestamps.py): repeats spread evenly, a stamp more than
one step back left for the log's checks to refuse."""

from __future__ import annotations

import numpy as np

from yawtune.io.timestamps import spread_repeats


def test_a_repeat_is_spread_between_its_neighbours():
    t = np.array([0.0, 0.01, 0.02, 0.02, 0.04, 0.05])
    out, moved, first = spread_repeats(t)
    assert (moved, first) == (1, 3)
    np.testing.assert_allclose(out, [0.0, 0.01, 0.02, 0.03, 0.04, 0.05])
    assert t[3] == 0.02  # the input is not modified


def test_a_run_of_repeats_and_a_stamp_a_little_behind():
    t = np.array([0.0, 0.01, 0.01, 0.01, 0.04, 0.05, 0.045, 0.06])
    out, moved, first = spread_repeats(t)
    assert (moved, first) == (3, 2)
    np.testing.assert_allclose(out, [0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.055, 0.06])
    assert (np.diff(out) > 0).all()


def test_a_repeat_at_the_end_goes_one_median_step_on():
    out, moved, first = spread_repeats(np.array([0.0, 0.01, 0.02, 0.02]))
    assert (moved, first) == (1, 3)
    np.testing.assert_allclose(out, [0.0, 0.01, 0.02, 0.03])


def test_time_more_than_a_step_back_is_left_alone():
    t = np.array([0.0, 0.01, 0.02, 0.005, 0.03])
    out, moved, first = spread_repeats(t)
    assert (moved, first) == (0, -1) and out is t


def test_ten_ms_stamps_at_90_hz():
    # a 90 Hz clock written to 10 ms, with jitter: every repeat spread, order kept
    rng = np.random.default_rng(4)
    true = np.cumsum(np.full(900, 1 / 90) + rng.normal(0, 1e-3, 900))
    t = np.round(true, 2)
    out, moved, first = spread_repeats(t)
    assert moved == int((np.diff(t) <= 0).sum()) > 0
    assert (np.diff(out) > 0).all()
    assert np.abs(out - true).max() < 0.02
