"""Optimisation of the thesis filter's thresholds with Optuna (SPEC §9).

The thesis hand-picked four threshold sets (Tab. 3–6). :func:`optimise` searches
``th_gyro``, ``th_norm``, ``th_diff`` and ``mean_size`` instead, over many logs at
once, and reports how the best set holds on logs the search never saw.

Pieces, in the order the data flows:

- :class:`SearchSpace` — what is searched (:data:`DEFAULT_RANGES`, widened, narrowed or
  fixed with ``--param name=lo:hi`` / ``name=value``) and what is held fixed.
- :class:`SuiteDefinition` / :data:`THESIS_SUITE` — the default suite: emulated thesis
  scenarios × training seeds, with held-out seeds (and optionally held-out scenarios).
  Its logs are emulated in memory once per process (:func:`emulated_log` is cached).
- :class:`TuningLog` — a log prepared once (sensor steps cached by
  :class:`~yawtune.replay.PreparedLog`) with the reference it is scored against.
- :class:`Evaluator` — the per-trial objective: only the cheap compiled
  ``correct_yaw`` stage runs per trial, and the heading error is reduced by one compiled
  pass (:func:`_score_pass`) that computes exactly what :func:`yawtune.scoring.score_heading`
  computes (the result table uses the library's ``score_run`` itself, so the two are
  compared on every run: the best trial's value is the table's train score).
- :func:`open_storage` — Optuna storage: SQLite file (default ``reports/yawtune.db``), any
  SQLAlchemy URL, or an Optuna journal file. Optuna's storage is the only coordination
  between worker processes and machines.
- :func:`optimise` — create or resume a study, run it with N worker processes, write the
  best parameters as TOML and return one summary dict (the CLI renders it).

Decisions (SPEC §9 leaves them open; each is documented where it is made):

- ``--trials N`` is the number of *finished* trials the study should have. A run adds
  trials until the study has N (a rerun of the same command after Ctrl-C or ``kill -9``
  continues; raise N to extend a study). Each finished trial is committed to the storage
  by Optuna before the next starts, so an interruption loses at most the trials running
  at that moment. With several workers or machines the study may end up to
  (workers − 1) trials above N: running trials are finished, never discarded.
- The objective is the plain mean over the training logs of the per-log score
  (``drift`` as ``|drift|``); every log weighs the same whatever its length.
- ``lag`` is measured, not assumed: the least-squares time shift τ (s) of the heading
  behind the reference during turns, τ = −Σ e·ω / Σ ω² pooled over the training logs
  (e the scored heading error, ω the reference's yaw rate); the objective is |τ|.
- A new study starts with the four thesis presets as its first trials (enqueued), so it
  never ends worse than the best of them on its training logs.
- The thesis presets in the result table keep their thresholds and ``mean_size`` and
  take the study's fixed settings (``period``, ``tilt``, ``alpha_max`` …), so the table
  compares threshold sets and nothing else.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import functools
import hashlib
import math
import multiprocessing
import os
import queue as _queue
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from collections.abc import Callable

import numpy as np
from numba import njit

from . import __version__
from .errors import YawtuneError
from .filters import FILTERS, run_filter
from .filters.params import PARAM_NAMES, PRESETS, FilterParams
from .log import Log
from .replay import PreparedLog, score_run
from .scoring import Reference, score_heading

# ---- search space ----------------------------------------------------------------------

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
UNITS = {"th_gyro": "deg/period", "th_norm": "G/period", "th_diff": "deg/period", "mean_size": "samples",
         "period": "samples", "alpha_max": "-", "trust_step": "-"}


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
    """The search space from ``--param`` items and ``--period``.

    ``name=LOW:HIGH`` searches ``name`` over that range (any of th_gyro, th_norm, th_diff,
    mean_size, period, alpha_max, trust_step); ``name=VALUE`` fixes any parameter,
    including the four searched by default. ``period`` is fixed (default 10 samples) unless
    given a range."""
    ranges = dict(DEFAULT_RANGES)
    fixed: dict[str, Any] = {}
    seen: set[str] = set()
    defaults = FilterParams()
    for item in items or []:
        name, sep, value = item.partition("=")
        name, value = name.strip(), value.strip()
        if not sep or not name or not value:
            raise YawtuneError(f"--param {item!r}: write name=LOW:HIGH to search a range or name=VALUE to fix it")
        if name not in PARAM_NAMES:
            raise YawtuneError(f"--param {item!r}: unknown parameter {name!r}; the parameters are "
                               f"{', '.join(PARAM_NAMES)}")
        if name in seen:
            raise YawtuneError(f"--param {item!r}: {name} is given twice")
        seen.add(name)
        if ":" in value:
            if name not in _SEARCHABLE:
                raise YawtuneError(f"--param {item!r}: {name} cannot be searched; fix it with {name}=VALUE")
            lo_s, _, hi_s = value.partition(":")
            log, integer = _SEARCHABLE[name]
            try:
                lo, hi = float(lo_s), float(hi_s)
            except ValueError:
                raise YawtuneError(f"--param {item!r}: LOW and HIGH must be numbers") from None
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise YawtuneError(f"--param {item!r}: LOW and HIGH must be finite")
            if integer and (lo != int(lo) or hi != int(hi)):
                raise YawtuneError(f"--param {item!r}: {name} is an integer; give integer bounds")
            if not lo < hi:
                raise YawtuneError(f"--param {item!r}: empty range; LOW must be below HIGH")
            for bound in (lo, hi):
                try:
                    defaults.replace(**{name: bound})
                except YawtuneError as exc:
                    raise YawtuneError(f"--param {item!r}: {exc}") from None
            if log and lo <= 0:
                raise YawtuneError(f"--param {item!r}: {name} is searched on a log scale; LOW must be > 0")
            ranges[name] = Range(name, lo, hi, log=log, integer=integer)
        else:
            try:
                coerced = getattr(defaults.replace(**{name: value}), name)
            except YawtuneError as exc:
                raise YawtuneError(f"--param {item!r}: {exc}") from None
            ranges.pop(name, None)
            fixed[name] = coerced
    if period is not None:
        if "period" in seen:
            raise YawtuneError("give the period either with --period or with --param period=…, not both")
        try:
            fixed["period"] = defaults.replace(period=period).period
        except YawtuneError as exc:
            raise YawtuneError(f"--period {period}: {exc}") from None
    if not ranges:
        raise YawtuneError("--param fixed every parameter: nothing is left to search")
    order = list(DEFAULT_RANGES) + [n for n in _SEARCHABLE if n not in DEFAULT_RANGES]
    space = SearchSpace(tuple(ranges[n] for n in order if n in ranges),
                        tuple((n, fixed[n]) for n in PARAM_NAMES if n in fixed))
    space.base()  # validates the fixed combination
    return space


# ---- the suite -------------------------------------------------------------------------

SPLIT_TRAIN = "train"
SPLIT_HELDOUT_SEEDS = "held-out seeds"
SPLIT_HELDOUT_SCENARIOS = "held-out scenarios"
SPLIT_HELDOUT = "held-out"


@dataclass(frozen=True)
class SuiteDefinition:
    """An emulated suite: every scenario × every seed, split for generalisation.

    scenarios          emulator scenario names (``yawtune scenarios``)
    train_seeds        seeds the study is tuned on
    heldout_seeds      seeds of the same scenarios the study never sees
    holdout_scenarios  scenarios held out entirely (all their seeds, train and held-out)
    duration           s per log; None = each scenario's own duration
    """

    name: str
    scenarios: tuple[str, ...]
    train_seeds: tuple[int, ...]
    heldout_seeds: tuple[int, ...]
    holdout_scenarios: tuple[str, ...] = ()
    duration: float | None = None

    def members(self) -> list[tuple[str, int, str]]:
        """[(scenario, seed, split)] in a fixed order."""
        out = []
        for sc in self.scenarios:
            if sc in self.holdout_scenarios:
                out += [(sc, s, SPLIT_HELDOUT_SCENARIOS) for s in self.train_seeds + self.heldout_seeds]
            else:
                out += [(sc, s, SPLIT_TRAIN) for s in self.train_seeds]
                out += [(sc, s, SPLIT_HELDOUT_SEEDS) for s in self.heldout_seeds]
        return out

    def to_json(self) -> dict:
        return {"name": self.name, "scenarios": list(self.scenarios), "train_seeds": list(self.train_seeds),
                "heldout_seeds": list(self.heldout_seeds), "holdout_scenarios": list(self.holdout_scenarios),
                "duration_s": self.duration}

    def describe(self) -> str:
        train_sc = [s for s in self.scenarios if s not in self.holdout_scenarios]
        dur = "each scenario's own duration" if self.duration is None else f"{self.duration:g} s each"
        lines = [f"suite {self.name!r}: {len(train_sc)} scenarios × train seeds {_seq(self.train_seeds)}, "
                 f"held out: seeds {_seq(self.heldout_seeds)}"
                 + (f" and scenarios {', '.join(self.holdout_scenarios)}" if self.holdout_scenarios else "")
                 + f"; {dur}",
                 "  scenarios: " + ", ".join(train_sc)]
        return "\n".join(lines)

    def with_changes(self, *, scenarios=None, train_seeds=None, heldout_seeds=None, holdout=None,
                     duration=None) -> SuiteDefinition:
        s = self
        if scenarios:
            s = dataclasses.replace(s, scenarios=tuple(scenarios))
        if train_seeds is not None:
            s = dataclasses.replace(s, train_seeds=tuple(train_seeds))
        if heldout_seeds is not None:
            s = dataclasses.replace(s, heldout_seeds=tuple(heldout_seeds))
        if holdout:
            s = dataclasses.replace(s, holdout_scenarios=tuple(holdout))
        if duration is not None:
            if not (duration > 0 and math.isfinite(duration)):
                raise YawtuneError(f"--duration {duration}: must be a positive number of seconds")
            s = dataclasses.replace(s, duration=float(duration))
        s.check()
        return s

    def check(self) -> None:
        if not self.scenarios:
            raise YawtuneError(f"suite {self.name!r} has no scenarios")
        if not self.train_seeds:
            raise YawtuneError(f"suite {self.name!r}: give at least one training seed")
        both = set(self.train_seeds) & set(self.heldout_seeds)
        if both:
            raise YawtuneError(f"suite {self.name!r}: seed {sorted(both)[0]} is both a training and a held-out seed")
        unknown = [s for s in self.holdout_scenarios if s not in self.scenarios]
        if unknown:
            raise YawtuneError(f"--holdout {unknown[0]!r}: not a scenario of the suite; it has "
                               f"{', '.join(self.scenarios)}")
        if len(self.holdout_scenarios) >= len(set(self.scenarios)):
            raise YawtuneError("--holdout names every scenario: nothing would be left to train on")


def _seq(xs) -> str:
    return ",".join(str(x) for x in xs) if xs else "none"


#: The default suite: every experiment of the thesis (SPEC §8) as emulated, three
#: training seeds and two held-out seeds, each scenario at its own duration.
THESIS_SUITE = SuiteDefinition(
    name="thesis",
    scenarios=("noise_mean_filter", "static", "static_strong_drift", "static_magnet", "rotations",
               "rotations_magnet", "quad_unfiltered_control", "quad_static", "quad_tools",
               "quad_external_turns", "quad_calibration", "flight_static", "flight", "gyro_drift",
               "motor_noise"),
    train_seeds=(1, 2, 3),
    heldout_seeds=(101, 102),
)
SUITES = {"thesis": THESIS_SUITE}


def get_suite(name: str) -> SuiteDefinition:
    try:
        return SUITES[name]
    except KeyError:
        raise YawtuneError(f"unknown suite {name!r}: choose {', '.join(SUITES)}") from None


@functools.cache
def emulated_log(scenario: str, seed: int, duration: float | None) -> Log:
    """The emulated log of one scenario and seed, built once per process (cached).

    Emulating in memory (rather than reading ``logs/``) keeps the suite exactly
    reproducible from its definition, needs no files, and the default suite's logs
    take a fraction of a second each; worker processes inherit them from the parent
    (fork) or emulate them once at start (spawn)."""
    try:
        from .emulator import emulate
        from .emulator.scenarios import SCENARIOS
    except ImportError as exc:
        raise YawtuneError(f"the emulator is not available ({exc}); give log files instead of --suite") from None
    if scenario not in SCENARIOS:
        raise YawtuneError(f"unknown scenario {scenario!r}: the emulator has {', '.join(SCENARIOS)}")
    return emulate(scenario, seed=seed, duration=duration)


# ---- logs with their references ---------------------------------------------------------


@dataclass
class TuningLog:
    """One log of a tuning set, prepared once.

    label      how tables name it (file path, or ``scenario#seed``)
    split      'train', 'held-out seeds', 'held-out scenarios' or 'held-out'
    prepared   the log with its sensor steps cached per tilt mode
    reference  what it is scored against (truth, clean-window mag, or checkpoints)
    rate       (n,) deg/s yaw rate of the reference (for ``lag``), None for checkpoints
    """

    label: str
    split: str
    prepared: PreparedLog
    reference: Reference
    rate: np.ndarray | None = None

    def fingerprint(self) -> str:
        """A hash of what the filter and the score see (time, sensors, attitude, bias,
        reference), so a study is not resumed on logs that changed under the same name."""
        h = hashlib.sha1()
        pl = self.prepared
        for a in (pl.t, pl.gyro, pl.mag, pl.roll, pl.pitch, np.asarray(pl.bias, dtype=np.float64),
                  self.reference.mask, self.reference.values if self.reference.values is not None else np.zeros(0),
                  np.asarray(self.reference.checkpoints, dtype=np.float64)):
            h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()

    def to_json(self) -> dict:
        return {"label": self.label, "split": self.split, "samples": len(self.prepared),
                "duration_s": float(self.prepared.t[-1] - self.prepared.t[0]), "reference": self.reference.label}


def tuning_log(log: Log, label: str, split: str, *, clean=None, checkpoints=None) -> TuningLog:
    """Prepare ``log`` for tuning with its best reference: truth where the log has it,
    else checkpoints, else the magnetic heading restricted to ``clean`` windows. A log
    with none of these is refused: scoring against the whole-log magnetic heading
    rewards a filter for copying the magnetometer (SPEC §7)."""
    prepared = PreparedLog(log)
    if log.has("truth_yaw"):
        kind = "truth"
    elif checkpoints:
        kind = "checkpoint"
    elif clean:
        kind = "mag"
    else:
        raise YawtuneError(
            f"{label}: the log has no ground truth (truth_yaw), and optimise does not score against the "
            "whole-log magnetic heading (that rewards copying the magnetometer); give --clean START:END "
            "windows known to be undisturbed, or --checkpoint TIME:HEADING")
    ref = prepared.reference(kind, clean=clean or None, checkpoints=checkpoints or None)
    rate = None
    if ref.values is not None:
        unwrapped = np.unwrap(ref.values, period=360.0)
        rate = np.ascontiguousarray(np.gradient(unwrapped, prepared.t)) if len(unwrapped) > 1 else np.zeros(1)
    return TuningLog(label, split, prepared, ref, rate)


def suite_logs(suite: SuiteDefinition) -> tuple[list[TuningLog], list[TuningLog]]:
    """(train, held-out) tuning logs of an emulated suite."""
    suite.check()
    train, held = [], []
    for scenario, seed, split in suite.members():
        log = emulated_log(scenario, seed, suite.duration)
        tl = tuning_log(log, f"{scenario}#{seed}", split)
        (train if split == SPLIT_TRAIN else held).append(tl)
    return train, held


@dataclass(frozen=True)
class TrainingSource:
    """Where the training logs come from, so that a worker started with the *spawn*
    method (platforms without fork) can build them once itself. Picklable."""

    paths: tuple[str, ...] = ()
    suite: SuiteDefinition | None = None
    clean: tuple[tuple[float, float], ...] = ()
    checkpoints: tuple[tuple[float, float], ...] = ()

    def __call__(self) -> list[TuningLog]:
        if self.suite is not None:
            return suite_logs(self.suite)[0]
        return file_logs(self.paths, SPLIT_TRAIN, clean=list(self.clean) or None,
                         checkpoints=list(self.checkpoints) or None)


def file_logs(paths, split: str, *, clean=None, checkpoints=None) -> list[TuningLog]:
    """Load log files (any format :func:`yawtune.io.load_log` reads) as tuning logs."""
    from .io import load_log

    return [tuning_log(load_log(p), str(p), split, clean=clean, checkpoints=checkpoints) for p in paths]


# ---- the objective ------------------------------------------------------------------------

OBJECTIVES = ("rmse", "drift", "max_abs")
SECOND_OBJECTIVES = ("not_ready", "lag")
OBJECTIVE_UNITS = {"rmse": "deg", "drift": "deg", "max_abs": "deg", "not_ready": "fraction", "lag": "s"}


@njit(cache=True)
def _score_pass(yaw, ready, ref, mask, rate, use_rate):
    """One pass over a run: the heading error of SPEC §7, exactly as
    :func:`yawtune.scoring.score_heading` computes it (np.unwrap of Ψ − R over the
    scored samples, minus its first value), reduced to what the objectives need.

    yaw, ref, rate (n,) float64 deg, deg, deg/s; ready, mask (n,) bool.
    Returns (scored samples, drift deg, sum e² deg², max |e| deg, Σ e·ω, Σ ω²,
    samples not ready after the first ready one, samples since the first ready one).
    """
    started = False
    n_started = 0
    n_not_ready = 0
    n = 0
    c = 0.0
    prev = 0.0
    corr = 0.0
    e = 0.0
    s2 = 0.0
    mx = 0.0
    lag_num = 0.0
    lag_den = 0.0
    for i in range(yaw.shape[0]):
        if ready[i]:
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
        else:
            dd = p - prev
            if abs(dd) >= 180.0:
                ddmod = (dd + 180.0) % 360.0 - 180.0
                if ddmod == -180.0 and dd > 0.0:
                    ddmod = 180.0
                corr += ddmod - dd
        prev = p
        e = p + corr - c
        s2 += e * e
        a = abs(e)
        if a > mx:
            mx = a
        if use_rate:
            lag_num += e * rate[i]
            lag_den += rate[i] * rate[i]
        n += 1
    return n, e, s2, mx, lag_num, lag_den, n_not_ready, n_started


class Evaluator:
    """The objective over a set of tuning logs, for one filter.

    ``values(params)`` → a tuple of 1 or 2 floats (objective, second objective), both to
    be minimised; NaN when a log has no scored sample. Per call it runs only the
    filter stage over each log's cached sensor steps."""

    def __init__(self, logs: list[TuningLog], filter_name: str, objective: str, second: str | None = None):
        if not logs:
            raise YawtuneError("no training logs to tune on")
        if filter_name not in FILTERS or not FILTERS[filter_name].uses_params:
            usable = [n for n, f in FILTERS.items() if f.uses_params]
            raise YawtuneError(f"--filter {filter_name!r}: choose one with thresholds: {', '.join(usable)}")
        if objective not in OBJECTIVES:
            raise YawtuneError(f"--objective {objective!r}: choose {', '.join(OBJECTIVES)}")
        if second is not None and second not in SECOND_OBJECTIVES:
            raise YawtuneError(f"--second-objective {second!r}: choose {', '.join(SECOND_OBJECTIVES)}")
        if second == "lag":
            no_rate = [tl.label for tl in logs if tl.rate is None]
            if no_rate:
                raise YawtuneError(f"--second-objective lag needs a continuous reference; {no_rate[0]} is scored "
                                   "at checkpoints only")
            if sum(float(np.sum(tl.rate[tl.reference.mask] ** 2)) for tl in logs) == 0.0:
                raise YawtuneError("--second-objective lag needs training logs with turns: the reference "
                                   "heading never changes")
        self.logs = logs
        self.filter = filter_name
        self.objective = objective
        self.second = second
        self._empty = np.zeros(1)

    @property
    def n_objectives(self) -> int:
        return 1 if self.second is None else 2

    def values(self, params: FilterParams) -> tuple[float, ...]:
        per_log = np.empty(len(self.logs))
        lag_num = lag_den = 0.0
        not_ready = np.empty(len(self.logs))
        for k, tl in enumerate(self.logs):
            out = run_filter(self.filter, tl.prepared, params)
            ref = tl.reference
            if ref.values is None:  # checkpoints: a handful of points, the library's own function
                s = score_heading(tl.prepared.t, out["yaw"], out["ready"], ref)
                per_log[k] = _objective_of(s, self.objective)
                ready = out["ready"]
                started = np.maximum.accumulate(ready)
                not_ready[k] = float(((~ready) & started).sum() / max(1, started.sum()))
                continue
            use_rate = self.second == "lag"
            n, drift, s2, mx, ln, ld, nnr, nst = _score_pass(out["yaw"], out["ready"], ref.values, ref.mask,
                                                             tl.rate if use_rate else self._empty, use_rate)
            if n == 0:
                per_log[k] = math.nan
            elif self.objective == "rmse":
                per_log[k] = math.sqrt(s2 / n)
            elif self.objective == "drift":
                per_log[k] = abs(drift)
            else:
                per_log[k] = mx
            lag_num += ln
            lag_den += ld
            not_ready[k] = nnr / max(1, nst)
        first = float(np.mean(per_log))
        if self.second is None:
            return (first,)
        if self.second == "not_ready":
            return first, float(np.mean(not_ready))
        return first, (abs(lag_num / lag_den) if lag_den > 0 else math.nan)


def _objective_of(scores: dict, objective: str) -> float:
    v = scores.get(objective)
    if v is None:
        return math.nan
    return abs(v) if objective == "drift" else float(v)


def score_sets(sets: list[FilterParams], logs: list[TuningLog], filter_name: str, objective: str,
               second: str | None = None) -> list[dict]:
    """Score parameter sets with the library's :func:`yawtune.replay.score_run` (the
    canonical scores of ``replay``): per set, the mean objective per split and overall,
    the second objective, and the per-log scores."""
    out = []
    for p in sets:
        per_log = []
        for tl in logs:
            outputs = run_filter(filter_name, tl.prepared, p)
            s = score_run(tl.prepared, filter_name, p, outputs, tl.reference)
            per_log.append({"log": tl.label, "split": tl.split, objective: _objective_of(s, objective),
                            **({"rmse": s.get("rmse")} if objective != "rmse" else {})})
        by_split: dict[str, float] = {}
        for split in dict.fromkeys(r["split"] for r in per_log):
            by_split[split] = float(np.mean([r[objective] for r in per_log if r["split"] == split]))
        entry = {"name": p.name, "params": p, "per_log": per_log, "by_split": by_split}
        if second is not None:
            for split in by_split:
                sub = [tl for tl in logs if tl.split == split]
                try:
                    value = Evaluator(sub, filter_name, objective, second).values(p)[1]
                except YawtuneError:  # e.g. no turns in a held-out split: no lag to measure
                    value = None
                entry.setdefault("second_by_split", {})[split] = value
        out.append(entry)
    return out


# ---- storage --------------------------------------------------------------------------------

DEFAULT_STORAGE = "reports/yawtune.db"
_JOURNAL_SUFFIXES = (".log", ".journal")
_SQLITE_SUFFIXES = (".db", ".sqlite", ".sqlite3")


def describe_storage(spec: str | None) -> str:
    """The storage as messages name it (passwords hidden)."""
    spec = spec or DEFAULT_STORAGE
    if "://" in spec and not spec.startswith("journal:"):
        try:
            from sqlalchemy.engine import make_url

            return make_url(spec).render_as_string(hide_password=True)
        except Exception:  # noqa: BLE001 - only for display
            return spec.split("@")[-1]
    return spec


def storage_kind(spec: str | None) -> tuple[str, str]:
    """('journal' | 'sqlite' | 'url', target) for a ``--storage`` value:

    - ``journal:PATH`` or a path ending in ``.log``/``.journal`` → an Optuna journal file
      (append-only, safe for several processes on one machine or a shared file system
      with working file locks);
    - a path ending in ``.db``/``.sqlite``/``.sqlite3`` → a SQLite file (the default,
      ``reports/yawtune.db``);
    - anything with ``://`` → an SQLAlchemy URL (``postgresql://user@host/db``,
      ``sqlite:///file.db``, ``mysql+pymysql://…``): the choice for several machines.
    """
    spec = spec or DEFAULT_STORAGE
    if spec.startswith("journal:"):
        path = spec[len("journal:"):]
        if not path:
            raise YawtuneError("--storage journal:PATH needs a file name")
        return "journal", path
    if "://" in spec:
        return "url", spec
    low = spec.lower()
    if low.endswith(_JOURNAL_SUFFIXES):
        return "journal", spec
    if low.endswith(_SQLITE_SUFFIXES):
        return "sqlite", spec
    raise YawtuneError(f"--storage {spec!r}: give a SQLite file (.db), an Optuna journal file (.log or "
                       "journal:PATH) or a database URL (postgresql://…)")


def open_storage(spec: str | None = None, *, create: bool = True):
    """Open an Optuna storage (see :func:`storage_kind`). With ``create=False`` a file
    storage must exist already (for ``study list/show``). Failures to open or connect
    are one-line :class:`YawtuneError` s."""
    import optuna

    kind, target = storage_kind(spec)
    shown = describe_storage(spec)
    if kind == "journal":
        from optuna.storages import JournalStorage
        from optuna.storages.journal import JournalFileBackend

        path = Path(target)
        if not create and not path.is_file():
            raise YawtuneError(f"no study storage at {path}")
        if path.is_dir():
            raise YawtuneError(f"--storage {path}: is a directory, not a journal file")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            return JournalStorage(JournalFileBackend(str(path)))
        except (OSError, ValueError) as exc:
            raise YawtuneError(f"cannot open journal storage {path}: {_one_line(exc)}") from None
        except Exception as exc:  # noqa: BLE001 - a corrupt journal raises what the json reader raises
            raise YawtuneError(f"cannot read journal storage {path}: {_one_line(exc)}") from None
    if kind == "sqlite":
        path = Path(target)
        if not create and not path.is_file():
            raise YawtuneError(f"no study storage at {path}")
        if path.is_dir():
            raise YawtuneError(f"--storage {path}: is a directory, not a SQLite file")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise YawtuneError(f"cannot create {path.parent}: {_one_line(exc)}") from None
        url = f"sqlite:///{path.resolve()}"
    else:
        url = target
    try:
        from sqlalchemy.engine import make_url

        parsed = make_url(url)
    except Exception as exc:  # noqa: BLE001 - sqlalchemy raises ArgumentError for bad URLs
        raise YawtuneError(f"--storage {shown}: not a database URL ({_one_line(exc)})") from None
    engine_kwargs: dict[str, Any] = {}
    heartbeat: dict[str, Any] = {}
    backend = parsed.get_backend_name()
    if parsed.drivername == "postgresql":
        # SQLAlchemy ≥ 2.1 reads a bare postgresql:// as psycopg 3; yawtune depends on
        # psycopg2, so take that one unless psycopg 3 is installed.
        import importlib.util

        if importlib.util.find_spec("psycopg") is None and importlib.util.find_spec("psycopg2") is not None:
            url = parsed.set(drivername="postgresql+psycopg2").render_as_string(hide_password=False)
    if backend == "sqlite":
        db = parsed.database
        if not create and db and db != ":memory:" and not Path(db).is_file():
            raise YawtuneError(f"no study storage at {db}")
        # Several worker processes write to one file: wait for the lock instead of failing.
        engine_kwargs["connect_args"] = {"timeout": 120}
    else:
        engine_kwargs["pool_pre_ping"] = True
        if backend == "postgresql":
            engine_kwargs["connect_args"] = {"connect_timeout": 10}
        # Across machines a killed worker's trial would stay RUNNING forever; with a
        # heartbeat Optuna marks it FAIL once it has been silent for the grace period.
        heartbeat = {"heartbeat_interval": 60, "grace_period": 180}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)  # heartbeat_interval
            storage = optuna.storages.RDBStorage(url, engine_kwargs=engine_kwargs, **heartbeat)
    except ImportError as exc:
        cause = exc.__cause__ if isinstance(exc.__cause__, ImportError) else exc
        raise YawtuneError(f"--storage {shown}: the database driver is not installed "
                           f"({getattr(cause, 'name', None) or _one_line(cause)})") from None
    except Exception as exc:  # noqa: BLE001 - SQLAlchemy/driver errors of every kind
        raise YawtuneError(f"cannot connect to storage {shown}: {_one_line(exc)}") from None
    if backend == "sqlite":
        _sqlite_wal(storage)
    return storage


