"""The tuner's results as typed records (JSON form: ``to_json()``, as ``--json`` prints it).

:class:`OptimiseResult` is what :func:`~yawtune.tuning.optimise` returns,
:class:`StudySummary` one entry of :func:`~yawtune.tuning.list_studies`,
:class:`StudyDetail` what :func:`~yawtune.tuning.show_study` returns. Values are finite
or None (a NaN score is None, as in the JSON).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..records import Record, plain


@dataclass(frozen=True)
class TrialView(Record):
    """One finished trial: its number, objective value(s) and searched parameters."""

    trial: int
    values: list[float | None]
    params: dict[str, Any]


@dataclass(frozen=True)
class BestTrial(TrialView):
    """The best trial of an optimisation; ``train_check`` is the canonical train score of
    its set (``score_run``), equal to ``values[0]``."""

    train_check: float | None = None
    _omit_if_none = ("train_check",)


@dataclass(frozen=True)
class TrialCounts(Record):
    """Trials of the study: finished, failed and running ones now; the target; how many
    had finished before this run; how many this run's workers finished."""

    finished: int
    failed: int
    running: int
    target: int
    before: int
    this_run: int


@dataclass(frozen=True)
class ResultRow(Record):
    """One parameter set of the result table (``optimised`` or a thesis preset).

    params           th_gyro, th_norm, th_diff (per filter period) and mean_size
    train, heldout   mean objective over the training / all held-out logs (unit: the
                     objective's), None when there are none
    gap              heldout − train
    by_split         mean objective per split; per_log: one entry per log
    second_by_split  the second objective per split (two-objective studies only)
    variants         the variant switches the set has on (the study's fixed ones, the
                     chosen configuration's: its presets have them too), None for none
    """

    name: str
    params: dict[str, Any]
    train: float | None
    heldout: float | None
    gap: float | None
    by_split: dict[str, float | None]
    per_log: list[dict[str, Any]]
    second_by_split: dict[str, float | None] | None = None
    variants: list[str] | None = None
    _omit_if_none = ("second_by_split", "variants")


@dataclass(frozen=True)
class HeldoutGain(Record):
    """How much better the optimised set is on the held-out logs than the best preset
    there (``gain`` in the objective's unit, ``gain_pct`` of the preset's score)."""

    best_preset: str
    preset_heldout: float | None
    optimised_heldout: float | None
    gain: float | None
    gain_pct: float | None


@dataclass(frozen=True)
class ScoreSpread(Record):
    """mean ± sd (ddof 1; 0 for one value) over ``n`` logs of a per-log objective, None
    when no log has a finite score."""

    mean: float | None
    sd: float | None
    n: int

    @classmethod
    def of(cls, values) -> ScoreSpread:
        import math

        import numpy as np

        v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=np.float64)
        if v.size == 0:
            return cls(None, None, 0)
        return cls(float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0, int(v.size))

    def text(self) -> str:
        """``4.12 ± 1.23``, or ``–`` without a score."""
        return "–" if self.mean is None else f"{self.mean:.3g} ± {self.sd:.2g}"


@dataclass(frozen=True)
class Verdict(Record):
    """The tuned set against the best thesis preset on logs it was not tuned on.

    basis       'cross-validated' (each training log scored by the set tuned without it)
                or 'held-out' (the held-out logs, scored by the study's best set)
    tuned       the tuned set's per-log objective over those logs (mean ± sd, n)
    best_preset the preset with the lowest mean there, ``preset`` its scores
    tuned_wins  the tuned mean is below the best preset's
    line        the one line ``optimise`` prints
    """

    basis: str
    objective: str
    tuned: ScoreSpread
    best_preset: str
    preset: ScoreSpread
    tuned_wins: bool
    line: str

    @classmethod
    def from_dict(cls, d: dict) -> Verdict:
        return cls(**{**d, "tuned": ScoreSpread(**d["tuned"]), "preset": ScoreSpread(**d["preset"])})


