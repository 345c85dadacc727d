"""Reading studies back from a storage: :func:`list_studies`, :func:`show_study`."""

from __future__ import annotations


from ..errors import YawtuneError
from .storage import describe_storage, open_storage, close_storage, storage_errors
from .records import StudyDetail, StudySummary
from .results import best_trial, importances, finite


def list_studies(storage: str | None = None) -> list[StudySummary]:
    """Every study in a storage: name, objectives, trial counts, best value."""
    with storage_errors(storage, "read"):
        return _list_studies(storage)


def _list_studies(storage: str | None) -> list[StudySummary]:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    st = open_storage(storage, create=False)
    try:
        out = []
        for s in optuna.get_all_study_summaries(st, include_best_trial=True):
            cfg = s.user_attrs.get("yawtune", {})
            best = s.best_trial
            out.append({"study": s.study_name, "objective": cfg.get("objective"),
                        "second_objective": cfg.get("second_objective"),
                        "directions": [d.name.lower() for d in s.directions], "trials": s.n_trials,
                        "best": None if best is None or best.values is None else list(best.values),
                        "started": None if s.datetime_start is None else s.datetime_start.isoformat(timespec="seconds"),
                        "yawtune": bool(cfg)})
        return [StudySummary(**s) for s in finite(out)]
    finally:
        close_storage(st)


def show_study(name: str, storage: str | None = None, top: int = 10) -> StudyDetail:
    """One study read back: its configuration, counts, best set(s), top trials, importances."""
    with storage_errors(storage, "read"):
        return _show_study(name, storage, top)


def _show_study(name: str, storage: str | None, top: int) -> StudyDetail:
    import optuna
    from optuna.trial import TrialState

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    st = open_storage(storage, create=False)
    try:
        try:
            study = optuna.load_study(study_name=name, storage=st)
        except KeyError:
            names = [s.study_name for s in optuna.get_all_study_summaries(st)]
            raise YawtuneError(f"no study {name!r} in {describe_storage(storage)}; it has "
                               f"{', '.join(names) if names else 'no studies'}") from None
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
        return StudyDetail.from_dict(out)
    finally:
        close_storage(st)
