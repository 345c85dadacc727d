"""The result table: the best set against the thesis presets, on train and held-out logs."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InternalError
from ..fileio import write_atomic
from ..records import plain
from ..filters.params import PARAM_NAMES, PRESETS, FilterParams
from ..filters.timing import FIRMWARE_RATE_HZ
from .space import DEFAULT_RANGES, SearchSpace
from .suite import SPLIT_TRAIN
from .storage import describe_storage, _one_line

if TYPE_CHECKING:
    from .objective import Evaluator


def _tunable(p: FilterParams) -> dict:
    # the four the thesis tunes; a set in seconds says so (a samples set's entry is as before)
    return ({k: getattr(p, k) for k in DEFAULT_RANGES} | ({"timing": p.timing} if p.timing != "samples" else {}))


def preset_sets(space: SearchSpace) -> list[FilterParams]:
    """tab3…tab6 with the study's fixed non-threshold settings (period, tilt, the variant
    switches, …): what the study's own set is compared with. A preset with a variant
    switched on is named for it ("tab3 (+blend)"), so a table never shows two numbers for
    one "tab3". The presets stay in samples (their 100 Hz meaning) in a space in seconds:
    its settings are taken at 100 Hz."""
    keep = set(DEFAULT_RANGES)
    settings = {k: v for k, v in dataclasses.asdict(space.base().at_rate(FIRMWARE_RATE_HZ)).items()
                if k not in keep and k != "name" and k in PARAM_NAMES}
    out = []
    for n, p in PRESETS.items():
        q = p.replace(**settings)
        out.append(q.replace(name=n + (f" (+{'+'.join(q.variants_on)})" if q.variants_on else "")))
    return out


def preset_starts(space: SearchSpace) -> list[dict]:
    """The thesis presets as starting points of a new study (enqueued as its first
    trials): their searched values, where they lie in the searched ranges. So a study
    starts from the hand-tuned sets and never ends worse than the best of them on its
    training logs. Duplicates (presets that differ only in fixed parameters) are dropped."""
    starts: list[dict] = []
    seconds = space.base().timing == "seconds"
    for preset in PRESETS.values():
        p = preset.in_seconds() if seconds else preset  # a space in seconds starts from them in s
        values = {}
        for r in space.ranges:
            v = r.start(getattr(p, r.name))
            if v is not None:
                values[r.name] = v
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
    import warnings

    try:
        target = None if len(study.directions) == 1 else (lambda t: t.values[0])
        # a degenerate study (few trials, equal scores) makes PED-ANOVA warn on stderr that the
        # importances are all equal: then they say nothing, and the reason is given instead
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            imp = optuna.importance.get_param_importances(study, target=target)
    except Exception as exc:  # noqa: BLE001 - Optuna raises several kinds for degenerate studies
        return f"not available: {_one_line(exc)}"
    # (with a target, a Pareto study's first objective, Optuna also warns that low values are
    # sought, which is what every yawtune objective means: not a reason, and not shown)
    said = [w for w in caught if issubclass(w.category, UserWarning)
            and "PedAnovaImportanceEvaluator computes" not in str(w.message)]
    if said:
        return f"not available: {_one_line(said[0].message)}"
    return {k: float(v) for k, v in imp.items()}


#: study user attribute: what the last optimise run found on unseen logs and recommended
#: (``heldout_verdict``, ``cross_validation``, ``recommendation``: their JSON), for
#: ``study show`` and ``report --study``
RESULT_ATTR = "yawtune_result"


def _summarise(study, evaluator: Evaluator, train, heldout, space, suite, out, storage, cv=None) -> dict:
    from optuna.trial import TrialState

    from .objective import OBJECTIVE_UNITS, aggregate_logs, score_sets  # numba: not for `yawtune study list`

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
        "aggregate": evaluator.aggregate,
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
        if p.variants_on:
            row["variants"] = list(p.variants_on)
        rows.append(row)
    summary["table"] = rows
    if bt is not None:
        # the objective the study minimised equals the canonical train score of its best set
        # (the per-log scores combined as the study combined them: for the mean, the train column)
        objective = evaluator.objective
        train_logs = [r[objective] for r in rows[0]["per_log"] if r["split"] == SPLIT_TRAIN]
        train_check = rows[0]["train"] if evaluator.aggregate == "mean" else \
            aggregate_logs(train_logs, evaluator.aggregate) if train_logs else None
        summary["best"]["train_check"] = train_check
        check_rescore(study.study_name, objective, bt.values[0], train_check)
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
        held_verdict = _heldout_verdict(rows, objective)
        chosen, rec = recommend(best, sets[1:], held_verdict, cv)
        summary.update(heldout_verdict=held_verdict, cross_validation=cv, recommendation=rec)
        # kept with the study for `study show`, `study export` and `report --study`
        study.set_user_attr(RESULT_ATTR, finite({"heldout_verdict": None if held_verdict is None else
                                                 held_verdict.to_json(),
                                                 "cross_validation": None if cv is None else cv.to_json(),
                                                 "recommendation": rec.to_json()}))
        if out is not None:
            write_params(chosen, out, study=study.study_name, objective=objective,
                         value=bt.values[0], storage=describe_storage(storage), aggregate=evaluator.aggregate,
                         recommendation=rec, verdicts=[v for v in (held_verdict, None if cv is None else
                                                                   cv.verdict) if v is not None], cv=cv)
            summary["params_file"] = str(out)
    return summary


def _heldout_verdict(rows: list[dict], objective: str):
    """The study's best set against the presets on the held-out logs (None without any)."""
    from .cv import verdict

    def held(row):
        return [r[objective] for r in row["per_log"] if r["split"] != SPLIT_TRAIN]

    if not held(rows[0]):
        return None
    return verdict("held-out", objective, held(rows[0]), [(r["name"], held(r)) for r in rows[1:]])


