"""Many parameter sets over many logs in one compiled call: the optimiser's objective.

An optimiser trial replays one threshold set over every training log's cached sensor
steps and reduces the heading error to a score. :class:`BatchEvaluator` does that for
K sets at once: one compiled call runs ``numba.prange`` over the sets (threads share
the logs, each set gets its own output buffers), each set running the thesis filter's
own core over every log (:func:`~yawtune.filters.thesis._filter_kernel_yaw`: the
``_filter_core`` that replay's ``_filter_kernel`` runs, storing only yaw and ready)
followed by :func:`score_pass` — the per-log statistics that ``tuning.Evaluator.values`` reduces
today. The reduction of those statistics to the objective values happens per set in
Python with exactly ``Evaluator``'s expressions (``np.mean`` over the logs, etc.), so
the values are bit-identical to ``Evaluator(...).values(params)``, whatever K and the
thread count.

>>> ev = BatchEvaluator.from_logs(train, "thesis", "rmse")     # tuning.TuningLog list
>>> ev.values([p1, p2, p3])                                     # → (3, 1) float64 array

Logs scored at checkpoints (no continuous reference) are a handful of points per log:
they go through :func:`yawtune.scoring.score_heading` per set, as in ``Evaluator``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numba
import numpy as np
from numba import njit, prange

from .._aot import compiled
from ..errors import YawtuneError
from ..scoring import Reference, not_ready_counts, score_heading, span_start
from ..scoring._pass import pairwise_sum, score_pass  # noqa: F401 - the batch kernel's pass
from .params import FilterParams
from .thesis import (_S2_SIZE, OPT_BLEND_TC, OPT_DT_TAU, OPT_TAU_MAG, VARIANTS, SensorSteps, _filter_kernel_yaw,
                     field_arrays, filter_steps, log_sample_time, variant_options)

OBJECTIVES = ("rmse", "rmse_abs", "drift", "max_abs")
SECOND_OBJECTIVES = ("not_ready", "lag")
# columns of the per-log statistics (the return values of score_pass)
STAT_NAMES = ("scored", "drift", "sum_e2", "max_abs", "lag_num", "lag_den", "not_ready", "started", "sum_e2_abs")
_N_STATS = len(STAT_NAMES)


def check_objectives(objective: str, second: str | None) -> None:
    """A YawtuneError naming the choices when ``objective`` or ``second`` is not one."""
    if objective not in OBJECTIVES:
        raise YawtuneError(f"choose {', '.join(OBJECTIVES)}", param="objective", value=repr(objective))
    if second is not None and second not in SECOND_OBJECTIVES:
        raise YawtuneError(f"choose {', '.join(SECOND_OBJECTIVES)}", param="second", value=repr(second))
# The process that started numba's thread pool. A process forked from it must not
# enter a parallel region (GNU OpenMP, numba's threading layer on Linux, aborts the
# child: "fork() called from a process already using GNU OpenMP"), so there the
# evaluator runs its serial kernel.
_PARALLEL_PID: int | None = None


#: How the per-log objective values combine into a trial's value (``--aggregate``): ``mean``
#: (every log weighs the same: the default, and the thesis's plain mean), ``max`` (the worst
#: log), ``cvar`` (the mean of the worst ⌈α·n⌉ of the n logs, α = :data:`CVAR_ALPHA`). With
#: one log all three are that log's value.
AGGREGATES = ("mean", "max", "cvar")
#: cvar's tail fraction α: the mean of the worst half of the logs. A quarter would make cvar
#: the maximum on every set of up to 4 logs (⌈0.25·4⌉ = 1), as BROAD's leave-one-out has.
CVAR_ALPHA = 0.5


def check_aggregate(aggregate: str) -> None:
    """A YawtuneError naming the choices when ``aggregate`` is not one of :data:`AGGREGATES`."""
    if aggregate not in AGGREGATES:
        raise YawtuneError(f"choose {', '.join(AGGREGATES)}", param="aggregate", value=repr(aggregate))


def aggregate_logs(per_log, aggregate: str = "mean") -> float:
    """The trial's value from its per-log objective values ``per_log`` (L,): their mean, their
    maximum, or the mean of the worst ⌈α·L⌉ (:data:`CVAR_ALPHA`). NaN when one is NaN (a log
    without a scored sample), as the mean always was."""
    per_log = np.asarray(per_log, dtype=np.float64)
    if aggregate == "mean":
        return float(np.mean(per_log))
    if np.isnan(per_log).any():
        return math.nan
    if aggregate == "max":
        return float(np.max(per_log))
    worst = math.ceil(CVAR_ALPHA * per_log.size)
    return float(np.mean(np.sort(per_log)[per_log.size - worst:]))


def check_continuous(logs, objective: str, second: str | None, labels: Sequence[str] | None = None) -> None:
    """``rmse_abs`` and the second objective ``lag`` need a continuous reference: the first of
    ``logs`` (with ``.reference`` and ``.rate``) scored at checkpoints only is refused, by its
    label where ``labels`` are given."""
    def name(k: int) -> str:
        return labels[k] if labels is not None else "a log"

    if objective == "rmse_abs":
        at_checkpoints = [k for k, lg in enumerate(logs) if lg.reference.values is None]
        if at_checkpoints:
            raise YawtuneError(f"{{objective}} rmse_abs compares absolute headings and needs a continuous "
                               f"reference; {name(at_checkpoints[0])} is scored at checkpoints only: use rmse",
                               param="objective")
    if second == "lag":
        no_rate = [k for k, lg in enumerate(logs) if lg.rate is None]
        if no_rate:
            raise YawtuneError(f"{{second}} lag needs a continuous reference; {name(no_rate[0])} is scored at "
                               "checkpoints only", param="second")


def objective_of_scores(scores, objective: str) -> float:
    """One log's objective value from its scores (:func:`~yawtune.scoring.score_heading`'s):
    |drift| for ``drift``, NaN where the log has none."""
    v = scores.get(objective)
    if v is None:
        return math.nan
    return abs(v) if objective == "drift" else float(v)


def checkpoint_log(t, heading, ready, reference: Reference, objective: str) -> tuple[float, float]:
    """(objective value, not-ready fraction) of a log scored at checkpoints (a handful of
    points: the library's own scoring, not the compiled pass), for both evaluators.
    t, heading, ready (n,) s, deg, bool."""
    nnr, nst = not_ready_counts(ready, span_start(reference))
    return objective_of_scores(score_heading(t, heading, ready, reference), objective), nnr / max(1, nst)


def objective_of_pass(objective: str, n: int, drift: float, sum_e2: float, max_abs: float,
                      sum_e2_abs: float = math.nan) -> float:
    """One log's objective value from :func:`score_pass`'s statistics (NaN: nothing scored)."""
    if n == 0:
        return math.nan
    if objective == "rmse":
        return math.sqrt(sum_e2 / n)
    if objective == "rmse_abs":
        return math.sqrt(sum_e2_abs / n)
    if objective == "drift":
        return abs(drift)
    return max_abs


@njit(cache=True)
def _one_set(k, longest, db, psi_raw, dpsi, norm, vert, bounds, dts, modes, ref, mask, rate, use_rate, th_gyro, th_norm,
             th_diff, mean_size, period, alpha_max, trust_step, absolute, hold, variant, opts, stats):
    """Set k of the batch over every log (see :func:`_batch_kernel`)."""
    # this set's buffers: one filter run at a time, reused log after log
    o_yaw = np.empty(longest)
    o_ready = np.empty(longest, dtype=np.bool_)
    work = np.empty((2, longest))
    no_t = np.empty(0)
    st = np.empty(_S2_SIZE)
    ring = np.empty(2 * mean_size[k])
    uses_field = norm.shape[0] > 0
    for li in range(bounds.shape[0] - 1):
        a = bounds[li]
        b = bounds[li + 1]
        m = b - a
        st[:] = 0.0  # new_filter_state: zeros
        ring[:] = 0.0
        nk = norm[a:b] if uses_field else norm
        if opts[k, OPT_BLEND_TC] != 0.0:
            opts[k, OPT_DT_TAU] = dts[li] / opts[k, OPT_TAU_MAG]  # the blend's dt/τ at this log's rate
        vk = vert[a:b] if uses_field else vert
        _filter_kernel_yaw(db[a:b], psi_raw[a:b], dpsi[a:b], nk, vk, th_gyro[k], th_norm[k], th_diff[k],
                           mean_size[k], period[k], alpha_max[k], trust_step[k], absolute[k], hold[k], variant,
                           opts[k], st, ring, o_yaw[:m], o_ready[:m])
        n, drift, s2, mx, ln, ld, nnr, nst, s2a, _, _ = score_pass(o_yaw[:m], o_ready[:m], ref[a:b], mask[a:b],
                                                                   rate[a:b], use_rate, modes[li, 0], modes[li, 1],
                                                                   work, no_t, False)
        stats[k, li, 0] = n
        stats[k, li, 1] = drift
        stats[k, li, 2] = s2
        stats[k, li, 3] = mx
        stats[k, li, 4] = ln
        stats[k, li, 5] = ld
        stats[k, li, 6] = nnr
        stats[k, li, 7] = nst
        stats[k, li, 8] = s2a


@njit(cache=True)
def _longest(bounds):
    longest = 0
    for li in range(bounds.shape[0] - 1):
        longest = max(longest, bounds[li + 1] - bounds[li])
    return longest


@njit(cache=True, parallel=True)
def _batch_kernel(db, psi_raw, dpsi, norm, vert, bounds, dts, modes, ref, mask, rate, use_rate, th_gyro, th_norm,
                  th_diff, mean_size, period, alpha_max, trust_step, absolute, hold, variant, opts, stats):
    """K sets × L logs, the sets spread over numba's threads. Logs are concatenated:
    log l is samples bounds[l] … bounds[l+1] of db, psi_raw, dpsi (the sensor steps),
    dts (L,) s its sample time (the time-constant blend's dt/τ is set per log from it),
    modes (L, 2) bool per log l: its absolute error is wrapped per sample (an orientation
    truth) and its truth frame's heading offset is estimated (:func:`score_pass`),
    norm, vert (|B| and vertical field: empty when no set's variants read them),
    ref, mask and rate. Per-set arrays (K,), opts (K, N_OPTS) the variants' options
    (:func:`~yawtune.filters.thesis.variant_options`). Writes stats (K, L, 9):
    score_pass's results per set and log."""
    longest = _longest(bounds)
    for k in prange(th_gyro.shape[0]):
        _one_set(k, longest, db, psi_raw, dpsi, norm, vert, bounds, dts, modes, ref, mask, rate, use_rate, th_gyro,
                 th_norm, th_diff, mean_size, period, alpha_max, trust_step, absolute, hold, variant, opts, stats)


@njit(cache=True)
def _batch_kernel_serial(db, psi_raw, dpsi, norm, vert, bounds, dts, modes, ref, mask, rate, use_rate, th_gyro, th_norm,
                         th_diff, mean_size, period, alpha_max, trust_step, absolute, hold, variant, opts, stats):
    """:func:`_batch_kernel` in the calling thread. It starts no thread pool, so it is
    also safe in processes forked after it ran (GNU OpenMP, numba's usual threading
    layer on Linux, is not fork-safe); ``threads=1`` uses it."""
    longest = _longest(bounds)
    for k in range(th_gyro.shape[0]):
        _one_set(k, longest, db, psi_raw, dpsi, norm, vert, bounds, dts, modes, ref, mask, rate, use_rate, th_gyro,
                 th_norm, th_diff, mean_size, period, alpha_max, trust_step, absolute, hold, variant, opts, stats)


def _threaded(serial, threads: int):
    """:func:`_batch_kernel` over ``threads`` threads running the serial kernel's
    ahead-of-time build on contiguous slices of the sets (per-set arrays and ``stats``
    slice along their first axis)."""

    def run(*args):
        per_set = args[12:21] + args[22:24]  # th_gyro … hold, then opts and stats
        k = args[12].shape[0]
        cuts = np.linspace(0, k, min(threads, k) + 1).astype(np.int64)
        parts = []
        for a, b in zip(cuts[:-1], cuts[1:], strict=True):
            sliced = [x[a:b] for x in per_set]
            parts.append((*args[:12], *sliced[:9], args[21], *sliced[9:]))
        with ThreadPoolExecutor(len(parts)) as pool:
            for _ in pool.map(lambda p: serial(*p), parts):
                pass

    return run


def _sample_time_of(lg) -> float:
    """A batch log's sample time s (the median step of its times, as the sensor steps'), NaN when unknown."""
    dt = log_sample_time(lg.t)
    return math.nan if dt is None else float(dt)


def _cat(arrays) -> np.ndarray:
    return np.ascontiguousarray(np.concatenate(arrays)) if arrays else np.zeros(0)


@dataclass
class BatchLog:
    """One log as the batch evaluator sees it.

    steps      sensor steps per tilt mode ('corrected', 'thesis', 'off'), or a callable
               tilt → :class:`SensorSteps` (e.g. ``PreparedLog.steps``)
    t          (n,) s sample times (for checkpoint references)
    reference  what it is scored against (``values`` None: checkpoints)
    rate       (n,) deg/s yaw rate of the reference (for ``lag``), None for checkpoints
    """

    steps: object
    t: np.ndarray
    reference: Reference
    rate: np.ndarray | None = None

    def steps_for(self, tilt: str) -> SensorSteps:
        return self.steps(tilt) if callable(self.steps) else self.steps[tilt]


class BatchEvaluator:
    """The objective of ``tuning.Evaluator`` for many parameter sets per call.

    ``values(sets)`` → (K, 1 or 2) float64: per set the objective (``aggregate``, default the
    mean, over the logs of the per-log rmse, |drift| or max |e| (:func:`aggregate_logs`); NaN
    when a log has no scored sample) and the
    second objective (``not_ready``: mean fraction; ``lag``: |Σe·ω / Σω²| s pooled over
    the logs). Bit-identical to ``Evaluator(logs, filter_name, objective, second).values``.

    ``threads``: numba threads for the sets (None: numba's default, all cores); 1 runs
    in the calling thread without numba's thread pool (what a worker process of a
    multi-process study should use: one process per core). In a process forked after
    the parallel kernel ran, the serial one runs whatever ``threads`` says.
    """

    def __init__(self, logs: Sequence[BatchLog], filter_name: str, objective: str, second: str | None = None,
                 threads: int | None = None, aggregate: str = "mean"):
        if not logs:
            raise YawtuneError("no training logs to tune on")
        if filter_name not in VARIANTS:
            raise YawtuneError(f"choose one with thresholds: {', '.join(VARIANTS)}", param="filter_name",
                               value=repr(filter_name))
        check_objectives(objective, second)
        check_aggregate(aggregate)
        check_continuous(logs, objective, second)
        self.logs = list(logs)
        self.filter = filter_name
        self.variant = VARIANTS[filter_name]
        self.objective = objective
        self.second = second
        self.aggregate = aggregate
        self.threads = threads
        self.use_rate = second == "lag"
        # logs with a continuous reference run compiled; checkpoint logs in Python
        self._compiled = [i for i, lg in enumerate(self.logs) if lg.reference.values is not None]
        self._checkpoint = [i for i, lg in enumerate(self.logs) if lg.reference.values is None]
        lengths = [len(self.logs[i].t) for i in self._compiled]
        self._bounds = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
        # the time-constant blend's dt per log (NaN: unknown, refused when a set needs it)
        self._dts = np.array([_sample_time_of(self.logs[i]) for i in self._compiled], dtype=np.float64)
        self._frames = np.array([[self.logs[i].reference.wrap_abs, self.logs[i].reference.find_offset]
                                 for i in self._compiled], dtype=np.bool_).reshape(-1, 2)
        self._ref = _cat([self.logs[i].reference.values for i in self._compiled]).astype(np.float64)
        self._mask = _cat([self.logs[i].reference.mask for i in self._compiled]).astype(np.bool_)
        self._rate = (_cat([self.logs[i].rate for i in self._compiled]).astype(np.float64) if self.use_rate
                      else np.zeros(int(self._bounds[-1])))
        self._steps: dict[str, tuple[np.ndarray, ...]] = {}
        self._fields: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._rates: list[float] | None = None  # the compiled logs' sample rates, for sets in seconds

    @classmethod
    def from_logs(cls, logs, filter_name: str, objective: str, second: str | None = None,
                  threads: int | None = None, aggregate: str = "mean") -> BatchEvaluator:
        """From tuning logs (anything with ``prepared`` (a PreparedLog), ``reference``
        and ``rate``, as ``tuning.TuningLog``)."""
        return cls([BatchLog(tl.prepared.steps, tl.prepared.t, tl.reference, tl.rate) for tl in logs],
                   filter_name, objective, second, threads, aggregate)

    @property
    def n_objectives(self) -> int:
        return 1 if self.second is None else 2

    def _concatenated_steps(self, tilt: str):
        if tilt not in self._steps:
            steps = [self.logs[i].steps_for(tilt) for i in self._compiled]
            self._steps[tilt] = tuple(np.ascontiguousarray(np.concatenate([getattr(s, name) for s in steps]))
                                      if steps else np.zeros(0)
                                      for name in ("d_norm", "mag_heading", "d_yaw_gyro"))
        return self._steps[tilt]

    def _concatenated_fields(self, tilt: str, sets) -> tuple[np.ndarray, np.ndarray]:
        """|B| and the vertical field of every compiled log, concatenated, when a set of
        ``sets`` reads them (reference criterion, signed ΣΔB); else empty arrays."""
        needing = [p for p in sets if p.ref_criterion or p.sum_db == "signed"]
        if not needing:
            return np.zeros(0), np.zeros(0)
        if tilt not in self._fields:
            pairs = [field_arrays(self.logs[i].steps_for(tilt), needing[0]) for i in self._compiled]
            self._fields[tilt] = (_cat([a for a, _ in pairs]), _cat([b for _, b in pairs]))
        return self._fields[tilt]

    def _at_log_rates(self, sets: list[FilterParams]) -> tuple[list[FilterParams], np.ndarray]:
        """The samples sets the kernel runs, and (K, L_c) int64: which of them set k runs on
        compiled log c. A set in samples is itself on every log; a set in seconds becomes one
        samples set per distinct sample rate of the logs (:meth:`FilterParams.for_times`, the
        conversion replay's ``run_filter`` makes too). The kernel runs each over every log
        and only its own logs' statistics are kept: no cost when all logs share one rate."""
        runs: list[FilterParams] = []
        index: dict[FilterParams, int] = {}
        which = np.empty((len(sets), len(self._compiled)), dtype=np.int64)
        if any(p.timing != "samples" for p in sets) and self._rates is None:
            from ..geometry import sample_rate  # the rate for_times takes: one definition

            self._rates = [sample_rate(self.logs[i].t) if len(self.logs[i].t) > 1 else math.nan
                           for i in self._compiled]
        for k, p in enumerate(sets):
            for c, i in enumerate(self._compiled):
                q = p if p.timing == "samples" else (p.for_times(self.logs[i].t) if math.isnan(self._rates[c])
                                                     else p.at_rate(self._rates[c]))
                if q not in index:
                    index[q] = len(runs)
                    runs.append(q)
                which[k, c] = index[q]
        return runs, which

    def stats(self, sets: Sequence[FilterParams]) -> np.ndarray:
        """(K, L_c, 9) float64 per-log statistics (:data:`STAT_NAMES`) of the logs with a
        continuous reference, in their order in ``logs``. Sets in seconds run converted for
        each log's sample rate."""
        sets = list(sets)
        if any(p.timing != "samples" for p in sets):
            runs, which = self._at_log_rates(sets)
            ran = self.stats(runs)
            return ran[which, np.arange(len(self._compiled))[None, :]]
        out = np.empty((len(sets), len(self._compiled), _N_STATS))
        by_tilt: dict[str, list[int]] = {}
        for j, p in enumerate(sets):
            by_tilt.setdefault(p.tilt, []).append(j)
        global _PARALLEL_PID
        forked = _PARALLEL_PID is not None and os.getpid() != _PARALLEL_PID
        kernel = _batch_kernel_serial if self.threads == 1 or len(sets) == 1 or forked else _batch_kernel
        serial = compiled(_batch_kernel_serial)  # its ahead-of-time build when installed (yawtune._aot)
        if kernel is _batch_kernel and serial is not _batch_kernel_serial:
            # the ahead-of-time build: the sets split over threads (it releases the GIL)
            # instead of compiling the parallel kernel; each set's numbers are its own
            kernel = _threaded(serial, self.threads or numba.get_num_threads())
        elif kernel is _batch_kernel_serial:
            kernel = serial
        if kernel is _batch_kernel:
            _PARALLEL_PID = os.getpid()
        previous = numba.get_num_threads()
        if self.threads is not None and kernel is _batch_kernel:
            numba.set_num_threads(min(self.threads, numba.config.NUMBA_NUM_THREADS))
        try:
            for tilt, idx in by_tilt.items():
                db, psi, dpsi = self._concatenated_steps(tilt)
                group = [sets[j] for j in idx]
                norm, vert = self._concatenated_fields(tilt, group)
                if any(p.blend == "time_constant" for p in group) and not np.all(np.isfinite(self._dts)):
                    raise YawtuneError("blend=time_constant needs each log's sample time; a log has fewer than two "
                                       "samples or no positive time step", param="params")
                dt0 = float(self._dts[0]) if self._dts.size else 1.0  # set per log by the kernel
                opts = np.ascontiguousarray(np.stack([variant_options(p, dt0) for p in group]))
                part = np.empty((len(group), len(self._compiled), _N_STATS))
                def col(name, dtype, group=group):
                    return np.array([getattr(p, name) for p in group], dtype=dtype)

                kernel(db, psi, dpsi, norm, vert, self._bounds, self._dts, self._frames, self._ref, self._mask,
                       self._rate, self.use_rate,
                              col("th_gyro", np.float64), col("th_norm", np.float64), col("th_diff", np.float64),
                              col("mean_size", np.int64), col("period", np.int64), col("alpha_max", np.float64),
                              col("trust_step", np.float64),
                              np.array([p.heading == "absolute" for p in group], dtype=np.bool_),
                              col("hold", np.bool_), self.variant, opts, part)
                out[idx] = part
        finally:
            if self.threads is not None and kernel is _batch_kernel:
                numba.set_num_threads(previous)
        return out

    def values(self, sets: Sequence[FilterParams]) -> np.ndarray:
        """(K, n_objectives) float64 objective values of ``sets`` (see the class)."""
        sets = list(sets)
        stats = self.stats(sets)
        values = np.empty((len(sets), self.n_objectives))
        n_logs = len(self.logs)
        for j, p in enumerate(sets):
            per_log = np.empty(n_logs)
            not_ready = np.empty(n_logs)
            lag_num = lag_den = 0.0
            for c, i in enumerate(self._compiled):
                n, drift, s2, mx, ln, ld, nnr, nst, s2a = stats[j, c]
                per_log[i] = objective_of_pass(self.objective, int(n), drift, s2, mx, s2a)
                lag_num += ln
                lag_den += ld
                not_ready[i] = int(nnr) / max(1, int(nst))
            for i in self._checkpoint:
                lg = self.logs[i]
                out = filter_steps(lg.steps_for(p.tilt), p.for_times(lg.t), self.filter)
                per_log[i], not_ready[i] = checkpoint_log(lg.t, out["yaw"], out["ready"], lg.reference,
                                                          self.objective)
            values[j, 0] = aggregate_logs(per_log, self.aggregate)
            if self.second == "not_ready":
                values[j, 1] = float(np.mean(not_ready))
            elif self.second == "lag":
                values[j, 1] = abs(lag_num / lag_den) if lag_den > 0 else math.nan
        return values
