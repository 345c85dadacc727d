"""The per-trial objective (one compiled pass per log) and the canonical scoring of whole sets."""

from __future__ import annotations

import math

import numpy as np

from ..errors import YawtuneError
from ..filters import FILTERS, run_filter
# the batch evaluator's objectives, checks and score pass, so that both evaluators compute the
# same numbers (OBJECTIVES and SECOND_OBJECTIVES are re-exported by yawtune.tuning)
from ..filters.batch import (AGGREGATES, CVAR_ALPHA, OBJECTIVES, SECOND_OBJECTIVES, aggregate_logs,  # noqa: F401
                             check_aggregate, check_objectives, objective_of_pass)
from ..filters.batch import BatchEvaluator, check_continuous, checkpoint_log, objective_of_scores
from .._aot import compiled
from ..scoring._pass import score_pass
from ..filters.params import FilterParams
from ..replay import score_run
from ..scoring import run_heading
from .logs import TuningLog


OBJECTIVE_UNITS = {"rmse": "deg", "rmse_abs": "deg", "drift": "deg", "max_abs": "deg", "not_ready": "fraction",
                   "lag": "s"}


#: ``--objective auto``: what :func:`resolve_objective` picks for the training logs
AUTO_OBJECTIVE = "auto"


def check_objective_choice(objective: str, second: str | None = None) -> None:
    """A YawtuneError naming the choices (``auto`` among them) when ``objective`` or
    ``second`` is not one; cheap, so the CLI asks before it reads any log."""
    if objective != AUTO_OBJECTIVE and objective not in OBJECTIVES:
        raise YawtuneError(f"choose {AUTO_OBJECTIVE}, {', '.join(OBJECTIVES)}", param="objective",
                           value=repr(objective))
    check_objectives(OBJECTIVES[0], second)


def resolve_objective(objective: str, logs: list[TuningLog], space=None):
    """The objective a study minimises, and its search space, for ``logs``.

    ``auto`` is ``rmse_abs`` when every log is scored against an orientation truth (BROAD,
    a motion-capture quaternion; with its heading offset removed when its frame is not
    north-aligned), so the study minimises the benchmark's own heading RMSE, and ``rmse``
    otherwise (the thesis's relative heading). ``rmse_abs`` compares
    absolute headings, so the filter must start from the magnetic heading: the space gets
    ``heading=absolute`` fixed (and a space that fixes ``heading=relative`` is refused).
    Returns (objective, space); ``space`` None stays None."""
    check_objective_choice(objective)
    if objective == AUTO_OBJECTIVE:
        full = bool(logs) and all(tl.reference.wrap_abs for tl in logs)
        objective = "rmse_abs" if full else "rmse"
    if objective != "rmse_abs" or space is None:
        return objective, space
    if any(r.name == "heading" for r in space.ranges):
        raise YawtuneError("{objective} rmse_abs compares absolute headings: fix heading=absolute instead of "
                           "searching it", param="objective")
    fixed = dict(space.fixed)
    if fixed.get("heading", "absolute") != "absolute":
        raise YawtuneError("{objective} rmse_abs compares absolute headings, so the filter must start from the "
                           "magnetic heading: drop heading=relative (or use rmse)", param="objective")
    return objective, space.with_fixed("heading", "absolute")


class Evaluator:
    """The objective over a set of tuning logs, for one filter.

    ``aggregate`` combines the per-log values into the first objective (mean, max or cvar:
    :func:`~yawtune.filters.batch.aggregate_logs`); the second objective is always the
    mean (not_ready) or the pooled lag.

    ``values(params)`` → a tuple of 1 or 2 floats (objective, second objective), both to
    be minimised; NaN when a log has no scored sample. Per call it runs only the
    filter stage over each log's cached sensor steps."""

    def __init__(self, logs: list[TuningLog], filter_name: str, objective: str, second: str | None = None,
                 aggregate: str = "mean"):
        if not logs:
            raise YawtuneError("no training logs to tune on")
        if filter_name not in FILTERS or not FILTERS[filter_name].uses_params:
            usable = [n for n, f in FILTERS.items() if f.uses_params]
            raise YawtuneError(f"choose one with thresholds: {', '.join(usable)}", param="filter_name",
                               value=repr(filter_name))
        check_objectives(objective, second)
        check_aggregate(aggregate)
        check_continuous(logs, objective, second, [tl.label for tl in logs])
        if second == "lag" and sum(float(np.sum(tl.rate[tl.reference.mask] ** 2)) for tl in logs) == 0.0:
            raise YawtuneError("{second} lag needs training logs with turns: the reference "
                               "heading never changes", param="second")
        self.logs = logs
        self.filter = filter_name
        self.objective = objective
        self.second = second
        self.aggregate = aggregate
        self._empty = np.zeros(1)
        self._scratch = np.empty((2, 0))
        self._batches: dict[int | None, BatchEvaluator] = {}

    @property
    def n_objectives(self) -> int:
        return 1 if self.second is None else 2

    def batch(self, threads: int | None = None) -> BatchEvaluator:
        """The :class:`~yawtune.filters.batch.BatchEvaluator` of these logs and objectives
        (bit-identical values), made once per thread count and kept here, so that forked
        workers inherit it ready (the suite's steps concatenated, the kernels loaded)."""
        if threads not in self._batches:
            self._batches[threads] = BatchEvaluator.from_logs(self.logs, self.filter, self.objective, self.second,
                                                              threads=threads, aggregate=self.aggregate)
        return self._batches[threads]

    def _work(self, n: int) -> np.ndarray:
        """The score pass's scratch (2, ≥ n), kept across logs and calls."""
        if self._scratch.shape[1] < n:
            self._scratch = np.empty((2, n))
        return self._scratch

    def values(self, params: FilterParams) -> tuple[float, ...]:
        per_log = np.empty(len(self.logs))
        lag_num = lag_den = 0.0
        not_ready = np.empty(len(self.logs))
        for k, tl in enumerate(self.logs):
            out = run_filter(self.filter, tl.prepared, params)
            ref = tl.reference
            heading = run_heading(out, ref)
            if ref.values is None:  # checkpoints: a handful of points, the library's own function
                per_log[k], not_ready[k] = checkpoint_log(tl.prepared.t, heading, out["ready"], ref, self.objective)
                continue
            use_rate = self.second == "lag"
            score = compiled(score_pass)  # its ahead-of-time build when installed (yawtune._aot)
            n, drift, s2, mx, ln, ld, nnr, nst, s2a, _, _ = score(heading, out["ready"], ref.values, ref.mask,
                                                                  tl.rate if use_rate else self._empty, use_rate,
                                                                  ref.wrap_abs, ref.find_offset,
                                                                  self._work(len(heading)), self._empty, False)
            per_log[k] = objective_of_pass(self.objective, n, drift, s2, mx, s2a)
            lag_num += ln
            lag_den += ld
            not_ready[k] = nnr / max(1, nst)
        first = aggregate_logs(per_log, self.aggregate)
        if self.second is None:
            return (first,)
        if self.second == "not_ready":
            return first, float(np.mean(not_ready))
        return first, (abs(lag_num / lag_den) if lag_den > 0 else math.nan)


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
            per_log.append({"log": tl.label, "split": tl.split, objective: objective_of_scores(s, objective),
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