def recommend(best: FilterParams, presets: list[FilterParams], heldout_verdict=None, cv=None):
    """(the set to write, its :class:`~.records.Recommendation`): the tuned set ``best``,
    or the best preset of the first verdict it does not win — on the held-out logs (logs no
    study saw), else the cross-validated ones."""
    from .records import Recommendation

    verdicts = [v for v in (heldout_verdict, None if cv is None else cv.verdict) if v is not None]
    for v in verdicts:
        if not v.tuned_wins:
            p = next(q for q in presets if q.name == v.best_preset)
            reason = (f"recommended: the thesis preset {p.name}, not the tuned set, which does not beat it on the "
                      f"{v.basis} logs; the tuned set stays in the study as its best trial")
            return p, Recommendation(p.name, v.basis, reason, p.to_dict())
    if verdicts:
        reason = ("recommended: the tuned set, which beats the best preset on the "
                  + " and the ".join(v.basis for v in verdicts) + " logs")
    else:
        reason = ("recommended: the tuned set, judged on its training logs only (hold logs out or "
                  "cross-validate to see whether it beats the presets on logs it was not tuned on)")
    return best, Recommendation(best.name, verdicts[0].basis if verdicts else None, reason, best.to_dict())


#: how far (relative) a study's value and the canonical re-score of its best set may differ
RESCORE_TOLERANCE = 1e-9


def check_rescore(study_name: str, objective: str, value: float, rescored: float | None) -> None:
    """Refuse a study whose best value is not what the canonical scoring gives its set on
    the training logs: the study then minimised another function than the one every other
    command shows, and its "best" set must not be written (:class:`InternalError`)."""
    if rescored is None and not math.isfinite(value):
        return
    if rescored is not None and math.isfinite(value) and math.isfinite(rescored) and \
            abs(value - rescored) <= RESCORE_TOLERANCE * max(abs(value), abs(rescored)):
        return
    raise InternalError(f"study {study_name!r}: its best {objective} {value!r} is not the canonical re-score of its "
                        f"set on the training logs ({rescored!r}); nothing was written, please report this")


