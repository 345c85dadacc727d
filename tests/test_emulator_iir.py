"""The emulator's IIR filters equal scipy.signal.lfilter bit for bit (the emulated logs in
logs/ were made with scipy's, and must stay byte-identical)."""

import math

import numpy as np
import pytest
from scipy.signal import lfilter as scipy_lfilter

from yawtune.emulator._iir import lfilter


def _bits(a):
    return np.ascontiguousarray(a).view(np.int64)


@pytest.mark.parametrize("n", [1, 2, 7, 3001])
def test_every_filter_the_emulator_uses_equals_scipy(n):
    rng = np.random.default_rng(n)
    a = math.exp(-0.01 / 0.7)
    cases = [  # the emulator's four filters, and a third-order one with a[0] ≠ 1
        ([1.0], [1.0, -a], rng.standard_normal(n), [a * 0.3]),                    # ou_process
        ([1.0 - a], [1.0, -a], rng.standard_normal((n, 3)), None),                # gyro noise
        ([1.0], [1.0, -a], rng.standard_normal((n, 3)), (a * rng.standard_normal(3))[None, :]),
        ([(1 - a) ** 2], [1.0, -2 * a, a * a], rng.standard_normal(n), None),     # smooth wobble
        ([0.3, 0.2, 0.1], [2.0, -0.5, 0.1, 0.05], rng.standard_normal((n, 2)), None),
    ]
    for b, den, x, zi in cases:
        want = scipy_lfilter(b, den, x, axis=0, zi=zi)
        want = want[0] if zi is not None else want
        got = lfilter(b, den, x, zi)
        assert got.shape == x.shape
        assert np.array_equal(_bits(got), _bits(want)), (b, den, x.shape)


def test_a_one_pole_filter_follows_its_recursion():
    # y[i] = b0·x[i] + a·y[i−1]: an impulse decays as a^i
    y = lfilter([1.0], [1.0, -0.5], np.r_[1.0, np.zeros(4)])
    assert y.tolist() == [1.0, 0.5, 0.25, 0.125, 0.0625]


def test_a_filter_without_a_pole_is_refused():
    with pytest.raises(ValueError, match="at least two"):
        lfilter([1.0], [1.0], np.ones(3))
