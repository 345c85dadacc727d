"""The report's inputs and its one evaluation cache: the optimised set (a study read back, a
TOML file, or a short study run here) and every emulated log and filter run, each made once."""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import YawtuneError
from ..filters import FILTERS
from ..filters.params import PRESETS as _PRESET_SETS
from ..filters.params import FilterParams
from ..tuning.space import DEFAULT_RANGES

PRESETS = tuple(_PRESET_SETS)  # the thesis's sets, tab3 … tab6
#: the parameters the thesis tunes (criteria 1–3 and the mean filter), as the tuner searches them by default
THESIS_TUNED = tuple(DEFAULT_RANGES)
BASELINES = ("gyro", "concept1", "reject", "dcm")


# ---- the optimised set (with pages/variants.py, the only places that use yawtune.tuning) --
@dataclass(frozen=True)
class OptimisedSet:
    """The optimised parameter set and what the report shows of its study.

    params       the set (named "optimised")
    source       where it comes from, for the title page and the captions
    history      [(trial number, first objective)] of the study's finished trials
    pareto       [(v1, v2)] of a two-objective study, else None
    importances  {parameter: importance} or the reason there are none
    table        the short study's rows against the presets (tuning's typed ResultRow), else []
    train_seeds  the emulated seeds it was trained on, () where not known
    objective    the study's first objective; train_value its best value on its training logs;
                 second_objective its second (the Pareto front's y axis), None for one objective
    verdicts     the lines optimise printed of the tuned set against the best preset on logs it
                 was not tuned on (held-out, cross-validated), () where none were judged
    recommendation  the line saying which set optimise recommended and why ("" where unknown)"""

    params: FilterParams
    source: str
    history: list = field(default_factory=list)
    pareto: list | None = None
    importances: dict | str = ""
    table: list = field(default_factory=list)
    train_seeds: tuple[int, ...] = ()
    objective: str = "rmse"
    second_objective: str | None = None
    train_value: float | None = None
    verdicts: tuple[str, ...] = ()
    recommendation: str = ""


#: the training seeds of the report's own short study (quick, default)
STUDY_TRAIN_SEEDS = {True: (101,), False: (101, 102)}


def run_optimisation(*, study: str | None, params: str | Path | None, seed: int, quick: bool,
                     heldout_seeds: tuple[int, ...], storage: str | None = None,
                     logs: Evaluation | None = None) -> OptimisedSet:
    """The optimised set: study given → read that study back (in ``storage``, default
    reports/yawtune.db; its storage opened once); params given → that TOML (no history);
    neither → a short study here (TPE, seeded) on training seeds 101(,102) of every
    scenario at its own duration, held out: the report's seeds. ``logs``: the report's
    cache, whose emulated logs the short study trains and is held out on (else it emulates
    its own)."""
    from .. import tuning

    given = given_set(study=study, params=params, storage=storage)
    if given is not None:
        return given
    trials = 8 if quick else 60
    train_seeds = STUDY_TRAIN_SEEDS[quick]
    suite = tuning.THESIS_SUITE.with_changes(train_seeds=train_seeds, heldout_seeds=heldout_seeds)
    train, held = tuning.suite_logs(suite) if logs is None else logs.suite_logs(suite)
    with tempfile.TemporaryDirectory() as tmp:
        # a journal file: opening a new SQLite study storage builds its schema, 0.5 s a time
        storage = f"journal:{Path(tmp) / 'report.log'}"
        summary = tuning.optimise(train, held, trials=trials, storage=storage, study_name="report", seed=seed,
                                  out=None, suite=suite)
        if summary.interrupted:  # the study stops cleanly on Ctrl-C; the report stops with it
            raise KeyboardInterrupt
        hist = tuning.read_study("report", storage)[2]
    p = FilterParams.from_dict(summary.best.params).replace(name="optimised")
    return OptimisedSet(p, (f"a short study run by this report: {trials} trials (TPE, seed {seed}), objective rmse "
                            f"vs truth, trained on seeds {', '.join(map(str, train_seeds))} of every scenario "
                            f"(each at its own duration), held out: the report's seeds"),
                        hist, None, summary.importances or "", summary.table, train_seeds,
                        verdicts=tuple(v.line for v in (summary.heldout_verdict,) if v is not None),
                        recommendation="" if summary.recommendation is None else summary.recommendation.reason)


