"""Creating or resuming a study and running it: :func:`optimise`."""

from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
import re
import time
from pathlib import Path
from collections.abc import Callable

from .. import __version__
from ..errors import NOTHING_STORED, Interrupted, YawtuneError
from .space import SearchSpace, parse_space
from .suite import SPLIT_TRAIN, SuiteDefinition
from .logs import TuningLog
from .objective import Evaluator, resolve_objective
from .storage import check_storage, opened_storage, storage_errors, storage_file
from .samplers import check_seed, make_sampler
from .progress import Reporter, stage
from .progress_bar import _Progress
from .records import OptimiseResult
from .runner import (OptimiseSetup, WorkersEnd, _run_trials, _run_workers, batch_evaluator, fail_orphaned_trials,
                     fail_trials_of, finished_counts, owner_tag)
from ..signals import sigterm_as_interrupt, stop_on_signals
from .results import preset_starts, _summarise


def _config_of(space: SearchSpace, filter_name: str, objective: str, second: str | None,
               train: list[TuningLog], suite: SuiteDefinition | None, aggregate: str = "mean",
               fingerprints: list[str] | None = None) -> dict:
    """What defines a study: resuming with anything else here is refused. ``aggregate`` is
    stored only when it is not the mean (a study made before it existed is a mean study)."""
    data = _data_hash(fingerprints if fingerprints is not None else [tl.fingerprint() for tl in train])
    config = {"filter": filter_name, "objective": objective, "second_objective": second,
              "space": space.to_json(), "train": [tl.label for tl in train], "train_data": data,
              "suite": None if suite is None else suite.to_json()}
    if aggregate != "mean":
        config["aggregate"] = aggregate
    return config


_RESUME_KEYS = ("filter", "objective", "second_objective", "aggregate", "space", "train", "train_data")
_RESUME_WHAT = {"train": "training logs", "train_data": "training data (the logs changed under the same names: "
                                                      "other files, or another emulator version)"}


def _data_hash(fingerprints: list[str]) -> str:
    """The ``train_data`` of a study: its training logs' fingerprints, in their order."""
    return hashlib.sha1("".join(fingerprints).encode()).hexdigest()[:16]


def _same_logs(stored: dict, config: dict, fingerprints: dict[str, str] | None) -> bool:
    """Whether this run's training logs are the study's, perhaps given in another order: the
    same labels, and the study's ``train_data`` recomputed in the study's order of them."""
    old, new = stored.get("train") or [], config.get("train") or []
    if sorted(old) != sorted(new) or len(set(new)) != len(new):
        return False
    if stored.get("train_data") == config.get("train_data"):
        return True
    return fingerprints is not None and _data_hash([fingerprints[label] for label in old]) == stored.get("train_data")


def _check_resume(study, config: dict, fingerprints: dict[str, str] | None = None) -> None:
    """Refuse to resume ``study`` with another configuration than it was made with.
    ``fingerprints`` (label → :meth:`TuningLog.fingerprint`) lets the same logs in another
    order count as the same: a study's value is the logs' mean, max or cvar, whatever
    their order."""
    stored = study.user_attrs.get("yawtune")
    if stored is None:
        if study.trials:
            raise YawtuneError(f"study {study.study_name!r} was not made by yawtune optimise; "
                               "choose another {study_name} name", param="study_name")
        return
    same_logs = _same_logs(stored, config, fingerprints)
    for key in _RESUME_KEYS:
        if key in ("train", "train_data") and same_logs:
            continue
        if key == "train" and sorted(stored.get(key) or []) == sorted(config.get(key) or []):
            continue  # the same names in another order: whether their data is the same, train_data says
        if stored.get(key) != config.get(key):
            if key == "aggregate":
                raise YawtuneError(f"study {study.study_name!r} combines its logs by the "
                                   f"{stored.get(key) or 'mean'}, this run by the {config.get(key) or 'mean'}; "
                                   "resume it with the same {aggregate} or choose another {study_name} name",
                                   param="study_name", also=("aggregate",))
            if key in _RESUME_WHAT:
                what = f"other {_RESUME_WHAT[key]}"
            else:
                name = "search space" if key == "space" else key.replace("_", " ")
                what = f"another {name} ({_differences(stored.get(key), config.get(key))})"
            raise YawtuneError(f"study {study.study_name!r} was made with {what}; resume it with the same "
                               "options or choose another {study_name} name", param="study_name")