def _sqlite_wal(storage) -> None:
    """Write-ahead logging for the SQLite storage: readers (the progress of other
    workers, ``optuna-dashboard``) no longer block writers, and commits are cheaper.
    ``synchronous=NORMAL`` keeps every committed trial across a killed process; only
    a power loss may roll back the last commits (the file stays consistent)."""
    from sqlalchemy import event

    def on_connect(dbapi_conn, _record):
        cur = dbapi_conn.cursor()
        cur.execute("PRAGMA journal_mode=WAL")
        cur.execute("PRAGMA synchronous=NORMAL")
        cur.close()

    event.listen(storage.engine, "connect", on_connect)
    storage.engine.dispose()  # connections made from here on get the pragmas


def close_storage(storage) -> None:
    """Release connections (before forking workers, and at the end)."""
    engine = getattr(storage, "engine", None)
    if engine is not None:
        engine.dispose()


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    first = text.splitlines()[0].strip()
    return first[:300]


# ---- samplers ---------------------------------------------------------------------------------

SAMPLERS = ("tpe", "gp", "cmaes", "random")
TPE_STARTUP_TRIALS = 10


def make_sampler(name: str, seed: int | None, n_objectives: int = 1):
    """An Optuna sampler by name. ``tpe``: multivariate TPE (faster per trial than the
    independent one and better on these coupled thresholds), 10 random start-up trials,
    constant liar (workers avoid each other's running trials). ``gp`` needs PyTorch,
    ``cmaes`` the ``cmaes`` package and one objective."""
    import optuna

    if name == "tpe":
        return optuna.samplers.TPESampler(seed=seed, multivariate=True, constant_liar=True,
                                          n_startup_trials=TPE_STARTUP_TRIALS)
    if name == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    if name == "gp":
        try:
            import torch  # noqa: F401
        except ImportError:
            raise YawtuneError("--sampler gp needs PyTorch, which is not installed (pip install torch)") from None
        return optuna.samplers.GPSampler(seed=seed)
    if name == "cmaes":
        if n_objectives > 1:
            raise YawtuneError("--sampler cmaes optimises one objective; use tpe or random with --second-objective")
        try:
            import cmaes  # noqa: F401
        except ImportError:
            raise YawtuneError("--sampler cmaes needs the cmaes package, which is not installed "
                               "(pip install cmaes)") from None
        return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)
    raise YawtuneError(f"--sampler {name!r}: choose {', '.join(SAMPLERS)}")


