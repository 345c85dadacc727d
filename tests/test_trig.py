"""The polynomial sin/cos/atan2 agree with libm to a couple of units in the last place."""

import numpy as np
from numba import njit

from yawtune.trig import atan2, sincos


@njit(error_model="numpy")
def _sincos_array(x):
    s = np.empty_like(x)
    c = np.empty_like(x)
    for i in range(x.shape[0]):
        s[i], c[i] = sincos(x[i])
    return s, c


@njit(error_model="numpy")
def _atan2_array(y, x):
    out = np.empty_like(x)
    for i in range(x.shape[0]):
        out[i] = atan2(y[i], x[i])
    return out


def test_sincos_accuracy():
    rng = np.random.default_rng(0)
    x = np.r_[rng.uniform(-10, 10, 200_000), np.linspace(-np.pi, np.pi, 10_001), 0.0, -0.0, 1e-300, np.pi / 4]
    s, c = _sincos_array(x)
    assert np.max(np.abs(s - np.sin(x))) <= 2 * np.spacing(1.0)
    assert np.max(np.abs(c - np.cos(x))) <= 2 * np.spacing(1.0)
    assert _sincos_array(np.array([0.0]))[0][0] == 0.0 and _sincos_array(np.array([0.0]))[1][0] == 1.0


def test_atan2_accuracy_and_quadrants():
    rng = np.random.default_rng(1)
    y = np.r_[rng.normal(size=200_000), 0.0, 1.0, -1.0, 0.0, 1.0, -1.0, 1e-300, 5.0, 3.0]
    x = np.r_[rng.normal(size=200_000), 1.0, 0.0, 0.0, -1.0, -1.0, -1.0, 1.0, 1e-300, 3.0]
    a = _atan2_array(y, x)
    ref = np.arctan2(y, x)
    assert np.max(np.abs(a - ref)) <= 4 * np.spacing(np.pi)
    assert a[-1] == np.arctan2(3.0, 3.0)