def given_set(*, study: str | None, params: str | Path | None, storage: str | None = None) -> OptimisedSet | None:
    """The optimised set given to the report: the best set of ``study`` (in ``storage``) or
    the TOML ``params``, read and checked now (a missing or bad one is refused before the
    report emulates anything); None when neither is given (the report runs its own study)."""
    from .. import tuning
    from ..tuning.objective import OBJECTIVE_UNITS

    if params is None and study is None:
        return None
    if params is not None:
        p = FilterParams.from_toml(params).replace(name="optimised")
        return OptimisedSet(p, f"parameters from {params}", importances="no study (parameters given as a file)")
    shown, best_set, hist = tuning.read_study(study, storage)  # a typed StudyDetail
    if shown.best is None:
        raise YawtuneError("the study has no finished trial", param="study", value=study)
    # the study's own set: its best values on top of its fixed settings (what optimise wrote)
    p = best_set.replace(name="optimised")
    pareto = [tuple(t.values[:2]) for t in shown.pareto_front] if shown.pareto_front else None
    objective = shown.config.get("objective") or "objective"
    best = (f"best trial #{shown.best.trial}, train {objective} {shown.best.values[0]:.6g}"
            + (f" {OBJECTIVE_UNITS[objective]}" if objective in OBJECTIVE_UNITS else ""))
    verdicts = tuple(v.line for v in (shown.heldout_verdict,
                                      None if shown.cross_validation is None else shown.cross_validation.verdict)
                     if v is not None)
    return OptimisedSet(p, f"study {study!r} in {shown.storage} ({best})", hist, pareto, shown.importances,
                        objective=objective, second_objective=shown.config.get("second_objective"),
                        train_value=shown.best.values[0], verdicts=verdicts,
                        recommendation="" if shown.recommendation is None else shown.recommendation.reason)


# ---- evaluation -----------------------------------------------------------------------------
def peer_filters() -> list[str]:
    """The registered filters beyond the baselines and the thesis filter (vqf, fusion, …)."""
    return [n for n in FILTERS if n not in BASELINES and n != "thesis"]


@dataclass(frozen=True)
class RunKey:
    """What one replay depends on: the emulated log (scenario, seed, duration in s or None for
    the scenario's own) and the filter with the parameter values it runs with (None for a
    filter without parameters). Parameter sets compare by value, not by name, so the scenario's
    preset and the same preset asked for by name are one run."""

    scenario: str
    seed: int
    filter: str
    params: FilterParams | None
    duration: float | None = None


@dataclass(frozen=True)
class FilterRun:
    """One filter replayed on one emulated log: its outputs ({name: (n,) array}, yaw in deg;
    None for a run scored in another process) and its scores against the emulator's truth
    (design §7, ``drift`` in deg)."""

    outputs: dict | None
    scores: dict


