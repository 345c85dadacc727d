"""Reading studies back from a storage: :func:`list_studies`, :func:`show_study`."""

from __future__ import annotations

from pathlib import Path


from ..errors import YawtuneError
from .storage import describe_storage, opened_storage, storage_errors
from .records import StudyDetail, StudySummary
from ..filters.params import FilterParams
from .results import RESULT_ATTR, best_trial, finite, importances, write_params


def list_studies(storage: str | None = None) -> list[StudySummary]:
    """Every study in a storage: name, objectives, trial counts, best value."""
    with storage_errors(storage, "read"):
        return _list_studies(storage)


def _list_studies(storage: str | None) -> list[StudySummary]:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    with opened_storage(storage, create=False) as st:
        out = []
        for s in optuna.get_all_study_summaries(st, include_best_trial=True):
            cfg = s.user_attrs.get("yawtune", {})
            best = s.best_trial
            out.append({"study": s.study_name, "objective": cfg.get("objective"),
                        "second_objective": cfg.get("second_objective"),
                        "directions": [d.name.lower() for d in s.directions], "trials": s.n_trials,
                        "best": None if best is None or best.values is None else list(best.values),
                        "started": None if s.datetime_start is None else s.datetime_start.isoformat(timespec="seconds"),
                        "yawtune": bool(cfg), "aggregate": cfg.get("aggregate", "mean") if cfg else None})
        return [StudySummary(**s) for s in finite(out)]


def _load_study(name: str, st, storage: str | None):
    import optuna

    try:
        return optuna.load_study(study_name=name, storage=st)
    except KeyError:
        names = [s.study_name for s in optuna.get_all_study_summaries(st)]
        raise YawtuneError(f"no study {name!r} in {describe_storage(storage)}; it has "
                           f"{', '.join(names) if names else 'no studies'} (see `yawtune study list`)") from None


def _best(name: str, storage: str | None) -> tuple[FilterParams, float, str, dict, str]:
    """(best set, its train value, the objective, the last optimise run's results
    (:data:`~.results.RESULT_ATTR`, {} if none), the aggregate) of a stored study."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    with storage_errors(storage, "read"), opened_storage(storage, create=False) as st:
        return _best_of(_load_study(name, st, storage), name)


def _best_of(study, name: str) -> tuple[FilterParams, float, str, dict, str]:
    from .objective import OBJECTIVE_UNITS  # numba: not for `yawtune study list`

    bt = best_trial(study)
    if bt is None:
        raise YawtuneError(f"study {name!r} has no finished trial yet; give it trials with optimise")
    cfg = study.user_attrs.get("yawtune", {})
    try:
        params = FilterParams().replace(**cfg.get("space", {}).get("fixed", {}), **bt.params, name=name)
    except YawtuneError as exc:
        raise YawtuneError(f"study {name!r}: its best trial is not a yawtune parameter set ({exc})") from None
    objective = cfg.get("objective")
    return (params, float(bt.values[0]), objective if objective in OBJECTIVE_UNITS else "rmse",
            study.user_attrs.get(RESULT_ATTR) or {}, cfg.get("aggregate", "mean"))


def best_params(name: str, storage: str | None = None) -> FilterParams:
    """The best set of a stored study as :class:`FilterParams` (named after the study): the
    best trial's searched values on top of the study's fixed settings (``--param
    name=VALUE``, ``--period``), exactly the set ``optimise`` wrote."""
    return _best(name, storage)[0]


def export_study(name: str, out, storage: str | None = None) -> tuple[Path, FilterParams]:
    """Write the best set of study ``name`` as a parameter TOML (``replay --params`` reads
    it, atomically); returns (the path, the set). This is the tuned set even where
    ``optimise`` recommended a thesis preset instead (the file's comment then says so, and
    :func:`recommended_preset` names it)."""
    params, value, objective, result, aggregate = _best(name, storage)
    rec = result.get("recommendation") or {}
    note = None
    if rec.get("set") not in (None, "optimised"):
        note = (f"note: yawtune optimise recommended the thesis preset {rec['set']} instead, because the tuned "
                f"set does not beat it on the {rec.get('basis')} logs")
    path = write_params(params, out, study=name, objective=objective, value=value,
                        storage=describe_storage(storage), aggregate=aggregate, note=note)
    return path, params


def recommended_preset(name: str, storage: str | None = None) -> str | None:
    """The thesis preset the last ``optimise`` run of study ``name`` recommended instead of
    its tuned set (None: it recommended the tuned set, or said nothing)."""
    rec = _best(name, storage)[3].get("recommendation") or {}
    return None if rec.get("set") in (None, "optimised") else rec["set"]


def show_study(name: str, storage: str | None = None, top: int = 10) -> StudyDetail:
    """One study read back: its configuration, counts, best set(s), top trials, importances."""
    if isinstance(top, bool) or not isinstance(top, int) or top < 1:  # done[:0] is empty, done[:-1] drops the worst
        raise YawtuneError("give how many of the best trials to list, at least 1", param="top", value=top)
    with storage_errors(storage, "read"):
        return _show_study(name, storage, top)


def _show_study(name: str, storage: str | None, top: int) -> StudyDetail:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    with opened_storage(storage, create=False) as st:
        return _detail_of(_load_study(name, st, storage), name, storage, top)


def _detail_of(study, name: str, storage: str | None, top: int) -> StudyDetail:
    from optuna.trial import TrialState

    trials = study.get_trials(deepcopy=False)
    counts: dict[str, int] = {}
    for t in trials:
        counts[t.state.name.lower()] = counts.get(t.state.name.lower(), 0) + 1
    done = [t for t in trials if t.state == TrialState.COMPLETE]
    done.sort(key=lambda t: (t.values[0], t.number))
    cfg = study.user_attrs.get("yawtune", {})
    bt = best_trial(study)
    out = {"study": name, "storage": describe_storage(storage), "config": cfg,
           "directions": [d.name.lower() for d in study.directions], "counts": counts,
           "best": None if bt is None else {"trial": bt.number, "values": list(bt.values), "params": bt.params},
           "top": [{"trial": t.number, "values": list(t.values), "params": t.params} for t in done[:top]],
           "importances": importances(study)}
    if len(study.directions) > 1 and done:
        out["pareto_front"] = [{"trial": t.number, "values": list(t.values), "params": t.params}
                               for t in sorted(study.best_trials, key=lambda t: t.values[0])]
    out.update({k: v for k, v in (study.user_attrs.get(RESULT_ATTR) or {}).items() if v is not None})
    return StudyDetail.from_dict(out)


def read_study(name: str, storage: str | None = None, top: int = 10) -> tuple[StudyDetail, FilterParams | None,
                                                                             list[tuple[int, float]]]:
    """What the report shows of a stored study, from one opening of its storage: the
    :func:`show_study` detail, the :func:`best_params` set (None without a finished trial)
    and the history, (trial number, first objective) of every finished trial."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    with storage_errors(storage, "read"), opened_storage(storage, create=False) as st:
        study = _load_study(name, st, storage)
        detail = _detail_of(study, name, storage, top)
        best = None if detail.best is None else _best_of(study, name)[0]
        history = [(t.number, t.values[0]) for t in study.get_trials(deepcopy=False) if t.values]
        return detail, best, history