def write_params(params: FilterParams, path: str | Path, *, study: str, objective: str, value: float,
                 storage: str, aggregate: str = "mean", recommendation=None, verdicts=(), cv=None,
                 note: str | None = None) -> Path:
    """Write ``params`` as TOML (atomically) with a comment naming where they came from.

    ``recommendation`` (a :class:`~.records.Recommendation`) says why ``params`` is the set
    written (a preset when the tuned set does not beat it); ``verdicts`` and ``cv`` (a
    :class:`~.records.CrossValidation`) are written after ``[filter]`` as ``[[verdict]]`` and
    ``[cross_validation]`` tables, which :meth:`FilterParams.from_toml` does not read.
    ``note`` is one more comment line."""
    from .objective import OBJECTIVE_UNITS

    combined = {"mean": "mean", "max": "worst", "cvar": "cvar, the mean of the worst half,"}[aggregate]
    train = (f"train {objective} = {value:.6g} {OBJECTIVE_UNITS[objective]} ({combined} over the training logs)"
             if math.isfinite(value) else f"train {objective}: not finite (no trial gave a finite score)")
    if recommendation is not None and recommendation.set != "optimised" and params.name != "optimised":
        head = (f"# {recommendation.set}: the set yawtune optimise recommends for study {study!r} in {storage}\n"
                + "".join(f"# {v.line}\n" for v in verdicts)
                + f"# {recommendation.reason}\n"
                + f"# (its {train}; `yawtune study export {study}` writes it)\n")
    else:
        head = f"# optimised by yawtune optimise: study {study!r} in {storage}\n# {train}\n"
        head += "".join(f"# {v.line}\n" for v in verdicts)
    if note:
        head += f"# {note}\n"
    tail = "".join(_verdict_toml(v) for v in verdicts) + ("" if cv is None else _cv_toml(cv))
    return write_atomic(path, head + params.to_toml() + tail, param="out")


def _toml_value(v) -> str:
    import json

    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # a JSON string is a TOML basic string
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if v is None:
        return "nan"  # (only numbers are ever missing: a score no log had)
    return repr(float(v)) if isinstance(v, float) else str(v)


def _verdict_toml(v) -> str:
    lines = ["", "[[verdict]]", f"basis = {_toml_value(v.basis)}", f"objective = {_toml_value(v.objective)}",
             f"tuned_mean = {_toml_value(v.tuned.mean)}", f"tuned_sd = {_toml_value(v.tuned.sd)}",
             f"best_preset = {_toml_value(v.best_preset)}", f"preset_mean = {_toml_value(v.preset.mean)}",
             f"preset_sd = {_toml_value(v.preset.sd)}", f"logs = {v.tuned.n}",
             f"tuned_wins = {_toml_value(v.tuned_wins)}", f"line = {_toml_value(v.line)}"]
    return "\n".join(lines) + "\n"


def _cv_toml(cv) -> str:
    """The cross-validation's per-fold numbers of its chosen configuration as TOML tables."""
    lines = ["", "[cross_validation]", f"folds = {cv.folds}", f"aggregate = {_toml_value(cv.aggregate)}",
             f"trials = {cv.trials}", f"sampler = {_toml_value(cv.sampler)}",
             *([] if cv.seed is None else [f"seed = {cv.seed}"]),
             f"chosen = {_toml_value(cv.chosen)}", f"presets = {_toml_value([p.name for p in cv.presets])}"]
    for c in cv.configurations:
        lines += ["", "[[cross_validation.configuration]]", f"label = {_toml_value(c.label)}",
                  f"variants = {_toml_value(c.variants)}", f"tuned_mean = {_toml_value(c.tuned.mean)}",
                  f"tuned_sd = {_toml_value(c.tuned.sd)}", f"logs = {c.tuned.n}"]
    for f in cv.chosen_configuration.folds:
        lines += ["", "[[cross_validation.fold]]", f"fold = {f.fold}", f"heldout = {_toml_value(f.heldout)}",
                  f"tuned = {_toml_value(f.tuned)}", f"presets = {_toml_value(f.presets)}"]
    return "\n".join(lines) + "\n"

def finite(obj):
    """``obj`` with every non-finite float replaced by None (JSON has no NaN), tuples as
    lists: :func:`yawtune.records.plain`."""
    return plain(obj)