# ---- running a study ---------------------------------------------------------------------------


@dataclass
class OptimiseSetup:
    """Everything a worker process needs to run trials of one study (picklable).

    ``train``/``heldout`` are only used when the worker builds its own logs (spawn);
    forked workers inherit the parent's prepared logs."""

    study_name: str
    storage: str | None
    space: SearchSpace
    filter: str
    objective: str
    second: str | None
    sampler: str
    seed: int | None
    target: int
    build: Callable[[], list[TuningLog]] | None = None


_MARGIN = 64          # trials: always count the finished ones this close to the target
_CHECK_EVERY = 0.5    # s: and at least this often
_INHERITED_EVALUATOR: Evaluator | None = None  # set in the parent right before forking


def _objective_fn(evaluator: Evaluator, space: SearchSpace):
    base = space.base()

    def objective(trial):
        values = {r.name: r.suggest(trial) for r in space.ranges}
        v = evaluator.values(base.replace(**values, name="trial"))
        return v[0] if len(v) == 1 else v

    return objective


def _run_trials(index: int, setup: OptimiseSetup, evaluator: Evaluator, n_trials: int,
                on_trial: Callable[[Any], None], parent_pid: int | None = None) -> None:
    """Run up to ``n_trials`` trials of the study in this process; stop early when the
    study has ``setup.target`` finished trials (other workers or machines count too) or
    when the parent process is gone."""
    import optuna
    from optuna.trial import TrialState

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    storage = open_storage(setup.storage)
    seed = None if setup.seed is None else setup.seed + index
    study = optuna.load_study(study_name=setup.study_name, storage=storage,
                              sampler=make_sampler(setup.sampler, seed, evaluator.n_objectives))

    last_check = [time.monotonic()]

    def callback(study, trial):
        on_trial(trial)
        if parent_pid is not None and os.getppid() != parent_pid:
            study.stop()
            return
        # Count the study's finished trials (all workers, all machines) — a storage round
        # trip, so skipped while it cannot matter: the trial's number counts every trial
        # of the study at its start, and one that took less than _CHECK_EVERY s cannot have
        # seen _MARGIN others finish meanwhile. Near the target, or after a slow trial,
        # always count.
        now = time.monotonic()
        if trial.number + 1 + _MARGIN < setup.target and now - last_check[0] < _CHECK_EVERY:
            return
        last_check[0] = now
        done = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))
        if done >= setup.target:
            study.stop()

    try:
        study.optimize(_objective_fn(evaluator, setup.space), n_trials=n_trials, callbacks=[callback],
                       gc_after_trial=False)
    finally:
        close_storage(storage)


