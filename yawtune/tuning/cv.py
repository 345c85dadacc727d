"""Cross-validation over whole logs: does a tuned set beat the thesis presets on logs it
was not tuned on?

The training logs are split into K folds of whole logs (:func:`assign_folds`). For each
fold a study is tuned in memory on the other folds — the same search space, objective,
sampler, number of trials and aggregate as the real study, a seed derived from the
fold's (:func:`fold_seed`) — and the fold's logs are scored with the canonical scoring
(:func:`~yawtune.tuning.objective.score_sets`, the number ``replay --params`` and
``benchmark broad`` show) for the fold's tuned set and for every thesis preset. Every log
so gets one score from a set that never saw it; the cross-validated score of a
configuration is their mean ± sd over the logs (n = the number of logs).

What one *log* is, the unit a fold holds whole: a log file (``optimise LOGS``; its clean
windows and checkpoints are its own), a manifest entry, or one emulated scenario + seed of
the suite. Two tuning logs read from one file (the same :attr:`Log.source`) always share a
fold, so segments, windows or seeds of one log never straddle folds.

Several *configurations* (which variant switches are searched, as
:class:`~yawtune.tuning.variants.Configuration`) can be cross-validated at once; the one with
the lowest cross-validated mean is ``chosen`` — the choice of model by held-out score, not
by training score. A configuration's search space is the base space with only its own
switches (and their own parameters) searched (:func:`restrict_variants`), so any switch
the filter gains appears here without a change.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..errors import YawtuneError
from ..filters.params import VARIANT_PARAMS, VARIANT_SWITCHES
from .progress import Reporter, stage
from .records import ConfigurationScores, CrossValidation, FoldScores, PresetScores, ScoreSpread, Verdict
from .space import Choice, SearchSpace, parse_space
from .variants import BLEND_CONFIGURATIONS, Configuration


def log_key(tl) -> str:
    """What makes two tuning logs one log for the folds: the file (or emulated scenario and
    seed) they were read from, else the label."""
    source = getattr(getattr(tl.prepared, "log", None), "source", None)
    return str(source) if source and source != "<log>" else tl.label


def check_folds(folds, n_logs: int, *, param: str = "folds") -> int:
    """``folds`` as the number of folds to make (at most ``n_logs``: leave-one-log-out),
    refused when below 2 or when there are fewer than 2 logs."""
    if isinstance(folds, bool) or not isinstance(folds, int) or folds < 2:
        raise YawtuneError("give at least 2 folds (K ≥ number of logs: leave one log out)", param=param,
                           value=folds)
    if n_logs < 2:
        raise YawtuneError(f"cross-validation needs at least 2 training logs (a fold to tune on, one to score); "
                           f"there is {n_logs}: give more logs, or leave it out", param=param, value=folds)
    return min(folds, n_logs)


def assign_folds(logs, folds: int, seed: int | None = None, *, param: str = "folds") -> list[list[int]]:
    """The indices of ``logs`` in each of the K folds, every log whole (see :func:`log_key`).

    K ≥ the number of logs: leave one log out, fold i holding log i. Otherwise the logs are
    shuffled by ``seed`` (None: 0, so the folds are the same every run) and dealt round-robin,
    so fold sizes differ by at most one. Folds are listed by their first log; each fold's
    indices ascend."""
    keys = [log_key(tl) for tl in logs]
    groups = list(dict.fromkeys(keys))
    k = check_folds(folds, len(groups), param=param)
    if k == len(groups):
        order = groups
    else:
        rng = np.random.default_rng(0 if seed is None else seed)
        order = [groups[i] for i in rng.permutation(len(groups))]
    fold_of = {g: i % k for i, g in enumerate(order)}
    out = [[i for i, key in enumerate(keys) if fold_of[key] == f] for f in range(k)]
    return sorted(out, key=lambda members: members[0])


def fold_seed(seed: int | None, fold: int) -> int | None:
    """The sampler seed of fold ``fold`` (0-based): derived from the study's ``seed`` (None
    stays None: unseeded), distinct per fold and from the study's own."""
    return None if seed is None else (seed + 7919 * (fold + 1)) % 2**32