def _differences(old, new, where: str = "") -> str:
    """What differs between two configuration values, each difference whole (``search
    th_gyro 0.01…30 (log) → 0.1…2 (log)``); the parts that are the same are left out. A
    search space is compared by its parts (search, fixed) and their parameters."""
    if isinstance(old, dict) and isinstance(new, dict) and where.count(" ") < 1 and not _is_range(old):
        parts = []
        for k in dict.fromkeys([*old, *new]):
            if old.get(k) != new.get(k):
                parts.append(_differences(old.get(k), new.get(k), f"{where} {k}".strip()))
        return "; ".join(parts)
    shown = f"{_value_text(old)} → {_value_text(new)}"
    return f"{where} {shown}" if where else shown


def _is_range(v) -> bool:
    return isinstance(v, dict) and ("low" in v or "choices" in v)


def _value_text(v) -> str:
    """A configuration value as the search line writes it (a range ``0.01…30 (log)``)."""
    import json

    if v is None:
        return "none"
    if _is_range(v) and "choices" in v:
        return "|".join(str(c) for c in v["choices"])
    if _is_range(v):
        return f"{v['low']:g}…{v['high']:g} ({v.get('scale', 'linear')}{', int' if v.get('type') == 'int' else ''})"
    return v if isinstance(v, str) else json.dumps(v, separators=(", ", ": "))


#: Where ``yawtune optimise`` writes the best set unless told otherwise: one file per study.
DEFAULT_OUT = "reports/{study}.toml"


#: what a study name ``optimise`` creates may hold: it names the file its best set goes to
#: (``reports/NAME.toml``), so each name is one file name of its own (docs/optimise.md)
STUDY_NAME_CHARACTERS = "A-Za-z0-9._+-"
#: at most this many characters: the file name, its ``.toml`` and the temporary name beside
#: it (``.NAME.toml.PID.XXXXXXXX.tmp``) stay within the 255 bytes of a file name
STUDY_NAME_MAX = 100
_UNSAFE = re.compile(f"[^{STUDY_NAME_CHARACTERS}]")


def check_study_name(name: str | None) -> str | None:
    """Refuse (before any work) a study name that is not one file name of its own: empty,
    longer than :data:`STUDY_NAME_MAX`, starting with ``.`` or holding a character outside
    :data:`STUDY_NAME_CHARACTERS` (``a b``, ``a/b`` and ``a;b`` would all be written as
    one file)."""
    if name is None:
        return None
    if not name:
        raise YawtuneError("give a study name", param="study_name", value="''")
    if len(name) > STUDY_NAME_MAX:
        raise YawtuneError(f"the name is {len(name)} characters long; give at most {STUDY_NAME_MAX} (it names "
                           "the file reports/NAME.toml)", param="study_name", value=f"{name[:20]}…")
    bad = sorted(set(_UNSAFE.findall(name)))
    if bad or name.startswith("."):
        what = ", ".join(repr(c) for c in bad) if bad else "a leading '.'"
        raise YawtuneError(f"a study name may hold letters A-Z and a-z, digits and . _ + - only, and not start "
                           f"with '.' (it names the file reports/NAME.toml), not {what}", param="study_name",
                           value=repr(name))
    return name


def file_name(study_name: str) -> str:
    """``study_name`` as one file name: itself for a name :func:`check_study_name` takes;
    any other character (of a study made before names were checked) as ``%XX``, its UTF-8
    bytes, and a leading ``.`` as ``%2E``, so that two names never share a file and ``a/b``
    or ``../x`` never picks a folder."""
    text = "".join(c if not _UNSAFE.match(c) else "".join(f"%{b:02X}" for b in c.encode("utf-8"))
                   for c in study_name)
    if text.startswith("."):
        text = "%2E" + text[1:]
    return text or "study"


def default_study_name(suite: SuiteDefinition | None, objective: str) -> str:
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return f"{suite.name if suite else 'logs'}-{objective}-{stamp}"


