"""Creating or resuming a study and running it: :func:`optimise`."""

from __future__ import annotations

import datetime as _dt
import hashlib
import math
import time
from pathlib import Path
from collections.abc import Callable

from .. import __version__
from ..errors import YawtuneError
from .space import SearchSpace, parse_space
from .suite import SuiteDefinition
from .logs import TuningLog
from .objective import Evaluator
from .storage import open_storage, close_storage
from .samplers import make_sampler
from .progress_bar import _Progress
from .runner import OptimiseSetup, _run_trials, _run_workers
from .results import preset_starts, _summarise, finite


def _config_of(space: SearchSpace, filter_name: str, objective: str, second: str | None,
               train: list[TuningLog], suite: SuiteDefinition | None) -> dict:
    """What defines a study: resuming with anything else here is refused."""
    data = hashlib.sha1("".join(tl.fingerprint() for tl in train).encode()).hexdigest()[:16]
    return {"filter": filter_name, "objective": objective, "second_objective": second,
            "space": space.to_json(), "train": [tl.label for tl in train], "train_data": data,
            "suite": None if suite is None else suite.to_json()}


_RESUME_KEYS = ("filter", "objective", "second_objective", "space", "train", "train_data")
_RESUME_WHAT = {"train": "training logs", "train_data": "training data (the logs changed under the same names: "
                                                      "other files, or another emulator version)"}


def _check_resume(study, config: dict) -> None:
    stored = study.user_attrs.get("yawtune")
    if stored is None:
        if study.trials:
            raise YawtuneError(f"study {study.study_name!r} was not made by yawtune optimise; "
                               "choose another --study name")
        return
    for key in _RESUME_KEYS:
        if stored.get(key) != config.get(key):
            if key in _RESUME_WHAT:
                what = f"other {_RESUME_WHAT[key]}"
            else:
                what = (f"another {key.replace('_', ' ')} ({_short(stored.get(key))}, "
                        f"now {_short(config.get(key))})")
            raise YawtuneError(f"study {study.study_name!r} was made with {what}; resume it with the same "
                               "options or choose another --study name")


def _short(v) -> str:
    text = str(v)
    return text if len(text) <= 80 else text[:77] + "…"


def default_study_name(suite: SuiteDefinition | None, objective: str) -> str:
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return f"{suite.name if suite else 'logs'}-{objective}-{stamp}"


def optimise(train: list[TuningLog], heldout: list[TuningLog], *, trials: int, space: SearchSpace | None = None,
             filter_name: str = "thesis", objective: str = "rmse", second: str | None = None,
             storage: str | None = None, study_name: str | None = None, workers: int = 1, sampler: str = "tpe",
             seed: int | None = None, out: str | Path | None = "reports/best_params.toml",
             suite: SuiteDefinition | None = None, console=None,
             build: Callable[[], list[TuningLog]] | None = None, start_method: str | None = None) -> dict:
    """Create or resume a study and run it until it has ``trials`` finished trials.

    train, heldout  tuning logs (held-out logs are never seen by the study; they are
                    scored for the result table only)
    workers         processes running trials of the one study at once (forked where
                    the platform can, so they share the parent's prepared logs)
    seed            sampler seed; worker i uses seed + i (one worker + same seed → the
                    same trials)
    out             where the best parameters go as TOML (``replay --params`` reads it);
                    None: not written
    console         a rich Console for the progress bar, or None
    build           re-creates the training logs in a spawned worker (e.g. a
                    :class:`TrainingSource`); needed only where workers are spawned
    start_method    'fork' or 'spawn' for the workers; default fork where the platform
                    has it (the workers then share the parent's prepared logs)

    Returns the summary dict that ``yawtune optimise --json`` prints. Raises
    :class:`YawtuneError` for bad input before the study is touched.
    """
    import optuna
    from optuna.trial import TrialState

    space = space or parse_space()
    if trials < 1:
        raise YawtuneError(f"--trials {trials}: give at least 1")
    if workers < 1:
        raise YawtuneError(f"--workers {workers}: give at least 1")
    evaluator = Evaluator(train, filter_name, objective, second)
    for tl in heldout:
        if second == "lag" and tl.rate is None:
            raise YawtuneError(f"--second-objective lag: held-out log {tl.label} is scored at checkpoints only")
    make_sampler(sampler, seed, evaluator.n_objectives)  # refuse a sampler that cannot run, now
    if out is not None:
        out = Path(out)
        if out.is_dir():
            raise YawtuneError(f"--out {out}: is a directory; give a .toml file name")
    config = _config_of(space, filter_name, objective, second, train, suite)
    study_name = study_name or default_study_name(suite, objective)
    # Warm up the compiled kernels before any timing and before forking.
    evaluator.values(space.params({r.name: (r.low if r.integer else math.sqrt(r.low * r.high) if r.log
                                            else (r.low + r.high) / 2) for r in space.ranges}))

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    st = open_storage(storage)
    try:
        directions = ["minimize"] * evaluator.n_objectives
        try:
            existing = optuna.load_study(study_name=study_name, storage=st)
        except KeyError:
            existing = None
        if existing is not None:
            if len(existing.directions) != len(directions):
                raise YawtuneError(f"study {study_name!r} has {len(existing.directions)} objective(s), this run "
                                   f"{len(directions)}; resume it with the same options or choose another --study name")
            _check_resume(existing, config)
            study = existing
        else:
            study = optuna.create_study(study_name=study_name, storage=st, directions=directions,
                                        load_if_exists=True)
            if not study.trials:
                for values in preset_starts(space):
                    study.enqueue_trial(values, skip_if_exists=True)
        if "yawtune" not in study.user_attrs:
            study.set_user_attr("yawtune", {**config, "version": __version__,
                                            "created": _dt.datetime.now().isoformat(timespec="seconds")})
        before = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        done_before = len(before)
        best_before = None
        if before:
            vals = [list(t.values) for t in before]
            best_before = min(vals, key=lambda v: v[0])
    finally:
        close_storage(st)

    remaining = max(0, trials - done_before)
    setup = OptimiseSetup(study_name, storage, space, filter_name, objective, second, sampler, seed, trials, build)
    progress = _Progress(console, trials, done_before, best_before, objective, evaluator.n_objectives)
    errors: list[str] = []
    interrupted = False
    t0 = time.perf_counter()
    try:
        if remaining and workers == 1:
            _run_trials(0, setup, evaluator, remaining, lambda tr: progress.update(
                tr.state.name, None if tr.values is None else list(tr.values)))
        elif remaining:
            errors, interrupted = _run_workers(setup, evaluator, remaining, workers, progress, start_method)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        progress.stop()
    elapsed = time.perf_counter() - t0
    if errors:
        raise YawtuneError(errors[0])

    st = open_storage(storage)
    try:
        study = optuna.load_study(study_name=study_name, storage=st)
        summary = _summarise(study, evaluator, train, heldout, space, suite, out, storage)
    finally:
        close_storage(st)
    # this_run: finished by this command's workers (other processes on the study not counted)
    summary["trials"].update(target=trials, before=done_before, this_run=progress.completed)
    summary.update(elapsed_s=round(elapsed, 3), workers=workers, sampler=sampler, seed=seed,
                   trials_per_s=(round(progress.completed / elapsed, 2) if elapsed > 0 and remaining else None),
                   interrupted=interrupted)
    return finite(summary)