def restrict_variants(space: SearchSpace, switches: Sequence[str]) -> SearchSpace:
    """``space`` with only the variant switches in ``switches`` searched: the categorical
    search of every other switch (and the ranges of that switch's own parameters,
    :data:`~yawtune.filters.params.VARIANT_PARAMS`) dropped, so those variants stay off."""
    keep = set(switches)
    dropped = {r.name for r in space.ranges if isinstance(r, Choice) and r.name in VARIANT_SWITCHES
               and r.name not in keep}
    own_kept = {p for s in keep for p in VARIANT_PARAMS.get(s, ())}
    dropped |= {p for s in dropped for p in VARIANT_PARAMS.get(s, ()) if p not in own_kept}
    return SearchSpace(tuple(r for r in space.ranges if r.name not in dropped), space.fixed)


def searched_switches(space: SearchSpace) -> list[str]:
    """The variant switches ``space`` searches (categorically), in its order."""
    return [r.name for r in space.ranges if isinstance(r, Choice) and r.name in VARIANT_SWITCHES]


def candidate_configurations(space: SearchSpace) -> list[tuple[Configuration, SearchSpace]]:
    """The configurations ``optimise --cv`` chooses between for ``space``: the space itself
    when it searches no variant switch; else the thresholds alone, each searched switch
    alone and (with more than one) all of them together, as ``benchmarks/bench_variants.py``
    compares them."""
    switches = searched_switches(space)
    if not switches:
        return [(Configuration("tuned"), space)]
    rows = [(Configuration("tuned thresholds"), restrict_variants(space, ()))]
    rows += [(Configuration(f"tuned + {s}", variants=(s,)), restrict_variants(space, (s,))) for s in switches]
    if len(switches) > 1:
        rows.append((Configuration("tuned + " + ",".join(switches), variants=tuple(switches)), space))
    if "blend" in switches:
        # the blend's small spaces (τ alone), which the blend's full space (thresholds,
        # mean_size, τ and the gate searched together) overfits on a handful of logs
        rows += [(config, _with_fixed_of(config.space(), space)) for config in BLEND_CONFIGURATIONS]
    return rows


def _with_fixed_of(sub: SearchSpace, space: SearchSpace) -> SearchSpace:
    """``sub`` with the fixed settings of ``space`` that it neither searches nor fixes
    itself (heading=absolute on north-aligned logs, tilt, timing, …)."""
    own = set(sub.names) | {name for name, _ in sub.fixed}
    for name, value in space.fixed:
        if name not in own:
            sub = sub.with_fixed(name, value)
    return sub


def verdict(basis: str, objective: str, tuned: Sequence[float | None],
            presets: Sequence[tuple[str, Sequence[float | None]]]) -> Verdict:
    """The tuned set's per-log scores ``tuned`` against each preset's (name, per-log scores
    on the same logs): the best preset is the one with the lowest mean; the tuned set wins
    when its mean is below that."""
    t = ScoreSpread.of(tuned)
    spreads = [(name, ScoreSpread.of(v)) for name, v in presets]
    name, best = min(spreads, key=lambda ns: math.inf if ns[1].mean is None else ns[1].mean)
    wins = t.mean is not None and (best.mean is None or t.mean < best.mean)
    n = sum(1 for v in tuned if v is not None and math.isfinite(v))
    line = (f"{basis} {objective}: tuned {t.text()} vs best preset {name} {best.text()} (n = {n} "
            f"log{'s' if n != 1 else ''}): "
            + ("use the tuned set" if wins else f"use {name}, the tuned set does not beat it"))
    return Verdict(basis, objective, t, name, best, wins, line)


def _per_log(entry: dict, objective: str) -> list[float]:
    return [math.nan if r[objective] is None else float(r[objective]) for r in entry["per_log"]]


def _finite(values) -> list[float | None]:
    return [v if v is not None and math.isfinite(v) else None for v in values]