def _worker_main(index: int, setup: OptimiseSetup, n_trials: int, events, parent_pid: int) -> None:
    """Entry point of a worker process: events go to the parent through ``events``."""
    try:
        evaluator = _INHERITED_EVALUATOR
        if evaluator is None:  # spawned: load the logs once, here
            evaluator = Evaluator(setup.build(), setup.filter, setup.objective, setup.second)

        def on_trial(trial):
            events.put(("trial", index, trial.number, trial.state.name,
                        None if trial.values is None else list(trial.values)))

        _run_trials(index, setup, evaluator, n_trials, on_trial, parent_pid)
        events.put(("done", index, None, None, None))
    except KeyboardInterrupt:
        events.put(("interrupted", index, None, None, None))
    except YawtuneError as exc:
        events.put(("error", index, str(exc), None, None))
    except Exception as exc:  # noqa: BLE001 - reported by the parent as one line
        events.put(("error", index, f"worker {index} failed: {type(exc).__name__}: {_one_line(exc)}", None, None))


class _Progress:
    """The rich progress bar with the best score so far (or the Pareto front size)."""

    def __init__(self, console, total: int, done: int, best: list[float] | None, objective: str,
                 n_objectives: int):
        self.best = best
        self.objective = objective
        self.n_objectives = n_objectives
        self.front: list[list[float]] = []  # Pareto front of this run's trials (two objectives)
        self.completed = 0  # trials finished by this process and its workers
        self.bar = None
        if console is None:
            return
        from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                                   TimeRemainingColumn)

        self.bar = Progress(TextColumn("[bold]optimise[/]"), BarColumn(), MofNCompleteColumn(),
                            TextColumn("{task.fields[best]}"), TimeElapsedColumn(), TextColumn("eta"),
                            TimeRemainingColumn(), console=console, transient=False)
        self.task = self.bar.add_task("trials", total=max(total, done), completed=done, best=self._label())
        self.bar.start()

    def _label(self) -> str:
        if self.best is None:
            return "best: –"
        if self.n_objectives == 1:
            return f"best {self.objective} {self.best[0]:.4g} {OBJECTIVE_UNITS[self.objective]}"
        return f"best {self.objective} {self.best[0]:.4g} (front of {len(self.front) or '–'} this run)"

    def update(self, state: str, values: list[float] | None) -> None:
        if state == "COMPLETE":
            self.completed += 1
        if state == "COMPLETE" and values is not None and all(math.isfinite(v) for v in values):
            if self.n_objectives > 1 and not any(_dominates(f, values) or f == values for f in self.front):
                self.front = [f for f in self.front if not _dominates(values, f)] + [values]
            if self.best is None or values[0] < self.best[0]:
                self.best = values
            if self.bar is not None:
                self.bar.update(self.task, advance=1, best=self._label())

    def stop(self) -> None:
        if self.bar is not None:
            self.bar.stop()