@dataclass(frozen=True)
class FoldScores(Record):
    """One fold of a cross-validation: the logs it held out, the seed of its study, the
    tuned set (tuned on the other folds) and its mean objective on the held-out logs, and
    each preset's there (in :attr:`CrossValidation.presets` order)."""

    fold: int
    heldout: list[str]
    seed: int | None
    tuned: float | None
    presets: list[float | None]
    params: dict[str, Any]


@dataclass(frozen=True)
class ConfigurationScores(Record):
    """One tuned configuration (which variant switches it searches) cross-validated:
    ``per_log`` the held-out score of each log (in :attr:`CrossValidation.logs` order) by
    the set tuned without it; ``tuned`` their mean ± sd; ``folds`` fold by fold."""

    label: str
    variants: list[str]
    tuned: ScoreSpread
    per_log: list[float | None]
    folds: list[FoldScores]

    @classmethod
    def from_dict(cls, d: dict) -> ConfigurationScores:
        return cls(**{**d, "tuned": ScoreSpread(**d["tuned"]), "folds": [FoldScores(**f) for f in d["folds"]]})


@dataclass(frozen=True)
class PresetScores(Record):
    """A thesis preset (with the study's fixed settings) on every cross-validated log."""

    name: str
    score: ScoreSpread
    per_log: list[float | None]

    @classmethod
    def from_dict(cls, d: dict) -> PresetScores:
        return cls(**{**d, "score": ScoreSpread(**d["score"])})


@dataclass(frozen=True)
class CrossValidation(Record):
    """A cross-validation over whole logs (:func:`~yawtune.tuning.cv.cross_validate`).

    folds          K (the number of folds made: at most the number of logs)
    logs           the labels of the logs, each one whole log (file, manifest entry or
                   emulated scenario#seed)
    configurations each tuned configuration; ``chosen`` the label of the one with the
                   lowest cross-validated mean (the one the final study tunes)
    verdict        the chosen configuration against the best preset
    """

    objective: str
    unit: str
    aggregate: str
    folds: int
    trials: int
    sampler: str
    seed: int | None
    logs: list[str]
    presets: list[PresetScores]
    configurations: list[ConfigurationScores]
    chosen: str
    verdict: Verdict

    @property
    def chosen_configuration(self) -> ConfigurationScores:
        return next(c for c in self.configurations if c.label == self.chosen)

    @classmethod
    def from_dict(cls, d: dict) -> CrossValidation:
        d = plain(d)
        return cls(**{**d, "presets": [PresetScores.from_dict(p) for p in d["presets"]],
                      "configurations": [ConfigurationScores.from_dict(c) for c in d["configurations"]],
                      "verdict": Verdict.from_dict(d["verdict"])})


@dataclass(frozen=True)
class Recommendation(Record):
    """The set ``optimise`` recommends (and writes as its TOML): ``optimised`` (the study's
    best set) or a thesis preset where the tuned set does not beat the best preset on logs
    it was not tuned on. ``basis``: the verdict that decided ('held-out', 'cross-validated'),
    None without one (then the tuned set, judged on its training logs only); ``reason`` one
    plain line."""

    set: str
    basis: str | None
    reason: str
    params: dict[str, Any]


