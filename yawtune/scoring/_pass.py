"""The compiled score pass: the heading error of design §7 and its reductions in one pass
over a run (:func:`score_pass`), shared by :func:`yawtune.scoring.score_heading` (replay's
canonical scores), the optimiser's ``Evaluator`` and the batch kernel of
:mod:`yawtune.filters.batch`, so that every command shows one number for one set.
It imports nothing of yawtune: the scoring layer sits below the filters."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _block_sum(a, lo, n):
    """numpy's leaf of the pairwise sum: sequential below 8, else eight accumulators."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r = np.empty(8)
    for j in range(8):
        r[j] = a[lo + j]
    i = 8
    while i < n - (n % 8):
        for j in range(8):
            r[j] += a[lo + i + j]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True)
def pairwise_sum(a, lo, n):
    """The sum of a[lo:lo + n] added exactly as numpy's ``np.sum``/``np.mean`` add a
    contiguous float64 array (pairwise: blocks of at most 128 with eight accumulators,
    halves above that, the left half rounded down to a multiple of 8), so that the
    compiled scores equal the canonical ones bit for bit. Iterative (an explicit stack),
    since numba's cached recursion is not reliable."""
    if n <= 128:
        return _block_sum(a, lo, n)
    s_lo = np.empty(64, dtype=np.int64)
    s_n = np.empty(64, dtype=np.int64)
    s_stage = np.zeros(64, dtype=np.int64)
    vals = np.empty(64)
    sp = 1
    vp = 0
    s_lo[0] = lo
    s_n[0] = n
    s_stage[0] = 0
    while sp > 0:
        top = sp - 1
        m = s_n[top]
        if m <= 128:
            vals[vp] = _block_sum(a, s_lo[top], m)
            vp += 1
            sp -= 1
            continue
        half = m // 2
        half -= half % 8
        if s_stage[top] == 0:
            s_stage[top] = 1
            s_lo[sp] = s_lo[top]
            s_n[sp] = half
            s_stage[sp] = 0
            sp += 1
        elif s_stage[top] == 1:
            s_stage[top] = 2
            s_lo[sp] = s_lo[top] + half
            s_n[sp] = m - half
            s_stage[sp] = 0
            sp += 1
        else:
            vp -= 1
            right = vals[vp]
            vals[vp - 1] = vals[vp - 1] + right
            sp -= 1
    return vals[0]


@njit(cache=True)
def score_pass(yaw, ready, ref, mask, rate, use_rate, wrap_abs, find_offset, work, t, want_slope):
    """One pass over a run: the heading error of design §7 and its reductions, exactly as
    :func:`yawtune.scoring.score_heading` computes them — which calls this function for
    every continuous reference, so replay, the optimiser's two evaluators, the benchmark
    and the report share one computation.

    The error: np.unwrap of Ψ − R over the scored samples, minus its first value; the
    absolute error with the first value's whole turns removed, or, ``wrap_abs`` (an
    orientation truth), wrapped per sample (the benchmark's heading error). With
    ``find_offset`` (a truth frame not declared north-aligned) the absolute error is
    taken after removing the constant heading offset, the circular mean of Ψ − R over
    the scored samples (docs/logs.md §5); else the offset is 0. Sums of squares are
    pairwise (:func:`pairwise_sum`), as numpy's mean.

    yaw, ref, rate (n,) float64 deg, deg, deg/s; ready, mask (n,) bool. ``yaw`` is the
    run's heading in the reference's frame (:func:`yawtune.scoring.run_heading`); ``ready``
    only counts the samples not ready: every ``mask`` sample is scored, ready or not.
    ``work`` (2, ≥ n) float64 scratch. With
    ``want_slope``, ``t`` (n,) s gives the least-squares slope of e over time (Welford's
    running covariance: no array of the scored errors is kept); else ``t`` may be empty.
    Returns (scored samples, drift deg, sum e² deg², max |e| deg, Σ e·ω, Σ ω²,
    samples not ready from the first ``mask`` sample on, samples from the first ``mask`` sample on,
    sum of the absolute error² deg², slope deg/s or NaN, heading offset deg).
    """
    started = False
    n_started = 0
    n_not_ready = 0
    n = 0
    c = 0.0
    prev = 0.0
    corr = 0.0
    e = 0.0
    mx = 0.0
    lag_num = 0.0
    lag_den = 0.0
    turns = 0.0
    mean_x = 0.0
    mean_e = 0.0
    cov = 0.0
    var_x = 0.0
    t0 = 0.0
    sum_sin = 0.0
    sum_cos = 0.0
    for i in range(yaw.shape[0]):
        # the scored span starts where the reference does, whatever the set (its warm-up,
        # gyro only, is scored as the firmware outputs it): see docs/scoring.md
        if mask[i]:
            started = True
        if not started:
            continue
        n_started += 1
        if not ready[i]:
            n_not_ready += 1
        if not mask[i]:
            continue
        p = yaw[i] - ref[i]
        if n == 0:
            c = p
            turns = 360.0 * np.round(c / 360.0)
        else:
            dd = p - prev
            if abs(dd) >= 180.0:
                ddmod = (dd + 180.0) % 360.0 - 180.0
                if ddmod == -180.0 and dd > 0.0:
                    ddmod = 180.0
                corr += ddmod - dd
        prev = p
        d = p + corr
        e = d - c
        work[0, n] = e * e
        # the absolute error, squared below once the offset is known: wrapped per sample
        # (an orientation truth), else the unwrapped one
        work[1, n] = p if wrap_abs else d
        if find_offset:
            sum_sin += np.sin(np.radians(p))
            sum_cos += np.cos(np.radians(p))
        a = abs(e)
        if a > mx:
            mx = a
        if use_rate:
            lag_num += e * rate[i]
            lag_den += rate[i] * rate[i]
        n += 1
        if want_slope:
            if n == 1:
                t0 = t[i]
            x = t[i] - t0
            dx = x - mean_x
            mean_x += dx / n
            mean_e += (e - mean_e) / n
            cov += dx * (e - mean_e)
            var_x += dx * (x - mean_x)
    offset = np.degrees(np.arctan2(sum_sin, sum_cos)) if find_offset and n > 0 else 0.0
    if not wrap_abs:  # the whole turns of the first sample's error, as its offset-free part has them
        turns = offset + 360.0 * np.round((c - offset) / 360.0)
    for k in range(n):
        if wrap_abs:
            ea = work[1, k] - offset
            ea -= 360.0 * np.floor((ea + 180.0) / 360.0)
        else:
            ea = work[1, k] - turns
        work[1, k] = ea * ea
    s2 = pairwise_sum(work[0], 0, n)
    s2_abs = pairwise_sum(work[1], 0, n)
    slope = cov / var_x if want_slope and var_x > 0.0 else np.nan
    return n, e, s2, mx, lag_num, lag_den, n_not_ready, n_started, s2_abs, slope, offset