def _dominates(a: list[float], b: list[float]) -> bool:
    """``a`` is no worse than ``b`` in every objective and better in one (minimising)."""
    return all(x <= y for x, y in zip(a, b, strict=True)) and any(x < y for x, y in zip(a, b, strict=True))


def _config_of(space: SearchSpace, filter_name: str, objective: str, second: str | None,
               train: list[TuningLog], suite: SuiteDefinition | None) -> dict:
    """What defines a study: resuming with anything else here is refused."""
    data = hashlib.sha1("".join(tl.fingerprint() for tl in train).encode()).hexdigest()[:16]
    return {"filter": filter_name, "objective": objective, "second_objective": second,
            "space": space.to_json(), "train": [tl.label for tl in train], "train_data": data,
            "suite": None if suite is None else suite.to_json()}


_RESUME_KEYS = ("filter", "objective", "second_objective", "space", "train", "train_data")
_RESUME_WHAT = {"train": "training logs", "train_data": "training data (the logs changed under the same names: "
                                                      "other files, or another emulator version)"}


def _check_resume(study, config: dict) -> None:
    stored = study.user_attrs.get("yawtune")
    if stored is None:
        if study.trials:
            raise YawtuneError(f"study {study.study_name!r} was not made by yawtune optimise; "
                               "choose another --study name")
        return
    for key in _RESUME_KEYS:
        if stored.get(key) != config.get(key):
            if key in _RESUME_WHAT:
                what = f"other {_RESUME_WHAT[key]}"
            else:
                what = (f"another {key.replace('_', ' ')} ({_short(stored.get(key))}, "
                        f"now {_short(config.get(key))})")
            raise YawtuneError(f"study {study.study_name!r} was made with {what}; resume it with the same "
                               "options or choose another --study name")


