"""How far the variants beyond the thesis (design §10) take the filter: a measured comparison.

The configurations compared (:func:`configurations`): the thesis filter with ``tab4`` and
``tab6``; tuned thresholds only (the default search space); tuned thresholds + each
variant alone (its switch searched as a categorical parameter with its own parameters,
``--param variants=NAME``); all variants together (``variants=all``). Every tuned row is
an Optuna TPE study of ``trials`` trials with the thesis presets enqueued first, so a
tuned row never scores worse than the presets *on its training logs*.

Two evaluations, each scoring only logs the study never saw:

* :func:`compare_emulated` — the emulated suite, tuned on the training split (scenarios ×
  training seeds), scored on held-out seeds of the same scenarios and on held-out
  scenarios (all their seeds); the objective is design §7's heading RMSE.
* :func:`compare_broad` — the BROAD trials, leave one trial out: tuned on the other trials,
  scored on the left-out one with the benchmark's own heading metric (no offset removed;
  ``rmse_abs`` against the north-aligned truth, the number ``benchmark broad`` shows), so
  every trial gets a held-out score; a group's score is the mean of its trials', as the
  benchmark reports it.

Both run the one trial loop of ``yawtune optimise`` (:func:`tune`: ``run_batched`` on an
in-memory study) and score with the one canonical function (``score_sets``); nothing here
is a second copy of either.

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
    #: ``--param`` items of the row, e.g. ("timing=seconds",): the search space's, and for a
    #: preset the settings it is given (a preset in seconds: its 100 Hz meaning in s)
    items: tuple[str, ...] = ()

    @property
    def tuned(self) -> bool:
        return self.preset is None

    def space(self, items: Sequence[str] = ()) -> SearchSpace:
        extra = [f"variants={','.join(self.variants)}"] if self.variants else []
        return parse_space(list(items) + list(self.items) + extra)

    def settings(self) -> dict[str, str]:
        """The ``name=value`` items as settings of a preset row."""
        return dict(tuple(part.strip() for part in item.partition("=")[::2]) for item in self.items)


#: The time-constant blend as two configurations: open, with τ its one
#: searched parameter (the test is not read: the thresholds stay tab4's), and gated by the
#: plausibility test, τ searched with the thresholds and mean_size.
TIME_CONSTANT = Configuration("tuned time_constant (open)", items=(
    "blend=time_constant", "gate=false", "tau_mag=1:200", "th_gyro=0.5", "th_norm=0.1", "th_diff=0.2",
    "mean_size=100"))
TIME_CONSTANT_GATED = Configuration("tuned time_constant gated", items=(
    "blend=time_constant", "gate=true", "tau_mag=1:200"))
#: The blend gated by the field alone: the three thesis criteria off (1e9), the reference
#: criterion (|B| and dip against a learned reference, VQF's magnetic disturbance test)
#: holds the magnetometer out; τ its one searched parameter. At 286 Hz the thesis criteria
#: per filter period fail on nearly every period of a moving sensor (the gated row above is
#: then mostly the gyro), while a disturbing magnet changes |B| or the dip: this is the
#: configuration that generalises on BROAD (docs/variants.md, "Time-constant blend").
TIME_CONSTANT_FIELD = Configuration("tuned time_constant field-gated", items=(
    "blend=time_constant", "gate=true", "ref_criterion=true", "th_gyro=1e9", "th_norm=1e9", "th_diff=1e9",
    "tau_mag=1:200"))
#: the blend's configurations with one searched parameter (τ), in the order they are listed
BLEND_CONFIGURATIONS = (TIME_CONSTANT, TIME_CONSTANT_FIELD)


def configurations(variants: Sequence[str] | None = None) -> list[Configuration]:
    """tab4, tab6, tuned thresholds, tuned + each of ``variants`` alone (default: every
    switch of :data:`~yawtune.filters.params.VARIANT_SWITCHES`), tuned + all; with the
    blend among them also :data:`TIME_CONSTANT`, :data:`TIME_CONSTANT_GATED` and
    :data:`TIME_CONSTANT_FIELD`."""
    names = list(VARIANT_SWITCHES) if variants is None else list(variants)
    rows = [Configuration("thesis tab4", "tab4"), Configuration("thesis tab6", "tab6"),
            Configuration("tuned thresholds")]
    rows += [Configuration(f"tuned + {v}", variants=(v,)) for v in names]
    if "blend" in names:
        rows += [TIME_CONSTANT, TIME_CONSTANT_GATED, TIME_CONSTANT_FIELD]
    # last: the report's variants page quotes the last row as "all variants"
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
    #: BROAD: the held-out score of each fold, by its left-out trial's label
    heldout: dict[str, float] = field(default_factory=dict)


def tune(evaluator, space: SearchSpace, trials: int, seed: int | None, name: str = "tuned", *,
         sampler: str = "tpe", on_trial: Callable | None = None) -> FilterParams:
    """The best set of an in-memory study of ``trials`` trials over ``space``, run by the one
    trial loop of ``yawtune optimise`` (:func:`~yawtune.tuning.batched.run_batched`: the
    same seeded sampler, default multivariate TPE, batches of K sets through the
    :class:`~yawtune.filters.batch.BatchEvaluator` ``evaluator``, whose ``aggregate``
    combines the logs), with the thesis presets enqueued as its first trials (their values
    inside the searched ranges). ``on_trial`` is called with each finished trial."""
    import optuna

    from .batched import run_batched
    from .results import best_trial, preset_starts
    from .samplers import make_sampler

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = optuna.storages.InMemoryStorage()
    study = optuna.create_study(storage=storage, study_name=name,
                                directions=["minimize"] * evaluator.n_objectives)
    for start in preset_starts(space):
        study.enqueue_trial(start)
    run_batched(name, storage, space, evaluator, make_sampler(sampler, seed, evaluator.n_objectives), trials,
                seed=seed, on_trial=on_trial)
    best = best_trial(study)
    return space.params(best.params, name=name)


def _preset(name: str, settings: dict | None = None) -> FilterParams:
    return PRESETS[name].replace(**(settings or {}))


def heldout_scores(p: FilterParams, logs, objective: str) -> list[float]:
    """The canonical per-log score (``objective``, :func:`~yawtune.tuning.objective.score_sets`:
    what ``replay`` shows) of set ``p`` on ``logs``, NaN where a log has none."""
    from .objective import score_sets

    (entry,) = score_sets([p], list(logs), "thesis", objective)
    return [math.nan if r[objective] is None else float(r[objective]) for r in entry["per_log"]]


# ---- the emulated suite --------------------------------------------------------------------
def compare_emulated(train, heldout, *, trials: int = 200, seed: int = 0,
                     configs: Sequence[Configuration] | None = None,
                     progress: Callable[[str], None] | None = None) -> list[Row]:
    """Every configuration tuned on ``train`` and scored on ``heldout`` (tuning logs, see
    :func:`yawtune.tuning.suite_logs`), split by their ``split`` (held-out seeds /
    held-out scenarios). Scores: the per-log heading RMSE (design §7), mean ± std, n."""
    from ..filters.batch import BatchEvaluator

    configs = list(configs or configurations())
    ev_train = BatchEvaluator.from_logs(train, "thesis", "rmse")
    splits = sorted({tl.split for tl in heldout})
    rows = []
    for c in configs:
        if progress:
            progress(c.label)
        p = _preset(c.preset) if not c.tuned else tune(ev_train, c.space(), trials, seed)
        row = Row(c, [p])
        row.scores["train"] = Spread.of(heldout_scores(p, train, "rmse"))
        for s in splits:
            row.scores[s] = Spread.of(heldout_scores(p, [tl for tl in heldout if tl.split == s], "rmse"))
        rows.append(row)
    return rows


# ---- BROAD ---------------------------------------------------------------------------------
def broad_group(tl) -> str:
    """The benchmark group ('undisturbed', 'magnetic disturbance') of a BROAD tuning log."""
    from ..benchmark import trial_group

    return trial_group(Path(tl.label).stem, tl.prepared.log.meta.get("info", ""))


def compare_broad(trials, *, n_trials: int = 150, seed: int = 0,
                  configs: Sequence[Configuration] | None = None,
                  progress: Callable[[str], None] | None = None) -> list[Row]:
    """Leave one trial out over BROAD ``trials`` (tuning logs of BROAD files,
    :func:`yawtune.tuning.file_logs`): each configuration tuned on the other trials with
    the objective ``optimise`` uses there (``rmse_abs``, the benchmark's heading RMSE, with
    ``heading=absolute``), scored on the left-out one by the same canonical function as
    ``replay`` and ``benchmark broad``. Scores per group (mean ± std over its trials, n)
    and ``"all"``; ``Row.params`` has the set of each fold, in ``trials`` order."""
    from ..filters.batch import BatchEvaluator
    from .objective import resolve_objective

    configs = list(configs or configurations())
    trials = list(trials)
    rows = []
    for c in configs:
        if progress:
            progress(c.label)
        held: dict[str, float] = {}
        params = []
        for k, left in enumerate(trials):
            train = [t for j, t in enumerate(trials) if j != k]
            if c.tuned:
                objective, space = resolve_objective("auto", train, c.space())
                p = tune(BatchEvaluator.from_logs(train, "thesis", objective), space, n_trials, seed + k)
            else:
                objective = resolve_objective("auto", train)[0]
                p = _preset(c.preset, c.settings() | ({"heading": "absolute"} if objective == "rmse_abs" else {}))
            params.append(p)
            held[left.label] = heldout_scores(p, [left], objective)[0]
        row = Row(c, params, heldout=held)
        for g in dict.fromkeys(broad_group(t) for t in trials):
            row.scores[g] = Spread.of([held[t.label] for t in trials if broad_group(t) == g])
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