def optimise(train: list[TuningLog], heldout: list[TuningLog], *, trials: int, space: SearchSpace | None = None,
             filter_name: str = "thesis", objective: str = "auto", second: str | None = None,
             storage: str | None = None, study_name: str | None = None, workers: int = 1, sampler: str = "tpe",
             seed: int | None = None, out: str | Path | None = None,
             suite: SuiteDefinition | None = None, console=None,
             build: Callable[[], list[TuningLog]] | None = None,
             start_method: str | None = None, aggregate: str = "mean", cv: int | None = None) -> OptimiseResult:
    """Create or resume a study and run it until it has ``trials`` finished trials.

    train, heldout  tuning logs (held-out logs are never seen by the study; they are
                    scored for the result table only)
    objective       rmse, rmse_abs, drift, max_abs, or auto: rmse_abs where every training
                    log has a north-aligned truth (BROAD), else rmse
                    (:func:`~yawtune.tuning.objective.resolve_objective`, which also fixes
                    ``heading=absolute`` for rmse_abs)
    workers         processes running trials of the one study at once (forked where
                    the platform can, so they share the parent's prepared logs)
    seed            sampler seed; worker i uses seed + i (one worker + same seed → the
                    same trials)
    out             where the best parameters go as TOML (``replay --params`` reads it);
                    ``{study}`` in it is replaced by the study's name (the CLI's default is
                    :data:`DEFAULT_OUT`, ``reports/{study}.toml``, so a short test run never
                    overwrites another study's result); None: not written
    console         a rich Console (or a :class:`~.progress.Reporter`) for the progress of
                    each stage (a bar on a terminal, plain lines without), or None
    build           re-creates the training logs in a spawned worker (e.g. a
                    :class:`TrainingSource`); needed only where workers are spawned
    start_method    'fork' or 'spawn' for the workers; default fork where the platform
                    has it (the workers then share the parent's prepared logs)
    aggregate       how the per-log scores combine into a trial's value: mean (default),
                    max, or cvar (the mean of the worst ⌈α·n⌉ logs, α = 0.5:
                    :func:`~yawtune.filters.batch.aggregate_logs`)
    cv              K: cross-validate first over K folds of whole training logs (leave one
                    log out when K ≥ their number; :func:`~yawtune.tuning.cv.cross_validate`,
                    each fold's study in memory, never in ``storage``); with variant switches
                    searched, the configuration with the best cross-validated score is the
                    one the study then tunes on all training logs

    The set written to ``out`` is the *recommended* one: the study's best set, or the best
    thesis preset when the tuned set does not beat it on the held-out logs or, with ``cv``,
    on the cross-validated ones (the result's ``recommendation`` says which and why; the
    tuned set stays in the study).

    Returns the :class:`OptimiseResult` (``to_json()`` is what ``yawtune optimise --json`` prints). Raises
    :class:`YawtuneError` for bad input before the study is touched.
    """
    with sigterm_as_interrupt():
        return _optimise(train, heldout, trials=trials, space=space, filter_name=filter_name, objective=objective,
                         second=second, storage=storage, study_name=study_name, workers=workers, sampler=sampler,
                         seed=seed, out=out, suite=suite, console=console, build=build, start_method=start_method,
                         aggregate=aggregate, cv=cv)