def _short(v) -> str:
    text = str(v)
    return text if len(text) <= 80 else text[:77] + "…"


def default_study_name(suite: SuiteDefinition | None, objective: str) -> str:
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return f"{suite.name if suite else 'logs'}-{objective}-{stamp}"


def optimise(train: list[TuningLog], heldout: list[TuningLog], *, trials: int, space: SearchSpace | None = None,
             filter_name: str = "thesis", objective: str = "rmse", second: str | None = None,
             storage: str | None = None, study_name: str | None = None, workers: int = 1, sampler: str = "tpe",
             seed: int | None = None, out: str | Path | None = "reports/best_params.toml",
             suite: SuiteDefinition | None = None, console=None,
             build: Callable[[], list[TuningLog]] | None = None, start_method: str | None = None) -> dict:
    """Create or resume a study and run it until it has ``trials`` finished trials.

    train, heldout  tuning logs (held-out logs are never seen by the study; they are
                    scored for the result table only)
    workers         processes running trials of the one study at once (forked where
                    the platform can, so they share the parent's prepared logs)
    seed            sampler seed; worker i uses seed + i (one worker + same seed → the
                    same trials)
    out             where the best parameters go as TOML (``replay --params`` reads it);
                    None: not written
    console         a rich Console for the progress bar, or None
    build           re-creates the training logs in a spawned worker (e.g. a
                    :class:`TrainingSource`); needed only where workers are spawned
    start_method    'fork' or 'spawn' for the workers; default fork where the platform
                    has it (the workers then share the parent's prepared logs)

    Returns the summary dict that ``yawtune optimise --json`` prints. Raises
    :class:`YawtuneError` for bad input before the study is touched.
    """
    import optuna
    from optuna.trial import TrialState

    space = space or parse_space()
    if trials < 1:
        raise YawtuneError(f"--trials {trials}: give at least 1")
    if workers < 1:
        raise YawtuneError(f"--workers {workers}: give at least 1")
    evaluator = Evaluator(train, filter_name, objective, second)
    for tl in heldout:
        if second == "lag" and tl.rate is None:
            raise YawtuneError(f"--second-objective lag: held-out log {tl.label} is scored at checkpoints only")
    make_sampler(sampler, seed, evaluator.n_objectives)  # refuse a sampler that cannot run, now
    if out is not None:
        out = Path(out)
        if out.is_dir():
            raise YawtuneError(f"--out {out}: is a directory; give a .toml file name")
    config = _config_of(space, filter_name, objective, second, train, suite)
    study_name = study_name or default_study_name(suite, objective)
    # Warm up the compiled kernels before any timing and before forking.
    evaluator.values(space.params({r.name: (r.low if r.integer else math.sqrt(r.low * r.high) if r.log
                                            else (r.low + r.high) / 2) for r in space.ranges}))

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    st = open_storage(storage)
    try:
        directions = ["minimize"] * evaluator.n_objectives
        try:
            existing = optuna.load_study(study_name=study_name, storage=st)
        except KeyError:
            existing = None
        if existing is not None:
            if len(existing.directions) != len(directions):
                raise YawtuneError(f"study {study_name!r} has {len(existing.directions)} objective(s), this run "
                                   f"{len(directions)}; resume it with the same options or choose another --study name")
            _check_resume(existing, config)
            study = existing
        else:
            study = optuna.create_study(study_name=study_name, storage=st, directions=directions,
                                        load_if_exists=True)
            if not study.trials:
                for values in preset_starts(space):
                    study.enqueue_trial(values, skip_if_exists=True)
        if "yawtune" not in study.user_attrs:
            study.set_user_attr("yawtune", {**config, "version": __version__,
                                            "created": _dt.datetime.now().isoformat(timespec="seconds")})
        before = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        done_before = len(before)
        best_before = None
        if before:
            vals = [list(t.values) for t in before]
            best_before = min(vals, key=lambda v: v[0])
    finally:
        close_storage(st)

    remaining = max(0, trials - done_before)
    setup = OptimiseSetup(study_name, storage, space, filter_name, objective, second, sampler, seed, trials, build)
    progress = _Progress(console, trials, done_before, best_before, objective, evaluator.n_objectives)
    errors: list[str] = []
    interrupted = False
    t0 = time.perf_counter()
    try:
        if remaining and workers == 1:
            _run_trials(0, setup, evaluator, remaining, lambda tr: progress.update(
                tr.state.name, None if tr.values is None else list(tr.values)))
        elif remaining:
            errors, interrupted = _run_workers(setup, evaluator, remaining, workers, progress, start_method)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        progress.stop()
    elapsed = time.perf_counter() - t0
    if errors:
        raise YawtuneError(errors[0])

    st = open_storage(storage)
    try:
        study = optuna.load_study(study_name=study_name, storage=st)
        summary = _summarise(study, evaluator, train, heldout, space, suite, out, storage)
    finally:
        close_storage(st)
    # this_run: finished by this command's workers (other processes on the study not counted)
    summary["trials"].update(target=trials, before=done_before, this_run=progress.completed)
    summary.update(elapsed_s=round(elapsed, 3), workers=workers, sampler=sampler, seed=seed,
                   trials_per_s=(round(progress.completed / elapsed, 2) if elapsed > 0 and remaining else None),
                   interrupted=interrupted)
    return finite(summary)


