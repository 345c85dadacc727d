"""The emulator's IIR filters (coloured noise, Ornstein–Uhlenbeck drifts, smooth wobble),
bit for bit what ``scipy.signal.lfilter`` gives.

Importing ``scipy.signal`` takes about 2 s (it loads ``scipy.stats`` and parses hundreds
of docstrings), longer than emulating a 300 s log, and every forked emulation worker paid
it again. These filters are one- and two-pole, so the direct form II transposed recursion
of scipy's ``_linear_filter`` is written out here, with its operations in the same order
(coefficients normalised by ``a[0]``, both padded to one length), so that the emulated
logs stay byte-identical to the ones scipy produced.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._aot import compiled


@njit(cache=True)
def _df2t(b, a, x, z, y):
    # scipy's DOUBLE_filt: y = z0 + b0·x; z_k = (z_{k+1} + b_{k+1}·x) − a_{k+1}·y; the
    # last z = b_m·x − a_m·y — the same operations in the same order
    m = b.shape[0]
    for j in range(x.shape[1]):
        for i in range(x.shape[0]):
            xn = x[i, j]
            yn = z[0, j] + b[0] * xn
            for k in range(m - 2):
                z[k, j] = z[k + 1, j] + xn * b[k + 1] - yn * a[k + 1]
            z[m - 2, j] = xn * b[m - 1] - yn * a[m - 1]
            y[i, j] = yn


def lfilter(b, a, x, zi=None) -> np.ndarray:
    """``scipy.signal.lfilter(b, a, x, axis=0, zi=zi)`` for float64 ``x`` of shape (n,) or
    (n, k), filtered along axis 0, with ``len(a) >= 2``; returns y (x's shape) only, not the
    final state. ``zi`` ((max(len(a), len(b)) − 1,) for 1-D ``x``, or broadcastable to
    (order, k)) is the initial state, zeros when None."""
    b = np.array(b, dtype=np.float64)
    a = np.array(a, dtype=np.float64)
    if a.ndim != 1 or b.ndim != 1 or a.shape[0] < 2 or b.shape[0] < 1:
        raise ValueError("lfilter: b must be non-empty and a must have at least two coefficients")
    m = max(a.shape[0], b.shape[0])
    b = np.concatenate([b, np.zeros(m - b.shape[0])]) / a[0]
    a = np.concatenate([a, np.zeros(m - a.shape[0])]) / a[0]
    x = np.asarray(x, dtype=np.float64)
    one_d = x.ndim == 1
    x2 = x.reshape(-1, 1) if one_d else x
    if x2.ndim != 2:
        raise ValueError("lfilter: x must be 1-D or 2-D")
    z = np.zeros((m - 1, x2.shape[1]))
    if zi is not None:
        zi = np.asarray(zi, dtype=np.float64)
        z[:] = zi.reshape(m - 1, -1) if one_d else zi
    y = np.empty(x2.shape)
    compiled(_df2t)(b, a, x2, z, y)  # its ahead-of-time build when installed (yawtune._aot)
    return y[:, 0] if one_d else y