def _optimise(train, heldout, *, trials, space, filter_name, objective, second, storage, study_name, workers,
              sampler, seed, out, suite, console, build, start_method, aggregate, cv) -> OptimiseResult:
    from .cv import assign_folds, chosen_space, cross_validate

    space = space or parse_space()
    cv_result = None
    try:
        objective, space = resolve_objective(objective, train, space)
        evaluator = _checked_evaluator(train, heldout, trials=trials, workers=workers, filter_name=filter_name,
                                       objective=objective, second=second, sampler=sampler, seed=seed,
                                       aggregate=aggregate)
        if cv is not None:
            assign_folds(train, cv, seed, param="cv")  # refused now, before anything runs
        study_name = check_study_name(study_name) or default_study_name(suite, objective)
        check_storage(storage)
        out = _checked_out(None if out is None else str(out).replace("{study}", file_name(study_name)), storage)
        reporter = None if console is None else console if isinstance(console, Reporter) else Reporter(console)
        with stage(reporter, "compiling the filter"):  # numba: seconds on a first run, then cached
            _warm_up(evaluator, space, workers)
        if cv is not None:
            # in memory, in this process; the parallel kernel only where no worker is forked after it
            cv_result = cross_validate(train, cv, space=space, objective=objective, filter_name=filter_name,
                                       second=second, sampler=sampler, trials=trials, seed=seed,
                                       aggregate=aggregate, threads=None if workers == 1 else 1,
                                       progress=reporter, param="cv")
            space = chosen_space(cv_result, space)
        fingerprints = [tl.fingerprint() for tl in train]
        config = _config_of(space, filter_name, objective, second, train, suite, aggregate, fingerprints)
    except KeyboardInterrupt:
        raise Interrupted(NOTHING_STORED) from None
    with storage_errors(storage, "open"):
        by_label = dict(zip(config["train"], fingerprints, strict=True))
        done_before, best_before = _open_study(study_name, storage, evaluator.n_objectives, config, space,
                                               by_label if len(by_label) == len(train) else None)

    remaining = max(0, trials - done_before)
    setup = OptimiseSetup(study_name, storage, space, filter_name, objective, second, sampler, seed, trials, build,
                          aggregate)
    progress = _Progress(reporter, trials, done_before, best_before, objective, evaluator.n_objectives)
    t0, started = time.perf_counter(), _dt.datetime.now()  # naive local time, as Optuna stamps a trial
    run = _run(setup, evaluator, remaining, workers, progress, start_method)
    elapsed = time.perf_counter() - t0
    with storage_errors(storage, "read"):
        finished, this_run = finished_counts(setup, run.owners, started) if remaining else (done_before, 0)
    interrupted = run.interrupted and finished < trials  # a study at its target needs no continuing
    if run.ends and not interrupted and finished < trials:  # every worker died: nothing carried on
        raise YawtuneError(f"{run.ends[0]} with {finished} of the {trials} trials finished; the finished ones "
                           "are kept: rerun the command to continue")
    warnings = [f"{end}; the others finished the {trials} trials" for end in run.ends
                if not interrupted]

    with storage_errors(storage, "read"), stage(reporter, "scoring the best set and the presets"):
        summary = _summary_of(study_name, storage, evaluator, train, heldout, space, suite, out, cv_result)
    # this_run: finished by this command's workers (other processes on the study not counted)
    summary["trials"].update(target=trials, before=done_before, this_run=this_run)
    summary.update(elapsed_s=round(elapsed, 3), workers=workers, sampler=sampler, seed=seed,
                   trials_per_s=(round(this_run / elapsed, 2) if elapsed > 0 and remaining else None),
                   interrupted=interrupted, warnings=warnings or None)
    return OptimiseResult.from_dict(summary)


def check_run(trials: int, workers: int) -> str | None:
    """Refuse, before any log is read, a run of fewer than one trial or worker. Returns a
    warning line when there are more workers than cores: they take turns on the cores
    (no faster than one per core) and each holds its own copy of the evaluated logs (16
    on 2 cores were 18 processes and 3.8 GB for the speed of 2). They are started all
    the same, as asked: a study with ``--seed`` is repeatable only with the same workers."""
    from .suite import cores

    if trials < 1:
        raise YawtuneError("give at least 1", param="trials", value=trials)
    if workers < 1:
        raise YawtuneError("give at least 1", param="workers", value=workers)
    n = cores()
    if workers > n:
        return f"{workers} workers on {n} core{'s' if n > 1 else ''} run no faster than {n} (each holds its own logs)"
    return None


def _checked_evaluator(train: list[TuningLog], heldout: list[TuningLog], *, trials: int, workers: int,
                       filter_name: str, objective: str, second: str | None, sampler: str,
                       seed: int | None, aggregate: str = "mean") -> Evaluator:
    """The objective over ``train``, after refusing what cannot run (before the study is touched)."""
    check_run(trials, workers)
    evaluator = Evaluator(train, filter_name, objective, second, aggregate)
    for tl in heldout:
        if tl.split == SPLIT_TRAIN or any(tl is t or tl.label == t.label for t in train):
            # its score would join the training mean and show a held-out gain on training data
            raise YawtuneError(f"held-out log {tl.label} is also a training log; hold out logs the study "
                               "does not see", param="holdout")
        if second == "lag" and tl.rate is None:
            raise YawtuneError(f"held-out log {tl.label} is scored at checkpoints only", param="second",
                               value="lag")
    check_seed(seed, workers=workers)
    make_sampler(sampler, seed, evaluator.n_objectives)  # refuse a sampler that cannot run, now
    return evaluator


def _checked_out(out: str | Path | None, storage: str | None) -> Path | None:
    """``out`` (the default's ``{study}`` filled in) refused if it is a directory, the study's
    own storage, not a regular file or not writable."""
    from ..fileio import check_outputs

    if out is None:
        return None
    out = Path(out)
    if out.is_dir():
        raise YawtuneError("is a directory; give a .toml file name", param="out", value=out)
    check_outputs({"out": out}, storages={"storage": storage_file(storage)})
    return out