def finite(obj):
    """``obj`` with every non-finite float replaced by None (JSON has no NaN)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    return obj


def _run_workers(setup: OptimiseSetup, evaluator: Evaluator, remaining: int, workers: int,
                 progress: _Progress, start_method: str | None = None) -> tuple[list[str], bool]:
    """Run ``workers`` processes on the study; returns (errors, interrupted)."""
    global _INHERITED_EVALUATOR
    if start_method is None:
        start_method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    ctx = multiprocessing.get_context(start_method)
    if start_method != "fork" and setup.build is None:
        raise YawtuneError("worker processes here are spawned, and they need to know where the training logs "
                           "come from (pass build=TrainingSource(...))")
    events = ctx.Queue()
    shares = [remaining // workers + (1 if i < remaining % workers else 0) for i in range(workers)]
    procs = []
    _INHERITED_EVALUATOR = evaluator
    try:
        for i, n in enumerate(shares):
            if n == 0:
                continue
            p = ctx.Process(target=_worker_main, args=(i, setup, n, events, os.getpid()), daemon=False)
            p.start()
            procs.append(p)
    finally:
        _INHERITED_EVALUATOR = None
    errors: list[str] = []
    interrupted = False
    finished = 0
    try:
        while finished < len(procs):
            try:
                kind, index, a, b, c = events.get(timeout=0.5)
            except _queue.Empty:
                if not any(p.is_alive() for p in procs):
                    # drain what is left, then stop
                    try:
                        while True:
                            kind, index, a, b, c = events.get_nowait()
                            if kind == "trial":
                                progress.update(b, c)
                    except _queue.Empty:
                        pass
                    break
                continue
            if kind == "trial":
                progress.update(b, c)
            elif kind == "error":
                errors.append(a)
                finished += 1
            elif kind == "interrupted":
                interrupted = True
                finished += 1
            else:
                finished += 1
    except KeyboardInterrupt:
        interrupted = True
    finally:
        for p in procs:
            p.join(timeout=30)
        for p in procs:
            if p.is_alive():  # a worker that ignored the interrupt: end it, it is ours
                p.terminate()
                p.join(timeout=5)
    bad = [p.exitcode for p in procs if p.exitcode not in (0, None) and not interrupted]
    if bad and not errors:
        errors.append(f"a worker process exited with status {bad[0]}")
    return errors, interrupted


# ---- results ----------------------------------------------------------------------------------


def _tunable(p: FilterParams) -> dict:
    return {k: getattr(p, k) for k in ("th_gyro", "th_norm", "th_diff", "mean_size")}


def preset_sets(space: SearchSpace) -> list[FilterParams]:
    """tab3…tab6 with the study's fixed non-threshold settings (period, tilt, …)."""
    keep = {"th_gyro", "th_norm", "th_diff", "mean_size"}
    settings = {k: v for k, v in dataclasses.asdict(space.base()).items()
                if k not in keep and k != "name" and k in PARAM_NAMES}
    return [PRESETS[n].replace(**settings, name=n) for n in ("tab3", "tab4", "tab5", "tab6")]


def preset_starts(space: SearchSpace) -> list[dict]:
    """The thesis presets as starting points of a new study (enqueued as its first
    trials): their searched values, where they lie in the searched ranges. So a study
    starts from the hand-tuned sets and never ends worse than the best of them on its
    training logs. Duplicates (presets that differ only in fixed parameters) are dropped."""
    starts: list[dict] = []
    for name in ("tab3", "tab4", "tab5", "tab6"):
        p = PRESETS[name]
        values = {}
        for r in space.ranges:
            v = getattr(p, r.name)
            if r.low <= v <= r.high:
                values[r.name] = int(v) if r.integer else float(v)
        if values and values not in starts:
            starts.append(values)
    return starts


def best_trial(study):
    """The best finished trial: the lowest objective; with two objectives, the Pareto
    front's trial with the lowest first objective. None when nothing finished."""
    from optuna.trial import TrialState

    done = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    if not done:
        return None
    if len(study.directions) == 1:
        return study.best_trial
    return min(study.best_trials, key=lambda t: (t.values[0], t.number))


