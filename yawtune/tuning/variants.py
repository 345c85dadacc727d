"""How far the variants beyond the thesis (SPEC §10) take the filter: a measured comparison.

The configurations compared (:func:`configurations`): the thesis filter with ``tab4`` and
``tab6``; tuned thresholds only (the default search space); tuned thresholds + each
variant alone (its switch searched as a categorical parameter with its own parameters,
``--param variants=NAME``); all variants together (``variants=all``). Every tuned row is
an Optuna TPE study of ``trials`` trials with the thesis presets enqueued first, so a
tuned row never scores worse than the presets *on its training logs*.

Two evaluations, each scoring only logs the study never saw:

* :func:`compare_emulated` — the emulated suite, tuned on the training split (scenarios ×
  training seeds), scored on held-out seeds of the same scenarios and on held-out
  scenarios (all their seeds); the objective is SPEC §7's heading RMSE.
* :func:`compare_broad` — the BROAD trials, leave one trial out: tuned on the other trials,
  scored on the left-out one with the benchmark's own heading metric (no offset removed;
  :mod:`yawtune.benchmark`), so every trial gets a held-out score; a group's score is the
  mean of its trials', as the benchmark reports it.

Each row reports mean, standard deviation and n over the held-out logs (emulated) or
trials (BROAD). ``benchmarks/bench_variants.py`` prints the tables; the report's page
"Variants beyond the thesis" runs the same functions with its own seeds.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..filters.params import PRESETS, VARIANT_SWITCHES, FilterParams
from .space import SearchSpace, parse_space


@dataclass(frozen=True)
class Configuration:
    """One compared row: a preset (not tuned) or a search space (tuned)."""

    label: str
    preset: str | None = None
    variants: tuple[str, ...] = ()

    @property
    def tuned(self) -> bool:
        return self.preset is None

    def space(self, items: Sequence[str] = ()) -> SearchSpace:
        extra = [f"variants={','.join(self.variants)}"] if self.variants else []
        return parse_space(list(items) + extra)


def configurations(variants: Sequence[str] | None = None) -> list[Configuration]:
    """tab4, tab6, tuned thresholds, tuned + each of ``variants`` alone (default: every
    switch of :data:`~yawtune.filters.params.VARIANT_SWITCHES`), tuned + all."""
    names = list(VARIANT_SWITCHES) if variants is None else list(variants)
    rows = [Configuration("thesis tab4", "tab4"), Configuration("thesis tab6", "tab6"),
            Configuration("tuned thresholds")]
    rows += [Configuration(f"tuned + {v}", variants=(v,)) for v in names]
    rows.append(Configuration("tuned + all variants", variants=tuple(VARIANT_SWITCHES)))
    return rows


@dataclass
class Spread:
    """mean ± std over n values (deg)."""

    mean: float
    std: float
    n: int

    @classmethod
    def of(cls, values) -> Spread:
        v = np.asarray([x for x in values if math.isfinite(x)], dtype=np.float64)
        if v.size == 0:
            return cls(math.nan, math.nan, 0)
        return cls(float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0, int(v.size))

    def __str__(self) -> str:
        return f"{self.mean:.2f} ± {self.std:.2f} (n={self.n})"


@dataclass
class Row:
    """One configuration's result: the parameters (per fold for BROAD) and the held-out scores."""

    config: Configuration
    params: list[FilterParams]
    scores: dict[str, Spread] = field(default_factory=dict)


def tune(values: Callable[[list[FilterParams]], np.ndarray], space: SearchSpace, trials: int, seed: int,
         batch: int = 16) -> FilterParams:
    """The best set of an in-memory TPE study of ``trials`` trials over ``space``.

    values  the objective of many sets at once: a list of K sets → (K,) or (K, 1) float64
            (lower is better; NaN counts as a failed trial)
    The thesis presets are its first trials (their values inside the searched ranges)."""
    import optuna

    from .results import preset_starts

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(sampler=optuna.samplers.TPESampler(seed=seed))
    for start in preset_starts(space):
        study.enqueue_trial(start)
    base = space.base()
    done = 0
    while done < trials:
        k = min(batch, trials - done)
        asked = [study.ask() for _ in range(k)]
        sets = [base.replace(**{r.name: r.suggest(tr) for r in space.ranges}, name="trial") for tr in asked]
        v = np.asarray(values(sets), dtype=np.float64).reshape(k, -1)[:, 0]
        for tr, x in zip(asked, v, strict=True):
            if math.isfinite(x):
                study.tell(tr, float(x))
            else:
                study.tell(tr, state=optuna.trial.TrialState.FAIL)
        done += k
    best = study.best_trial
    return base.replace(**{r.name: best.params[r.name] for r in space.ranges}, name="tuned")


def _preset(name: str, settings: dict | None = None) -> FilterParams:
    return PRESETS[name].replace(**(settings or {}))


# ---- the emulated suite --------------------------------------------------------------------
def _per_log_rmse(evaluator, p: FilterParams) -> np.ndarray:
    stats = evaluator.stats([p])[0]
    n = stats[:, 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, np.sqrt(stats[:, 2] / np.maximum(n, 1)), np.nan)


