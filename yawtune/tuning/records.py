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
    """

    name: str
    params: dict[str, Any]
    train: float | None
    heldout: float | None
    gap: float | None
    by_split: dict[str, float | None]
    per_log: list[dict[str, Any]]
    second_by_split: dict[str, float | None] | None = None
    _omit_if_none = ("second_by_split",)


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
    _omit_if_none = ("pareto_front", "params_file")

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
        return cls(**{**d, "trials": TrialCounts(**d["trials"]),
                      "best": None if best is None else BestTrial(**best),
                      "table": [ResultRow(**r) for r in d["table"]],
                      "heldout_gain": None if gain is None else HeldoutGain(**gain),
                      "pareto_front": None if front is None else [TrialView(**t) for t in front]})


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
    _omit_if_none = ("pareto_front",)

    @classmethod
    def from_dict(cls, d: dict) -> StudyDetail:
        d = plain(d)
        best = d.get("best")
        front = d.get("pareto_front")
        return cls(**{**d, "best": None if best is None else TrialView(**best),
                      "top": [TrialView(**t) for t in d["top"]],
                      "pareto_front": None if front is None else [TrialView(**t) for t in front]})
