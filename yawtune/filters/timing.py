"""Rate-aware parameters: what ``timing = "seconds"`` means for each
parameter of :class:`~yawtune.filters.params.FilterParams`, and the arithmetic of converting
such a set for a log's sample rate into the samples set the kernels run.

With ``timing = "seconds"`` (P = the period in samples at the log's rate R Hz, rounding
half up; a count that rounds to 0 is an error naming the parameter and the rate):

============ ================ ================ ==================================
parameter    samples          seconds          converted to samples at R Hz
============ ================ ================ ==================================
mean_size    samples          s                round(v·R)
period       samples          s                P = round(v·R)
th_gyro      deg/period       deg/s            v·P/R (per period)
th_norm      G/period         G/s              v·P/R
th_diff      deg/period       deg/s            v·P/R
bias_gain    -/period         1/s              v·P/R (1/s: the inverse time constant)
bias_max     deg/period       deg/s            v·P/R
guard_rate   deg/period       deg/s            v·P/R
ref_gain     -/period         1/s              v·P/R
ref_timeout  periods          s                round(v·R/P) (0 stays 0: never)
alpha_max    -                -                unchanged: a weight per correction, and
trust_step   -/passed test    -/passed test    a correction runs once per period, whose
                                               duration is now fixed in seconds
th_ref_norm  G                G                unchanged: no time in it
th_ref_dip   deg              deg              unchanged
tilt … sum_db                                  unchanged: settings
============ ================ ================ ==================================

``v·P/R`` is computed as ``(v·P)/R``: the thesis presets written in seconds (tab4: th_gyro
5 deg/s, th_norm 1 G/s, th_diff 2 deg/s, mean_size 1 s, period 0.1 s) give at exactly
100 Hz the presets themselves, bit for bit (3 G/s·10/100 is 0.3; 3·(10/100) is not).

This module imports nothing of yawtune but its error type; the catalogue entries it needs
are passed in (``params`` builds its seconds catalogue from :data:`IN_SECONDS`).
"""

from __future__ import annotations

import math
from typing import Any

from ..errors import YawtuneError

TIMINGS = ("samples", "seconds")
#: The sample rate at which a set in samples means what the thesis means: the firmware's
#: SAMPLE_TIME 10 ms (design §2.1). Switching a set's timing keeps its meaning at this rate.
FIRMWARE_RATE_HZ = 100.0

#: How each parameter with a time in its unit is converted from ``timing = "seconds"`` at a
#: log's rate (the table above): "samples" a duration in s
#: → a count of samples, "per_second" a per-second value → per period (v·P/R), "periods"
#: a duration in s → a count of filter periods. Every other parameter is the same in both.
TIMING_RULES: dict[str, str] = {
    "th_gyro": "per_second", "th_norm": "per_second", "th_diff": "per_second",
    "mean_size": "samples", "period": "samples",
    "bias_gain": "per_second", "bias_max": "per_second", "guard_rate": "per_second", "ref_gain": "per_second",
    "ref_timeout": "periods",
}
_POSITIVE = dict(low=0.0, high=math.inf, open_low=True, open_high=True)
_NON_NEGATIVE = dict(low=0.0, high=math.inf, open_high=True)
#: The catalogue entries of a set in seconds that differ from the samples ones: the
#: parameters whose unit has a time in it, with their own valid ranges (a count that rounds
#: to 0 samples, or a gain above 1 per period, is refused at the rate by :func:`changes_at_rate`).
IN_SECONDS: dict[str, dict[str, Any]] = {
    "th_gyro": dict(unit="deg/s"), "th_norm": dict(unit="G/s"), "th_diff": dict(unit="deg/s"),
    "mean_size": dict(unit="s", valid="> 0 … 1000", **_POSITIVE | {"high": 1000.0, "open_high": False},
                      must="a number of seconds > 0 and at most 1000"),
    "period": dict(unit="s", valid="> 0 … 1000", **_POSITIVE | {"high": 1000.0, "open_high": False},
                   must="a number of seconds > 0 and at most 1000"),
    "bias_gain": dict(unit="1/s", valid="> 0", **_POSITIVE, must="a finite number > 0 (1/s)"),
    "bias_max": dict(unit="deg/s", must="a finite number ≥ 0 (deg/s)"),
    "guard_rate": dict(unit="deg/s", must="a finite number ≥ 0 (deg/s)"),
    "ref_gain": dict(unit="1/s", valid=">= 0", **_NON_NEGATIVE, must="a finite number ≥ 0 (1/s)"),
    "ref_timeout": dict(unit="s", valid="0 … 1000000", low=0.0, high=1e6,
                        must="a number of seconds from 0 (never) to 1000000"),
}