@dataclass(frozen=True)
class OptimiseResult(Record):
    """What one ``optimise`` run found, and how the best set holds on held-out logs.

    ``heldout_gain``, ``pareto_front`` (two objectives), ``importances`` and
    ``params_file`` (the TOML written) exist only once a trial has finished."""

    study: str
    storage: str
    filter: str
    objective: str
    second_objective: str | None
    unit: str
    trials: TrialCounts
    suite: dict | None
    space: dict
    train_logs: list[dict]
    heldout_logs: list[dict]
    best: BestTrial | None
    table: list[ResultRow]
    heldout_gain: HeldoutGain | None = None
    pareto_front: list[TrialView] | None = None
    importances: dict[str, float] | str | None = None
    params_file: str | None = None
    elapsed_s: float = 0.0
    workers: int = 1
    sampler: str = "tpe"
    seed: int | None = None
    trials_per_s: float | None = None
    interrupted: bool = False
    aggregate: str = "mean"
    heldout_verdict: Verdict | None = None
    cross_validation: CrossValidation | None = None
    recommendation: Recommendation | None = None
    #: what went otherwise than asked without stopping the run (a worker killed while the
    #: others finished the trials), one line each
    warnings: list[str] | None = None
    _omit_if_none = ("pareto_front", "params_file", "heldout_verdict", "cross_validation", "recommendation",
                     "warnings")

    def to_json(self) -> dict:
        out = super().to_json()
        if self.best is None:  # nothing finished: no gain, front or importances to speak of
            for key in ("heldout_gain", "importances"):
                out.pop(key)
        return out

    @classmethod
    def from_dict(cls, d: dict) -> OptimiseResult:
        d = plain(d)
        best = d.get("best")
        gain = d.get("heldout_gain")
        front = d.get("pareto_front")
        hv, cv, rec = d.get("heldout_verdict"), d.get("cross_validation"), d.get("recommendation")
        return cls(**{**d, "trials": TrialCounts(**d["trials"]),
                      "best": None if best is None else BestTrial(**best),
                      "table": [ResultRow(**r) for r in d["table"]],
                      "heldout_gain": None if gain is None else HeldoutGain(**gain),
                      "pareto_front": None if front is None else [TrialView(**t) for t in front],
                      "heldout_verdict": None if hv is None else Verdict.from_dict(hv),
                      "cross_validation": None if cv is None else CrossValidation.from_dict(cv),
                      "recommendation": None if rec is None else Recommendation(**rec)})


@dataclass(frozen=True)
class StudySummary(Record):
    """One study of a storage (``study list``); ``yawtune``: made by yawtune optimise."""

    study: str
    objective: str | None
    second_objective: str | None
    directions: list[str]
    trials: int
    best: list[float | None] | None
    started: str | None
    yawtune: bool
    #: how the per-log scores combine into the first objective (mean, max, cvar); None: not yawtune's
    aggregate: str | None = None


@dataclass(frozen=True)
class StudyDetail(Record):
    """One study read back (``study show``): its yawtune configuration, trial counts by
    state, best trial, the ``top`` best trials, importances, and the Pareto front of a
    two-objective study."""

    study: str
    storage: str
    config: dict
    directions: list[str]
    counts: dict[str, int]
    best: TrialView | None
    top: list[TrialView]
    importances: dict[str, float] | str
    pareto_front: list[TrialView] | None = None
    #: what the last ``optimise`` run on the study found on logs the study was not tuned on,
    #: and the set it recommended (None for a study made before, or without held-out logs
    #: and ``--cv``: then ``recommendation`` is the tuned set, judged on its training logs)
    heldout_verdict: Verdict | None = None
    cross_validation: CrossValidation | None = None
    recommendation: Recommendation | None = None
    _omit_if_none = ("pareto_front", "heldout_verdict", "cross_validation", "recommendation")

    @classmethod
    def from_dict(cls, d: dict) -> StudyDetail:
        d = plain(d)
        best = d.get("best")
        front = d.get("pareto_front")
        hv, cv, rec = d.get("heldout_verdict"), d.get("cross_validation"), d.get("recommendation")
        return cls(**{**d, "best": None if best is None else TrialView(**best),
                      "top": [TrialView(**t) for t in d["top"]],
                      "pareto_front": None if front is None else [TrialView(**t) for t in front],
                      "heldout_verdict": None if hv is None else Verdict.from_dict(hv),
                      "cross_validation": None if cv is None else CrossValidation.from_dict(cv),
                      "recommendation": None if rec is None else Recommendation(**rec)})
