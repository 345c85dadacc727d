"""The result table: the best set against the thesis presets, on train and held-out logs."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InternalError
from ..fileio import write_atomic
from ..filters.params import PARAM_NAMES, PRESETS, FilterParams
from ..filters.timing import FIRMWARE_RATE_HZ
from .space import SearchSpace
from .suite import SPLIT_TRAIN
from .storage import describe_storage, _one_line

if TYPE_CHECKING:
    from .objective import Evaluator


def _tunable(p: FilterParams) -> dict:
    # a set in seconds says so (a samples set's entry is as before)
    return ({k: getattr(p, k) for k in ("th_gyro", "th_norm", "th_diff", "mean_size")}
            | ({"timing": p.timing} if p.timing != "samples" else {}))


def preset_sets(space: SearchSpace) -> list[FilterParams]:
    """tab3…tab6 with the study's fixed non-threshold settings (period, tilt, …). The presets
    stay in samples (their 100 Hz meaning) in a space in seconds: its settings are taken
    at 100 Hz."""
    keep = {"th_gyro", "th_norm", "th_diff", "mean_size"}
    settings = {k: v for k, v in dataclasses.asdict(space.base().at_rate(FIRMWARE_RATE_HZ)).items()
                if k not in keep and k != "name" and k in PARAM_NAMES}
    return [PRESETS[n].replace(**settings, name=n) for n in ("tab3", "tab4", "tab5", "tab6")]


def preset_starts(space: SearchSpace) -> list[dict]:
    """The thesis presets as starting points of a new study (enqueued as its first
    trials): their searched values, where they lie in the searched ranges. So a study
    starts from the hand-tuned sets and never ends worse than the best of them on its
    training logs. Duplicates (presets that differ only in fixed parameters) are dropped."""
    starts: list[dict] = []
    seconds = space.base().timing == "seconds"
    for name in ("tab3", "tab4", "tab5", "tab6"):
        p = PRESETS[name].in_seconds() if seconds else PRESETS[name]  # a space in seconds starts from them in s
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


def _summarise(study, evaluator: Evaluator, train, heldout, space, suite, out, storage) -> dict:
    from optuna.trial import TrialState

    from .objective import OBJECTIVE_UNITS, score_sets  # numba: not for `yawtune study list`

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
        check_rescore(study.study_name, evaluator.objective, bt.values[0], rows[0]["train"])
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
                 storage: str) -> Path:
    """Write ``params`` as TOML (atomically) with a comment naming where they came from."""
    from .objective import OBJECTIVE_UNITS

    head = (f"# optimised by yawtune optimise: study {study!r} in {storage}\n"
            + (f"# train {objective} = {value:.6g} {OBJECTIVE_UNITS[objective]} (mean over the training logs)\n"
               if math.isfinite(value) else f"# train {objective}: not finite (no trial gave a finite score)\n"))
    return write_atomic(path, head + params.to_toml(), param="out")

def finite(obj):
    """``obj`` with every non-finite float replaced by None (JSON has no NaN)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    return obj