def _warm_up(evaluator: Evaluator, space: SearchSpace, workers: int = 1) -> None:
    """Compile the kernels before any timing and before forking: one evaluation in the
    middle of the space, by the evaluator and by the batch evaluator the trial loop will
    use (forked workers inherit it with its logs concatenated)."""
    middle = space.params({r.name: r.middle() for r in space.ranges})
    evaluator.values(middle)
    batch_evaluator(evaluator, None if workers == 1 else 1).values([middle])


def _open_study(study_name: str, storage: str | None, n_objectives: int, config: dict,
                space: SearchSpace, fingerprints: dict[str, str] | None = None) -> tuple[int, list[float] | None]:
    """Create the study (the thesis presets enqueued first) or resume it after checking it
    was made the same way. Returns (finished trials before this run, best values among them)."""
    import optuna
    from optuna.trial import TrialState

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    with opened_storage(storage) as st:
        directions = ["minimize"] * n_objectives
        # create or load in one call: two runs started together on a new study both get it
        # (a load first and a create after raced: one of them failed)
        study = optuna.create_study(study_name=study_name, storage=st, directions=directions, load_if_exists=True)
        if len(study.directions) != len(directions):
            raise YawtuneError(f"study {study_name!r} has {len(study.directions)} objective(s), this run "
                               f"{len(directions)}; resume it with the same options or choose another "
                               "{study_name} name", param="study_name")
        if "yawtune" not in study.user_attrs and not study.trials:
            # marked as yawtune's before its first trial (the presets below): a run that
            # loads it meanwhile sees either an empty study or a marked one, never a study
            # with trials and no mark ("not made by yawtune optimise")
            study.set_user_attr("yawtune", {**config, "version": __version__,
                                            "created": _dt.datetime.now().isoformat(timespec="seconds")})
        _check_resume(study, config, fingerprints)  # (read back: of two runs with other options, one is refused)
        fail_orphaned_trials(study)  # RUNNING forever: their process was killed
        if not study.trials:
            for values in preset_starts(space):
                study.enqueue_trial(values, skip_if_exists=True)
        before = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    best_before = min((list(t.values) for t in before), key=lambda v: v[0]) if before else None
    return len(before), best_before


def _run(setup: OptimiseSetup, evaluator: Evaluator, remaining: int, workers: int, progress: _Progress,
         start_method: str | None) -> WorkersEnd:
    """Run the ``remaining`` trials here (one worker) or in worker processes; returns how
    the run ended. A worker's error is raised here, after the bar stops; a worker that
    died is raised only if the study did not reach its target (the others go on without
    it), and is otherwise one of the run's ``ends``."""
    errors: list[YawtuneError] = []
    interrupted = False
    ends: list[str] = []
    owners = {owner_tag()}
    try:
        if remaining and workers == 1:
            with stop_on_signals() as stop:
                interrupted = _run_trials(0, setup, evaluator, remaining, lambda tr: progress.update(
                    tr.state.name, None if tr.values is None else list(tr.values)), stop=stop)
        elif remaining:
            errors, interrupted, ends, owners = _run_workers(setup, evaluator, remaining, workers, progress,
                                                             start_method)
    except KeyboardInterrupt:
        interrupted = True
    except YawtuneError:  # the storage failed (a full disk): mark this process's trial FAIL if it still can
        progress.stop()
        if workers == 1:
            with contextlib.suppress(YawtuneError):  # if not, the next run marks it (its process is gone)
                fail_trials_of(setup, {owner_tag()})
        raise
    finally:
        progress.stop()
    if interrupted and workers == 1:  # a trial left RUNNING outside the objective, where optuna does not mark it
        fail_trials_of(setup, {owner_tag()})
    if errors:
        raise errors[0]
    return WorkersEnd(errors, interrupted, ends, owners)


def _summary_of(study_name: str, storage: str | None, evaluator: Evaluator, train, heldout, space, suite,
                out, cv=None) -> dict:
    import optuna

    with opened_storage(storage) as st:
        study = optuna.load_study(study_name=study_name, storage=st)
        return _summarise(study, evaluator, train, heldout, space, suite, out, storage, cv)