def compare_emulated(train, heldout, *, trials: int = 200, seed: int = 0,
                     configs: Sequence[Configuration] | None = None,
                     progress: Callable[[str], None] | None = None) -> list[Row]:
    """Every configuration tuned on ``train`` and scored on ``heldout`` (tuning logs, see
    :func:`yawtune.tuning.suite_logs`), split by their ``split`` (held-out seeds /
    held-out scenarios). Scores: the per-log heading RMSE (SPEC §7), mean ± std, n."""
    from ..filters.batch import BatchEvaluator

    configs = list(configs or configurations())
    ev_train = BatchEvaluator.from_logs(train, "thesis", "rmse")
    splits = sorted({tl.split for tl in heldout})
    ev_held = {s: BatchEvaluator.from_logs([tl for tl in heldout if tl.split == s], "thesis", "rmse")
               for s in splits}
    rows = []
    for c in configs:
        if progress:
            progress(c.label)
        p = _preset(c.preset) if not c.tuned else tune(ev_train.values, c.space(), trials, seed)
        row = Row(c, [p])
        row.scores["train"] = Spread.of(_per_log_rmse(ev_train, p))
        for s in splits:
            row.scores[s] = Spread.of(_per_log_rmse(ev_held[s], p))
        rows.append(row)
    return rows


# ---- BROAD ---------------------------------------------------------------------------------
def _new_workspace():
    from ..filters.thesis import Workspace

    return Workspace()


@dataclass
class BroadTrial:
    """One BROAD trial ready for many evaluations: the 6D path's sensor steps, and the
    heading reference R (n,) deg such that the benchmark's heading error of the thesis
    filter's heading Ψ is |wrap(Ψ − R)|: with the orientation R_z(Ψ − G − c)·q₆ (SPEC §6.1)
    and q₆ ⊗ q_true⁻¹ = R_z(h₆)·(an inclination), R = G + c − h₆."""

    name: str
    group: str
    steps: object
    reference: np.ndarray
    mask: np.ndarray
    # the kernel's output buffers, reused by each of the many evaluations of this trial
    workspace: object = field(default_factory=_new_workspace, repr=False, compare=False)

    @classmethod
    def load(cls, path: str | Path, calibration=None) -> BroadTrial:
        from ..attitude import quat_conj, quat_mul
        from ..benchmark import trial_group
        from ..io import load_log
        from ..io.broad import truth_quaternion
        from ..replay import PreparedLog

        path = Path(path)
        log = load_log(path)
        q_true = truth_quaternion(log)
        finite = np.all(np.isfinite(q_true), axis=1)
        mask = (log.array("movement") > 0.5) & finite
        pl = PreparedLog(log, calibration)
        sx = pl.sixd
        q_err = quat_mul(sx.quat, quat_conj(np.where(finite[:, None], q_true, 1.0)))
        h6 = np.degrees(2.0 * np.arctan2(q_err[:, 3], q_err[:, 0]))
        return cls(path.stem, trial_group(path.stem, log.meta.get("info", "")), pl.steps("corrected"),
                   sx.gyro_heading + sx.heading0 - h6, mask)

    def heading_rmse(self, p: FilterParams) -> float:
        """The benchmark's heading RMSE (deg) of the thesis filter with ``p`` (absolute heading)."""
        from ..filters.thesis import filter_steps

        yaw = filter_steps(self.steps, p.replace(heading="absolute"), workspace=self.workspace)["yaw"]
        e = (yaw[self.mask] - self.reference[self.mask] + 180.0) % 360.0 - 180.0
        return float(np.sqrt(np.mean(e * e))) if e.size else math.nan


def compare_broad(trials: Sequence[BroadTrial], *, n_trials: int = 150, seed: int = 0,
                  configs: Sequence[Configuration] | None = None,
                  progress: Callable[[str], None] | None = None) -> list[Row]:
    """Leave one trial out: each configuration tuned (mean heading RMSE) on the other
    trials, scored on the left-out one. Scores per group (mean ± std over its trials, n)
    and ``"all"``; ``Row.params`` has the set of each fold, in ``trials`` order."""
    configs = list(configs or configurations())
    rows = []
    for c in configs:
        if progress:
            progress(c.label)
        held: dict[str, float] = {}
        params = []
        for k, left in enumerate(trials):
            train = [t for j, t in enumerate(trials) if j != k]
            if c.tuned:
                def values(sets, train=train):
                    return np.array([np.mean([t.heading_rmse(p) for t in train]) for p in sets])

                p = tune(values, c.space(["heading=absolute"]), n_trials, seed + k)
            else:
                p = _preset(c.preset)
            params.append(p)
            held[left.name] = left.heading_rmse(p)
        row = Row(c, params)
        for g in dict.fromkeys(t.group for t in trials):
            row.scores[g] = Spread.of([held[t.name] for t in trials if t.group == g])
        row.scores["all"] = Spread.of(list(held.values()))
        rows.append(row)
    return rows


def format_table(rows: list[Row], columns: Sequence[str] | None = None, title: str = "") -> str:
    """A plain-text table: one line per configuration, ``mean ± std (n)`` per column."""
    columns = list(columns or rows[0].scores)
    width = max(len(r.config.label) for r in rows) + 2
    lines = [title] if title else []
    lines.append(" " * width + "  ".join(f"{c:>24s}" for c in columns))
    for r in rows:
        cells = "  ".join(f"{str(r.scores[c]) if c in r.scores else '–':>24s}" for c in columns)
        lines.append(f"{r.config.label:<{width}s}{cells}")
    return "\n".join(lines)