def cross_validate(logs, folds: int, configurations: Sequence[Configuration] | None = None, *,
                   space: SearchSpace | None = None, items: Sequence[str] = (), objective: str = "auto",
                   filter_name: str = "thesis", second: str | None = None, sampler: str = "tpe",
                   trials: int = 100, seed: int | None = None, aggregate: str = "mean", threads: int | None = None,
                   progress: Reporter | None = None, param: str = "folds") -> CrossValidation:
    """K-fold cross-validation over whole ``logs`` (:class:`~yawtune.tuning.TuningLog`), per
    configuration, with a :class:`~yawtune.tuning.records.Verdict` for the chosen one.

    configurations  tuned configurations (:class:`~yawtune.tuning.variants.Configuration`;
                    presets among them are skipped: every preset is scored anyway), each
                    searching ``items`` (``--param`` items) plus its variants; None: the
                    candidates of ``space`` (:func:`candidate_configurations`), or of
                    ``parse_space(items)``
    objective       as ``optimise``'s (auto: rmse_abs on north-aligned truths, else rmse)
    sampler, trials, seed, aggregate
                    of every fold's in-memory study (fold f's seed :func:`fold_seed`)
    threads         numba threads of the fold studies' batch evaluator (None: all)
    progress        reports one stage over every fold study's trials

    Returns a :class:`~yawtune.tuning.records.CrossValidation` (typed throughout)."""
    from ..filters.batch import BatchEvaluator, check_aggregate
    from .objective import OBJECTIVE_UNITS, resolve_objective, score_sets
    from .results import preset_sets
    from .variants import tune

    logs = list(logs)
    check_aggregate(aggregate)
    members = assign_folds(logs, folds, seed, param=param)
    if configurations is None:
        pairs = candidate_configurations(space if space is not None else parse_space(list(items)))
    else:
        pairs = [(c, c.space(items)) for c in configurations if c.tuned]
        if not pairs:
            raise YawtuneError("cross_validate: give at least one tuned configuration (a preset is scored anyway)")
    resolved = []
    for c, sp in pairs:
        obj, sp = resolve_objective(objective, logs, sp)
        resolved.append((c, sp))
    objective = obj
    # each configuration against the presets under its own switches (tab3 with the blend
    # for a blend configuration: preset_sets), as the study's result table compares them
    def key(p):  # one preset under the same settings is scored once
        return repr(sorted((k, v) for k, v in p.to_dict().items() if k != "name"))

    scores_of: dict[str, list] = {}
    presets_of = []
    for _c, sp in resolved:
        sets = preset_sets(sp)
        todo = [p for p in sets if key(p) not in scores_of]
        for p, e in zip(todo, score_sets(todo, logs, filter_name, objective) if todo else [], strict=True):
            scores_of[key(p)] = _per_log(e, objective)
        presets_of.append((sets, [scores_of[key(p)] for p in sets]))
    labels = [tl.label for tl in logs]
    results = []
    with stage(progress, "cross-validating", len(resolved) * len(members) * trials) as bar:
        for (c, sp), (_presets, preset_logs) in zip(resolved, presets_of, strict=True):
            held = [math.nan] * len(logs)
            fold_rows = []
            for f, idx in enumerate(members):
                inside = set(idx)
                train = [tl for i, tl in enumerate(logs) if i not in inside]
                test = [logs[i] for i in idx]
                ev = BatchEvaluator.from_logs(train, filter_name, objective, second, threads=threads,
                                              aggregate=aggregate)
                s = fold_seed(seed, f)
                p = tune(ev, sp, trials, s, name=f"fold {f + 1}", sampler=sampler,
                         on_trial=lambda _t: bar.advance())
                (entry,) = score_sets([p], test, filter_name, objective)
                for i, v in zip(idx, _per_log(entry, objective), strict=True):
                    held[i] = v
                fold_rows.append(FoldScores(
                    f + 1, [labels[i] for i in idx], s, _mean([held[i] for i in idx]),
                    [_mean([pl[i] for i in idx]) for pl in preset_logs], p.to_dict()))
            results.append(ConfigurationScores(c.label, list(c.variants), ScoreSpread.of(held), _finite(held),
                                               fold_rows))
    k = min(range(len(results)), key=lambda i: math.inf if results[i].tuned.mean is None else results[i].tuned.mean)
    chosen = results[k]
    presets, preset_logs = presets_of[k]
    v = verdict("cross-validated", objective, chosen.per_log,
                [(p.name, _finite(pl)) for p, pl in zip(presets, preset_logs, strict=True)])
    return CrossValidation(
        objective, OBJECTIVE_UNITS[objective], aggregate, len(members), trials, sampler, seed, labels,
        [PresetScores(p.name, ScoreSpread.of(pl), _finite(pl)) for p, pl in zip(presets, preset_logs, strict=True)],
        results, chosen.label, v)


def _mean(values) -> float | None:
    v = [x for x in values if x is not None and math.isfinite(x)]
    return float(np.mean(v)) if len(v) == len(values) and v else None


def chosen_space(cv: CrossValidation, space: SearchSpace) -> SearchSpace:
    """The search space of ``cv``'s chosen configuration within ``space`` (the final study's)."""
    return next(sp for c, sp in candidate_configurations(space) if c.label == cv.chosen)