class Evaluation:
    """The report's one evaluation cache: emulated logs per :class:`EmulationSpec` (the
    summary's, the figures', the report's study and the variants page's: one emulation
    each) and filter runs per :class:`RunKey`, each computed once for all pages.

    ``optimised`` and ``train_seeds`` may be set after the logs are emulated: the report's
    own study trains on logs of this cache."""

    def __init__(self, seeds: tuple[int, ...], optimised: FilterParams | None, train_seeds=()) -> None:
        self.seeds = seeds
        self.train_seeds = tuple(train_seeds)
        self.optimised = optimised
        self._logs: dict = {}
        self._runs: dict[RunKey, FilterRun | None] = {}
        self._scoring: list[tuple] = []

    def emulate_all(self, specs, on_log=None, meanwhile=None) -> None:
        """Emulate the logs of ``specs`` (:class:`~yawtune.emulator.many.EmulationSpec`) not yet
        cached, side by side on every core (:func:`~yawtune.emulator.many.emulate_many`, which
        calls ``meanwhile()`` here beside its workers)."""
        from ..emulator.many import emulate_many
        from ..replay import PreparedLog

        missing = list(dict.fromkeys(sp for sp in specs if self._key(sp) not in self._logs))
        for sp, log in zip(missing, emulate_many(missing, on_log=on_log, meanwhile=meanwhile), strict=True):
            self._logs[self._key(sp)] = PreparedLog(log)

    @staticmethod
    def _key(spec) -> tuple:
        return spec.scenario, spec.seed, spec.duration, spec.control_yaw

    def prepared(self, scenario: str, seed: int, duration: float | None = None, control_yaw: str = "scenario"):
        from ..emulator.many import EmulationSpec

        spec = EmulationSpec(scenario, seed, duration, control_yaw)
        if self._key(spec) not in self._logs:
            self.emulate_all([spec])
        return self._logs[self._key(spec)]

    def suite_logs(self, suite):
        """(train, held-out) tuning logs of ``suite`` (:func:`yawtune.tuning.suite_logs`), made
        of this cache's logs: a log the summary also shows is emulated once."""
        from ..emulator.many import EmulationSpec
        from ..tuning import suite_logs

        def emulated(keys: list[tuple]) -> list:
            self.emulate_all([EmulationSpec(*k) for k in keys])
            return [self.prepared(*k) for k in keys]

        return suite_logs(suite, emulated=emulated)

    def params(self, scenario: str, which: str | None) -> FilterParams:
        from ..emulator import get_scenario

        if which in ("optimised", "optimised train"):
            return self.optimised
        return FilterParams.preset(which or get_scenario(scenario).preset)

    def run(self, scenario: str, seed: int, name: str, which: str | None = None, duration=None,
            outputs: bool = True) -> FilterRun | None:
        """Outputs and scores of one filter/parameter set, or None where the filter cannot run.
        ``outputs=False``: the scores are enough (a run scored in a forked process by
        :meth:`start_scoring` has no outputs here; asked for them, it is run here)."""
        key = self._run_key(scenario, seed, name, which, duration)
        run = self._runs.get(key, False)
        if run is False or (outputs and run is not None and run.outputs is None):
            from ..filters import run_filter
            from ..replay import score_run

            pr = self.prepared(scenario, seed, duration)
            try:
                out = run_filter(name, pr, self.params(scenario, which))
            except (YawtuneError, ImportError, ValueError):
                self._runs[key] = None
                return None
            ref = pr.reference("truth")
            scores = score_run(pr, name, key.params, out, ref)
            self._runs[key] = run = FilterRun(out, scores)
        return run

    def _run_key(self, scenario: str, seed: int, name: str, which: str | None, duration=None) -> RunKey:
        p = self.params(scenario, which)
        return RunKey(scenario, seed, name, p if FILTERS[name].uses_params else None, duration)

    def start_scoring(self, jobs: list[tuple]):
        """Score the runs ``jobs`` [(scenario, seed, filter[, duration])] of filters that take the
        scenario's preset or none (the peers) in a forked process, while this one goes on
        (their outputs stay there: the summary needs only their scores). Returns a
        :class:`~yawtune.report.forked.ForkedCall`; :meth:`take_scores` puts its scores here."""
        from .forked import ForkedCall

        jobs = [(*j, None)[:4] for j in jobs]
        jobs = [j for j in jobs if self._run_key(j[0], j[1], j[2], None, j[3]) not in self._runs]
        self._scoring = jobs
        return ForkedCall("scoring the peer filters", self._scores_of, jobs)

    def _scores_of(self, jobs: list[tuple]) -> list[dict | None]:
        scores = []
        for scenario, seed, name, duration in jobs:
            r = self.run(scenario, seed, name, duration=duration, outputs=False)
            scores.append(None if r is None else r.scores)
            self._runs.clear()  # in the child: only the scores go back, the outputs need not stay
        return scores

    def take_scores(self, call) -> None:
        """The scores of :meth:`start_scoring`'s runs, once they are done."""
        for job, scores in zip(self._scoring, call.result(), strict=True):
            key = self._run_key(job[0], job[1], job[2], None, job[3])
            self._runs[key] = None if scores is None else FilterRun(None, scores)
        self._scoring = []

    def drifts(self, scenario: str, name: str, which: str | None = None) -> np.ndarray:
        """|drift| vs truth (deg) per report seed — per training seed for 'optimised train'."""
        vals = []
        for s in (self.train_seeds if which == "optimised train" else self.seeds):
            r = self.run(scenario, s, name, which, outputs=False)
            if r is None or r.scores.get("drift") is None:
                return np.array([])
            vals.append(abs(r.scores["drift"]))
        return np.array(vals)