def changes_at_rate(p, rate: float, samples_specs: dict, seconds_specs: dict) -> dict[str, Any]:
    """The field changes that make the seconds set ``p`` the samples set of a log at ``rate``
    Hz (:data:`TIMING_RULES`); ``samples_specs``/``seconds_specs``: the two catalogues
    (``ParamSpec`` by name), for the messages and the ranges per period / in samples."""
    if not (math.isfinite(rate) and rate > 0):
        raise YawtuneError(f"a set in seconds needs the log's sample rate, a finite number > 0 Hz, got {rate!r}")
    changes: dict[str, Any] = {"timing": "samples"}
    for name in ("mean_size", "period"):
        changes[name] = _count(name, getattr(p, name) * rate, getattr(p, name), "s", rate, "samples")
    period = changes["period"]
    for name, rule in TIMING_RULES.items():
        if rule == "per_second":
            changes[name] = getattr(p, name) * period / rate  # (v·P)/R: exact decimals at 100 Hz
    for name, value in changes.items():  # in range per period / in samples, or said so with the rate
        spec = samples_specs[name]
        if not spec.choices and not spec.ok(value):
            raise YawtuneError(f"parameter {name} = {getattr(p, name):g} {seconds_specs[name].unit} is "
                               f"{value:.6g} {spec.unit} at {rate:.6g} Hz (period {period} samples): it must be "
                               f"{spec.must}")
    if p.ref_timeout == 0:
        changes["ref_timeout"] = 0
    else:
        changes["ref_timeout"] = _count("ref_timeout", p.ref_timeout * rate / period, p.ref_timeout, "s", rate,
                                        f"filter periods of {period} samples")
    return changes


def changes_in_seconds(p, rate: float) -> dict[str, Any]:
    """The field changes that make the samples set ``p`` the seconds set meaning the same at
    ``rate`` Hz (the inverse of :func:`changes_at_rate`, to 12 significant digits)."""
    period = p.period
    changes: dict[str, Any] = {"timing": "seconds", "mean_size": _written(p.mean_size / rate),
                               "period": _written(period / rate),
                               "ref_timeout": _written(p.ref_timeout * period / rate)}
    for name, rule in TIMING_RULES.items():
        if rule == "per_second":
            changes[name] = _written(getattr(p, name) * rate / period)
    return changes


def _count(name: str, exact: float, given: float, unit: str, rate: float, of: str) -> int:
    """``exact`` (a count, e.g. seconds·rate) rounded half up; 0 is an error naming ``name``
    and the rate (a period of no samples has no meaning), as is a count beyond the range."""
    n = math.floor(exact + 0.5)
    if n < 1:
        raise YawtuneError(f"parameter {name} = {given:g} {unit} is {exact:.3g} {of} at {rate:.6g} Hz, which rounds "
                           f"to 0: give at least {given * 0.5 / exact:.3g} {unit} for this rate")
    return int(n)


def _written(x: float) -> float:
    """``x`` to 12 significant digits: the decimal a person would write (0.1, not 0.1000000000000000055)."""
    return float(f"{x:.12g}")