def importances(study) -> dict | str:
    """Parameter importances of the (first) objective (Optuna's default evaluator,
    PED-ANOVA); a reason string when they cannot be computed."""
    import optuna
    from optuna.trial import TrialState

    done = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    if len(done) < 4:
        return f"needs at least 4 finished trials, the study has {len(done)}"
    try:
        target = None if len(study.directions) == 1 else (lambda t: t.values[0])
        imp = optuna.importance.get_param_importances(study, target=target)
    except Exception as exc:  # noqa: BLE001 - Optuna raises several kinds for degenerate studies
        return f"not available: {_one_line(exc)}"
    return {k: float(v) for k, v in imp.items()}


def _summarise(study, evaluator: Evaluator, train, heldout, space, suite, out, storage) -> dict:
    from optuna.trial import TrialState

    counts = {s.name.lower(): 0 for s in (TrialState.COMPLETE, TrialState.FAIL, TrialState.RUNNING,
                                           TrialState.PRUNED, TrialState.WAITING)}
    for t in study.get_trials(deepcopy=False):
        counts[t.state.name.lower()] = counts.get(t.state.name.lower(), 0) + 1
    summary: dict[str, Any] = {
        "study": study.study_name, "storage": describe_storage(storage), "filter": evaluator.filter,
        "objective": evaluator.objective, "second_objective": evaluator.second,
        "unit": OBJECTIVE_UNITS[evaluator.objective],
        "trials": {"finished": counts["complete"], "failed": counts["fail"], "running": counts["running"]},
        "suite": None if suite is None else suite.to_json(),
        "space": space.to_json(),
        "train_logs": [tl.to_json() for tl in train], "heldout_logs": [tl.to_json() for tl in heldout],
    }
    bt = best_trial(study)
    sets = preset_sets(space)
    if bt is not None:
        best = space.params(bt.params, name="optimised")
        sets = [best] + sets
        summary["best"] = {"trial": bt.number, "values": list(bt.values), "params": best.to_dict()}
    else:
        summary["best"] = None
    scored = score_sets(sets, train + heldout, evaluator.filter, evaluator.objective, evaluator.second)
    rows = []
    for entry in scored:
        p = entry["params"]
        bys = entry["by_split"]
        tr = bys.get(SPLIT_TRAIN)
        held_vals = [r[evaluator.objective] for r in entry["per_log"] if r["split"] != SPLIT_TRAIN]
        ho = float(np.mean(held_vals)) if held_vals else None
        row = {"name": entry["name"], "params": _tunable(p), "train": tr, "heldout": ho,
               "gap": None if ho is None or tr is None else ho - tr,
               "by_split": bys, "per_log": entry["per_log"]}
        if "second_by_split" in entry:
            row["second_by_split"] = entry["second_by_split"]
        rows.append(row)
    summary["table"] = rows
    if bt is not None:
        # the objective the study minimised equals the canonical train score of its best set
        summary["best"]["train_check"] = rows[0]["train"]
        presets = [r for r in rows[1:] if r["heldout"] is not None]
        if presets and rows[0]["heldout"] is not None:
            bp = min(presets, key=lambda r: r["heldout"])
            gain = bp["heldout"] - rows[0]["heldout"]
            summary["heldout_gain"] = {"best_preset": bp["name"], "preset_heldout": bp["heldout"],
                                       "optimised_heldout": rows[0]["heldout"], "gain": gain,
                                       "gain_pct": 100.0 * gain / bp["heldout"] if bp["heldout"] else None}
        else:
            summary["heldout_gain"] = None
        if len(study.directions) > 1:
            summary["pareto_front"] = [{"trial": t.number, "values": list(t.values), "params": t.params}
                                       for t in sorted(study.best_trials, key=lambda t: t.values[0])]
        summary["importances"] = importances(study)
        if out is not None:
            write_params(best, out, study=study.study_name, objective=evaluator.objective,
                         value=bt.values[0], storage=describe_storage(storage))
            summary["params_file"] = str(out)
    return summary


def write_params(params: FilterParams, path: str | Path, *, study: str, objective: str, value: float,
                 storage: str) -> Path:
    """Write ``params`` as TOML (atomically) with a comment naming where they came from."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        head = (f"# optimised by yawtune optimise: study {study!r} in {storage}\n"
                f"# train {objective} = {value:.6g} {OBJECTIVE_UNITS[objective]} (mean over the training logs)\n")
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(head + params.to_toml(), encoding="utf-8")
        tmp.replace(path)
    except OSError as exc:
        raise YawtuneError(f"--out {path}: cannot write ({_one_line(exc)})") from None
    return path


# ---- reading studies back -----------------------------------------------------------------------


def list_studies(storage: str | None = None) -> list[dict]:
    """Every study in a storage: name, objectives, trial counts, best value."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    st = open_storage(storage, create=False)
    try:
        out = []
        for s in optuna.get_all_study_summaries(st, include_best_trial=True):
            cfg = s.user_attrs.get("yawtune", {})
            best = s.best_trial
            out.append({"study": s.study_name, "objective": cfg.get("objective"),
                        "second_objective": cfg.get("second_objective"),
                        "directions": [d.name.lower() for d in s.directions], "trials": s.n_trials,
                        "best": None if best is None or best.values is None else list(best.values),
                        "started": None if s.datetime_start is None else s.datetime_start.isoformat(timespec="seconds"),
                        "yawtune": bool(cfg)})
        return finite(out)
    finally:
        close_storage(st)


def show_study(name: str, storage: str | None = None, top: int = 10) -> dict:
    """One study read back: its configuration, counts, best set(s), top trials, importances."""
    import optuna
    from optuna.trial import TrialState

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    st = open_storage(storage, create=False)
    try:
        try:
            study = optuna.load_study(study_name=name, storage=st)
        except KeyError:
            names = [s.study_name for s in optuna.get_all_study_summaries(st)]
            raise YawtuneError(f"no study {name!r} in {describe_storage(storage)}; it has "
                               f"{', '.join(names) if names else 'no studies'}") from None
        trials = study.get_trials(deepcopy=False)
        counts: dict[str, int] = {}
        for t in trials:
            counts[t.state.name.lower()] = counts.get(t.state.name.lower(), 0) + 1
        done = [t for t in trials if t.state == TrialState.COMPLETE]
        done.sort(key=lambda t: (t.values[0], t.number))
        cfg = study.user_attrs.get("yawtune", {})
        bt = best_trial(study)
        out = {"study": name, "storage": describe_storage(storage), "config": cfg,
               "directions": [d.name.lower() for d in study.directions], "counts": counts,
               "best": None if bt is None else {"trial": bt.number, "values": list(bt.values), "params": bt.params},
               "top": [{"trial": t.number, "values": list(t.values), "params": t.params} for t in done[:top]],
               "importances": importances(study)}
        if len(study.directions) > 1 and done:
            out["pareto_front"] = [{"trial": t.number, "values": list(t.values), "params": t.params}
                                   for t in sorted(study.best_trials, key=lambda t: t.values[0])]
        return finite(out)
    finally:
        close_storage(st)
