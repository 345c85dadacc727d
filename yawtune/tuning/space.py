"""The search space: what :func:`~yawtune.tuning.optimise` searches and what it holds fixed."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..errors import YawtuneError
from ..filters.params import (PARAM_NAMES, PARAMETERS, VARIANT_ON, VARIANT_PARAMS, VARIANT_SWITCHES, FilterParams,
                              parse_number)
from ..filters.timing import FIRMWARE_RATE_HZ, TIMING_RULES


#: Default ranges. Wide on purpose: each spans the thesis's four presets (0.1 … 1.5) by
#: more than a decade on both sides, from below the per-period sensor noise (the test
#: always fails: gyro only) to beyond any change a period can show (the criterion never
#: fires). Thresholds are searched log-uniformly; ``mean_size`` as an integer on a log
#: scale too, because 1 vs 2 samples matters far more than 200 vs 201.
#:
#: th_gyro    0.01 … 30 deg per period  (0.1 … 300 deg/s at the default 10-sample period)
#: th_norm    0.001 … 3 G per period    (Earth field ≈ 0.49 G; sensor noise ≈ 0.004 G/sample)
#: th_diff    0.01 … 30 deg per period
#: mean_size  1 … 300 samples           (design §9)
@dataclass(frozen=True)
class Range:
    """One searched parameter: ``low`` … ``high`` (inclusive), log or linear scale."""

    name: str
    low: float
    high: float
    log: bool
    integer: bool

    def suggest(self, trial) -> float | int:
        if self.integer:
            return trial.suggest_int(self.name, int(self.low), int(self.high), log=self.log)
        return trial.suggest_float(self.name, float(self.low), float(self.high), log=self.log)

    def to_json(self) -> dict:
        lo, hi = (int(self.low), int(self.high)) if self.integer else (float(self.low), float(self.high))
        return {"low": lo, "high": hi, "scale": "log" if self.log else "linear",
                "type": "int" if self.integer else "float"}

    def describe(self) -> str:
        lo, hi = (f"{int(self.low)}", f"{int(self.high)}") if self.integer else (f"{self.low:g}", f"{self.high:g}")
        return f"{self.name} {lo}…{hi} ({'log' if self.log else 'linear'}{', int' if self.integer else ''})"

    def middle(self) -> float | int:
        """A value inside the range (the warm-up evaluation's)."""
        if self.integer:
            return int(self.low)
        return math.sqrt(self.low * self.high) if self.log else (self.low + self.high) / 2

    def start(self, value) -> float | int | None:
        """``value`` (a preset's) as a starting point of the study, None when outside the range."""
        if not self.low <= value <= self.high:
            return None
        return int(value) if self.integer else float(value)


@dataclass(frozen=True)
class Choice:
    """One categorical searched parameter: a variant's switch (design §10), e.g.
    ``bias_estimation`` over (False, True) or ``trust_weight`` over ("gyro", "mag")."""

    name: str
    choices: tuple

    def suggest(self, trial):
        return trial.suggest_categorical(self.name, list(self.choices))

    def to_json(self) -> dict:
        return {"choices": list(self.choices), "type": "categorical"}

    def describe(self) -> str:
        return f"{self.name} {'|'.join(_show(c) for c in self.choices)}"

    def middle(self):
        return self.choices[-1]  # the variant switched on: its code is compiled in the warm-up

    def start(self, value):
        return value if value in self.choices else None


def _show(v) -> str:
    return ("true" if v else "false") if isinstance(v, bool) else str(v)


DEFAULT_RANGES: dict[str, Range] = {
    "th_gyro": Range("th_gyro", 0.01, 30.0, log=True, integer=False),
    "th_norm": Range("th_norm", 0.001, 3.0, log=True, integer=False),
    "th_diff": Range("th_diff", 0.01, 30.0, log=True, integer=False),
    "mean_size": Range("mean_size", 1, 300, log=True, integer=True),
}
# Parameters that ``--param name=lo:hi`` may search, with their scale.
_SEARCHABLE = {"th_gyro": (True, False), "th_norm": (True, False), "th_diff": (True, False),
               "mean_size": (True, True), "period": (True, True),
               "alpha_max": (False, False), "trust_step": (False, False)}
#: The variants' own parameters (design §10), searched with their switch by ``variants=…``:
#: bias_gain   1e-4 … 0.1 per period (time constants of 1 s … 17 min at T_f = 100 ms)
#: bias_max    1e-3 … 0.2 deg per period (0.01 … 2 deg/s)
#: guard_rate  1e-3 … 1 deg per period (0.01 … 10 deg/s)
#: th_ref_norm 0.002 … 0.3 G (sensor noise ≈ 0.004 G/sample, Earth field ≈ 0.49 G)
#: th_ref_dip  0.2 … 30 deg
#: ref_gain    1e-5 … 0.05 per period
#: ref_timeout 0 … 3000 periods (never … 5 min)
#: tau_mag     1 … 200 s (the time-constant blend; BROAD's best open τ ≈ 20–40 s)
VARIANT_RANGES: dict[str, Range] = {
    "bias_gain": Range("bias_gain", 1e-4, 0.1, log=True, integer=False),
    "bias_max": Range("bias_max", 1e-3, 0.2, log=True, integer=False),
    "guard_rate": Range("guard_rate", 1e-3, 1.0, log=True, integer=False),
    "th_ref_norm": Range("th_ref_norm", 0.002, 0.3, log=True, integer=False),
    "th_ref_dip": Range("th_ref_dip", 0.2, 30.0, log=True, integer=False),
    "ref_gain": Range("ref_gain", 1e-5, 0.05, log=True, integer=False),
    "ref_timeout": Range("ref_timeout", 0, 3000, log=False, integer=True),
    "tau_mag": Range("tau_mag", 1.0, 200.0, log=True, integer=False),
}
#: The variants' own categorical parameters: the blend's gate (the plausibility test holds
#: the magnetometer out, or not), searched with ``variants=blend``; ``gate=false|true`` alone.
VARIANT_CHOICES: dict[str, Choice] = {"gate": Choice("gate", (False, True))}
_SEARCHABLE.update({n: (r.log, r.integer) for n, r in VARIANT_RANGES.items()})
UNITS = {name: PARAMETERS[name].unit for name in _SEARCHABLE}


def in_seconds(r: Range, period: int = 10) -> Range:
    """The range ``r`` of a samples space as the range of a space in seconds (``timing=seconds``,
    the rate-aware parameters): its bounds converted at the firmware's 100 Hz with the default
    period of ``period`` samples (:data:`~yawtune.filters.timing.TIMING_RULES`; counts
    become floats on the same scale). So at 100 Hz the seconds space spans the same filters."""
    rule = TIMING_RULES.get(r.name)
    if rule is None:
        return r
    rate = FIRMWARE_RATE_HZ
    factor = {"per_second": rate / period, "samples": 1 / rate, "periods": period / rate}[rule]
    return Range(r.name, float(f"{r.low * factor:.12g}"), float(f"{r.high * factor:.12g}"), log=r.log, integer=False)


def _timing_of(items: list[str]) -> str:
    """The ``timing=…`` of the ``--param`` items ("samples" when none is given)."""
    for item in items:
        name, _, value = item.partition("=")
        if name.strip() == "timing" and value.strip() == "seconds":
            return "seconds"
    return "samples"


@dataclass(frozen=True)
class SearchSpace:
    """Searched ranges and fixed settings. ``fixed`` is a tuple of (name, value) pairs
    applied to :class:`FilterParams` defaults; the searched values go on top."""

    ranges: tuple[Range | Choice, ...]
    fixed: tuple[tuple[str, Any], ...] = ()

    @property
    def names(self) -> list[str]:
        return [r.name for r in self.ranges]

    def base(self) -> FilterParams:
        return FilterParams().replace(**dict(self.fixed), name="base")

    def params(self, values: dict[str, Any], name: str = "trial") -> FilterParams:
        return self.base().replace(**values, name=name)

    def with_fixed(self, name: str, value: Any) -> SearchSpace:
        """This space with ``name`` fixed at ``value`` too (in the catalogue's order)."""
        fixed = dict(self.fixed)
        fixed[name] = value
        return SearchSpace(self.ranges, tuple((n, fixed[n]) for n in PARAM_NAMES if n in fixed))

    def to_json(self) -> dict:
        return {"search": {r.name: r.to_json() for r in self.ranges}, "fixed": dict(self.fixed)}

    def describe(self) -> str:
        s = "; ".join(r.describe() for r in self.ranges)
        if self.fixed:
            s += "; fixed " + ", ".join(f"{k}={v}" for k, v in self.fixed)
        return s


def parse_space(items: list[str] | None = None, period: int | None = None) -> SearchSpace:
    """The search space from ``items`` (the CLI's ``--param``) and ``period``.

    ``name=LOW:HIGH`` searches ``name`` over that range (any of th_gyro, th_norm, th_diff,
    mean_size, period, alpha_max, trust_step, and the variants' own parameters of
    :data:`VARIANT_RANGES`); ``name=VALUE`` fixes any parameter, including the four
    searched by default. ``period`` is fixed (default 10 samples) unless given a range.

    The variants (design §10): ``variants=all`` (or ``variants=bias_estimation,guard,…``)
    searches those switches as categorical parameters (off or on) together with their own
    parameters over :data:`VARIANT_RANGES`; ``SWITCH=off|on`` values (e.g.
    ``trust_weight=gyro|mag``, ``guard=false|true``) search one switch alone; ``guard=true``
    fixes it. By default no variant is searched (the plain filter of design §3).

    ``timing=seconds`` (the rate-aware parameters) tunes a set in seconds: mean_size and period in s,
    the thresholds (and the variants' per-period parameters) per second, every range given
    in those units; the default ranges are the samples ranges at 100 Hz converted
    (:func:`in_seconds`), so at 100 Hz the space spans the same filters, and each log's
    set is converted for its own rate where it meets the log."""
    items = list(items or [])
    # timing=seconds: every time-bearing range (default or given) is in seconds and per second
    timing = _timing_of(items)
    convert = in_seconds if timing == "seconds" else (lambda r: r)
    ranges: dict[str, Range | Choice] = {n: convert(r) for n, r in DEFAULT_RANGES.items()}
    fixed: dict[str, Any] = {}
    seen: set[str] = set()
    for item in [i for i in items if i.partition("=")[0].strip() == "variants"]:
        items.remove(item)
        for name in _variant_names(item):
            ranges[name] = Choice(name, (VARIANT_SWITCHES[name], VARIANT_ON[name]))
            for own in VARIANT_PARAMS.get(name, ()):
                ranges[own] = convert(VARIANT_RANGES[own]) if own in VARIANT_RANGES else VARIANT_CHOICES[own]
    for item in items:
        name, value = _split_item(item, seen)
        if "|" in value:
            ranges[name] = _parse_choice(item, name, value)
        elif ":" in value:
            ranges[name] = _parse_range(item, name, value, timing)
        else:
            ranges.pop(name, None)
            fixed[name] = _coerce(item, name, value, timing=timing)
    if period is not None:
        if "period" in seen:
            raise YawtuneError("give the period either with {period} or with {items} period=…, not both",
                               param="period", also=("items",))
        if timing == "seconds":
            raise YawtuneError("{period} counts samples; with {items} timing=seconds give the period in seconds, "
                               "e.g. {items} period=0.1", param="period", also=("items",))
        fixed["period"] = _coerce(period, "period", period, param="period", shown=str(period))
    if not ranges:
        raise YawtuneError("{items} fixed every parameter: nothing is left to search", param="items")
    order = (list(DEFAULT_RANGES) + [n for n in _SEARCHABLE if n not in DEFAULT_RANGES] + list(VARIANT_SWITCHES)
             + list(VARIANT_CHOICES))
    order = list(dict.fromkeys(order))
    space = SearchSpace(tuple(ranges[n] for n in order if n in ranges),
                        tuple((n, fixed[n]) for n in PARAM_NAMES if n in fixed))
    space.base()  # validates the fixed combination
    return space


def _variant_names(item: str) -> list[str]:
    """The switches of ``variants=all`` or ``variants=a,b``."""
    value = item.partition("=")[2].strip()
    if value == "all":
        return list(VARIANT_SWITCHES)
    names = [v.strip() for v in value.split(",") if v.strip()]
    for n in names:
        if n not in VARIANT_SWITCHES:
            raise _item_error(item, f"unknown variant {n!r}; the variants are all, {', '.join(VARIANT_SWITCHES)}")
    if not names:
        raise _item_error(item, f"name the variants: all, or some of {', '.join(VARIANT_SWITCHES)}")
    return names


def _parse_choice(item: str, name: str, value: str) -> Choice:
    """The categorical search of ``SWITCH=a|b``: only the variants' switches (and tilt,
    heading) take a choice."""
    if name not in VARIANT_SWITCHES and name not in VARIANT_CHOICES and name not in ("tilt", "heading", "hold"):
        raise _item_error(item, f"{name} is not categorical; search it with {name}=LOW:HIGH or fix it")
    choices = tuple(dict.fromkeys(_coerce(item, name, v.strip()) for v in value.split("|") if v.strip()))
    if len(choices) < 2:
        raise _item_error(item, "give at least two different values, e.g. guard=false|true")
    return Choice(name, choices)


def _item_error(item: str, message: str) -> YawtuneError:
    return YawtuneError(message, param="items", value=repr(item))


def _split_item(item: str, seen: set[str]) -> tuple[str, str]:
    """(name, value) of one ``name=…`` item; the name must be a parameter given once."""
    name, sep, value = item.partition("=")
    name, value = name.strip(), value.strip()
    if not sep or not name or not value:
        raise _item_error(item, "write name=LOW:HIGH to search a range or name=VALUE to fix it")
    if name not in PARAM_NAMES:
        raise _item_error(item, f"unknown parameter {name!r}; the parameters are {', '.join(PARAM_NAMES)}")
    if name in seen:
        raise _item_error(item, f"{name} is given twice")
    seen.add(name)
    return name, value


def _parse_range(item: str, name: str, value: str, timing: str = "samples") -> Range:
    """The searched range of ``name=LOW:HIGH``, checked against what the parameter accepts
    (with ``timing`` seconds: in seconds and per second, the counts as floats)."""
    if name not in _SEARCHABLE:
        raise _item_error(item, f"{name} cannot be searched; fix it with {name}=VALUE")
    lo_s, _, hi_s = value.partition(":")
    log, integer = _SEARCHABLE[name]
    integer = integer and timing == "samples"
    try:
        lo, hi = parse_number(lo_s), parse_number(hi_s)
    except ValueError:
        raise _item_error(item, "LOW and HIGH must be numbers") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise _item_error(item, "LOW and HIGH must be finite")
    if integer and (lo != int(lo) or hi != int(hi)):
        raise _item_error(item, f"{name} is an integer; give integer bounds")
    if not lo < hi:
        raise _item_error(item, "empty range; LOW must be below HIGH")
    for bound in (lo, hi):
        _coerce(item, name, bound, timing=timing)
    if log and lo <= 0:
        raise _item_error(item, f"{name} is searched on a log scale; LOW must be > 0")
    return Range(name, lo, hi, log=log, integer=integer)


def _coerce(item, name: str, value, *, param: str = "items", shown: str | None = None, timing: str = "samples"):
    """``value`` as :class:`FilterParams` (of ``timing``) takes it for ``name``; its refusal names the item."""
    try:
        return getattr(FilterParams().replace(timing=timing).replace(**{name: value}), name)
    except YawtuneError as exc:
        raise YawtuneError(str(exc), param=param, value=repr(item) if shown is None else shown) from None
