"""The search space: what :func:`~yawtune.tuning.optimise` searches and what it holds fixed."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..errors import YawtuneError
from ..filters.params import PARAM_NAMES, PARAMETERS, FilterParams


#: Default ranges. Wide on purpose: each spans the thesis's four presets (0.1 … 1.5) by
#: more than a decade on both sides, from below the per-period sensor noise (the test
#: always fails: gyro only) to beyond any change a period can show (the criterion never
#: fires). Thresholds are searched log-uniformly; ``mean_size`` as an integer on a log
#: scale too, because 1 vs 2 samples matters far more than 200 vs 201.
#:
#: th_gyro    0.01 … 30 deg per period  (0.1 … 300 deg/s at the default 10-sample period)
#: th_norm    0.001 … 3 G per period    (Earth field ≈ 0.49 G; sensor noise ≈ 0.004 G/sample)
#: th_diff    0.01 … 30 deg per period
#: mean_size  1 … 300 samples           (SPEC §9)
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
UNITS = {name: PARAMETERS[name].unit for name in _SEARCHABLE}


@dataclass(frozen=True)
class SearchSpace:
    """Searched ranges and fixed settings. ``fixed`` is a tuple of (name, value) pairs
    applied to :class:`FilterParams` defaults; the searched values go on top."""

    ranges: tuple[Range, ...]
    fixed: tuple[tuple[str, Any], ...] = ()

    @property
    def names(self) -> list[str]:
        return [r.name for r in self.ranges]

    def base(self) -> FilterParams:
        return FilterParams().replace(**dict(self.fixed), name="base")

    def params(self, values: dict[str, Any], name: str = "trial") -> FilterParams:
        return self.base().replace(**values, name=name)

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
    mean_size, period, alpha_max, trust_step); ``name=VALUE`` fixes any parameter,
    including the four searched by default. ``period`` is fixed (default 10 samples) unless
    given a range."""
    ranges = dict(DEFAULT_RANGES)
    fixed: dict[str, Any] = {}
    seen: set[str] = set()
    for item in items or []:
        name, value = _split_item(item, seen)
        if ":" in value:
            ranges[name] = _parse_range(item, name, value)
        else:
            ranges.pop(name, None)
            fixed[name] = _coerce(item, name, value)
    if period is not None:
        if "period" in seen:
            raise YawtuneError("give the period either with {period} or with {items} period=…, not both",
                               param="period", also=("items",))
        fixed["period"] = _coerce(period, "period", period, param="period", shown=str(period))
    if not ranges:
        raise YawtuneError("{items} fixed every parameter: nothing is left to search", param="items")
    order = list(DEFAULT_RANGES) + [n for n in _SEARCHABLE if n not in DEFAULT_RANGES]
    space = SearchSpace(tuple(ranges[n] for n in order if n in ranges),
                        tuple((n, fixed[n]) for n in PARAM_NAMES if n in fixed))
    space.base()  # validates the fixed combination
    return space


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


def _parse_range(item: str, name: str, value: str) -> Range:
    """The searched range of ``name=LOW:HIGH``, checked against what the parameter accepts."""
    if name not in _SEARCHABLE:
        raise _item_error(item, f"{name} cannot be searched; fix it with {name}=VALUE")
    lo_s, _, hi_s = value.partition(":")
    log, integer = _SEARCHABLE[name]
    try:
        lo, hi = float(lo_s), float(hi_s)
    except ValueError:
        raise _item_error(item, "LOW and HIGH must be numbers") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise _item_error(item, "LOW and HIGH must be finite")
    if integer and (lo != int(lo) or hi != int(hi)):
        raise _item_error(item, f"{name} is an integer; give integer bounds")
    if not lo < hi:
        raise _item_error(item, "empty range; LOW must be below HIGH")
    for bound in (lo, hi):
        _coerce(item, name, bound)
    if log and lo <= 0:
        raise _item_error(item, f"{name} is searched on a log scale; LOW must be > 0")
    return Range(name, lo, hi, log=log, integer=integer)


def _coerce(item, name: str, value, *, param: str = "items", shown: str | None = None):
    """``value`` as :class:`FilterParams` takes it for ``name``; its refusal names the item."""
    try:
        return getattr(FilterParams().replace(**{name: value}), name)
    except YawtuneError as exc:
        raise YawtuneError(str(exc), param=param, value=repr(item) if shown is None else shown) from None
