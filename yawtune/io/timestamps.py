"""Time stamps rounded to a coarse clock: the repeats spread evenly (docs/logs.md, "Time
stamps").

An export that rounds its stamps to 10 ms at about 90 Hz writes the same stamp twice now
and then (and, after a late sample, one a little behind the one before). Such a stamp is
no sample out of order: it lies within one median step of the stamps before it. Spread
evenly between its neighbours, the samples keep their order and the filter its step;
refused, the whole file would be lost for a few rounding errors. A stamp more than one
step behind is not rounding, and stays an error (:meth:`yawtune.log.Log.validate`).
"""

from __future__ import annotations

import numpy as np


def spread_repeats(t: np.ndarray) -> tuple[np.ndarray, int, int]:
    """(t repaired, number of stamps moved, row of the first one; -1 when none).

    A stamp is moved when it is not later than every stamp before it but at most one
    median step behind the latest of them; a run of such stamps is spread evenly between
    the stamp before the run and the first later one (after the last sample: the median
    step on). Stamps further behind, NaN and infinite ones are left for the log's checks
    to name. ``t`` is not modified.
    """
    if t.size < 3:
        return t, 0, -1
    dt = np.diff(t)
    if not (dt <= 0).any() or not np.isfinite(t).all():
        return t, 0, -1  # the usual case: increasing (or broken in a way validate names)
    latest = np.maximum.accumulate(t)
    step = float(np.median(dt[dt > 0])) if (dt > 0).any() else 0.0
    behind = latest[:-1] - t[1:]  # how far each stamp is behind the latest before it
    moved = np.flatnonzero((behind >= 0) & (behind <= step)) + 1
    if (behind > step).any() or step == 0.0:
        return t, 0, -1  # time runs backwards: the log's checks refuse it, naming the line
    out = t.copy()
    starts = moved[np.r_[True, np.diff(moved) > 1]]
    ends = moved[np.r_[np.diff(moved) > 1, True]]
    for s, e in zip(starts, ends, strict=True):
        lo = latest[s - 1]
        hi = t[e + 1] if e + 1 < t.size else lo + (e - s + 2) * step
        out[s:e + 1] = lo + (hi - lo) * np.arange(1, e - s + 2) / (e - s + 2)
    return out, int(moved.size), int(moved[0])
