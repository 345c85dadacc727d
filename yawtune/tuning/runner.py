"""Running trials of one study in this process or in N worker processes."""

from __future__ import annotations

import multiprocessing
import os
import queue as _queue
import time
from dataclasses import dataclass
from typing import Any
from collections.abc import Callable

from ..errors import YawtuneError
from .space import SearchSpace
from .logs import TuningLog
from .objective import Evaluator
from .storage import open_storage, close_storage, _one_line, storage_errors
from .samplers import make_sampler
from .progress_bar import _Progress


@dataclass
class OptimiseSetup:
    """Everything a worker process needs to run trials of one study (picklable).

    ``train``/``heldout`` are only used when the worker builds its own logs (spawn);
    forked workers inherit the parent's prepared logs."""

    study_name: str
    storage: str | None
    space: SearchSpace
    filter: str
    objective: str
    second: str | None
    sampler: str
    seed: int | None
    target: int
    build: Callable[[], list[TuningLog]] | None = None


_MARGIN = 64          # trials: always count the finished ones this close to the target
_CHECK_EVERY = 0.5    # s: and at least this often
_INHERITED_EVALUATOR: Evaluator | None = None  # set in the parent right before forking


def _objective_fn(evaluator: Evaluator, space: SearchSpace):
    base = space.base()

    def objective(trial):
        values = {r.name: r.suggest(trial) for r in space.ranges}
        v = evaluator.values(base.replace(**values, name="trial"))
        return v[0] if len(v) == 1 else v

    return objective


def _run_trials(index: int, setup: OptimiseSetup, evaluator: Evaluator, n_trials: int,
                on_trial: Callable[[Any], None], parent_pid: int | None = None) -> None:
    """Run up to ``n_trials`` trials of the study in this process; stop early when the
    study has ``setup.target`` finished trials (other workers or machines count too) or
    when the parent process is gone."""
    import optuna
    from optuna.trial import TrialState

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    storage = open_storage(setup.storage)
    seed = None if setup.seed is None else setup.seed + index
    with storage_errors(setup.storage, "open"):
        study = optuna.load_study(study_name=setup.study_name, storage=storage,
                                  sampler=make_sampler(setup.sampler, seed, evaluator.n_objectives))

    last_check = [time.monotonic()]

    def callback(study, trial):
        on_trial(trial)
        if parent_pid is not None and os.getppid() != parent_pid:
            study.stop()
            return
        # Count the study's finished trials (all workers, all machines) — a storage round
        # trip, so skipped while it cannot matter: the trial's number counts every trial
        # of the study at its start, and one that took less than _CHECK_EVERY s cannot have
        # seen _MARGIN others finish meanwhile. Near the target, or after a slow trial,
        # always count.
        now = time.monotonic()
        if trial.number + 1 + _MARGIN < setup.target and now - last_check[0] < _CHECK_EVERY:
            return
        last_check[0] = now
        done = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))
        if done >= setup.target:
            study.stop()

    try:
        with storage_errors(setup.storage, "write to"):
            study.optimize(_objective_fn(evaluator, setup.space), n_trials=n_trials, callbacks=[callback],
                           gc_after_trial=False)
    finally:
        close_storage(storage)


def _worker_main(index: int, setup: OptimiseSetup, n_trials: int, events, parent_pid: int) -> None:
    """Entry point of a worker process: events go to the parent through ``events``."""
    try:
        evaluator = _INHERITED_EVALUATOR
        if evaluator is None:  # spawned: load the logs once, here
            evaluator = Evaluator(setup.build(), setup.filter, setup.objective, setup.second)

        def on_trial(trial):
            events.put(("trial", index, trial.number, trial.state.name,
                        None if trial.values is None else list(trial.values)))

        _run_trials(index, setup, evaluator, n_trials, on_trial, parent_pid)
        events.put(("done", index, None, None, None))
    except KeyboardInterrupt:
        events.put(("interrupted", index, None, None, None))
    except YawtuneError as exc:
        events.put(("error", index, exc, None, None))  # pickled whole: the CLI still sees its param
    except Exception as exc:  # noqa: BLE001 - reported by the parent as one line
        failed = YawtuneError(f"worker {index} failed: {type(exc).__name__}: {_one_line(exc)}")
        events.put(("error", index, failed, None, None))


def _run_workers(setup: OptimiseSetup, evaluator: Evaluator, remaining: int, workers: int,
                 progress: _Progress, start_method: str | None = None) -> tuple[list[YawtuneError], bool]:
    """Run ``workers`` processes on the study; returns (errors, interrupted)."""
    ctx = _context(start_method, setup)
    events = ctx.Queue()
    shares = [remaining // workers + (1 if i < remaining % workers else 0) for i in range(workers)]
    procs = _start_workers(ctx, setup, evaluator, shares, events)
    errors: list[YawtuneError] = []
    interrupted = False
    try:
        interrupted = _collect(events, procs, progress, errors)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        _join(procs)
    bad = [p.exitcode for p in procs if p.exitcode not in (0, None) and not interrupted]
    if bad and not errors:
        errors.append(YawtuneError(f"a worker process exited with status {bad[0]}"))
    return errors, interrupted


def _context(start_method: str | None, setup: OptimiseSetup):
    """The multiprocessing context: fork where the platform has it (workers share the
    parent's prepared logs), else spawn, which needs ``setup.build``."""
    if start_method is None:
        start_method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    if start_method != "fork" and setup.build is None:
        raise YawtuneError("worker processes here are spawned, and they need to know where the training logs "
                           "come from (pass build=TrainingSource(...))")
    return multiprocessing.get_context(start_method)


def _start_workers(ctx, setup: OptimiseSetup, evaluator: Evaluator, shares: list[int], events) -> list:
    """Start one process per non-empty share of the trials; forked ones inherit ``evaluator``."""
    global _INHERITED_EVALUATOR
    procs = []
    _INHERITED_EVALUATOR = evaluator
    try:
        for i, n in enumerate(shares):
            if n == 0:
                continue
            p = ctx.Process(target=_worker_main, args=(i, setup, n, events, os.getpid()), daemon=False)
            p.start()
            procs.append(p)
    finally:
        _INHERITED_EVALUATOR = None
    return procs


def _collect(events, procs: list, progress: _Progress, errors: list[YawtuneError]) -> bool:
    """Route the workers' events (trials to the progress bar, errors to ``errors``) until
    each has reported its end, or all are gone. Returns whether one was interrupted."""
    interrupted = False
    finished = 0
    while finished < len(procs):
        try:
            kind, _index, a, b, c = events.get(timeout=0.5)
        except _queue.Empty:
            if not any(p.is_alive() for p in procs):
                _drain(events, progress)
                break
            continue
        if kind == "trial":
            progress.update(b, c)
            continue
        finished += 1
        if kind == "error":
            errors.append(a)
        elif kind == "interrupted":
            interrupted = True
    return interrupted


def _drain(events, progress: _Progress) -> None:
    """The trials still queued by workers that are gone."""
    try:
        while True:
            kind, _index, _a, b, c = events.get_nowait()
            if kind == "trial":
                progress.update(b, c)
    except _queue.Empty:
        pass


def _join(procs: list) -> None:
    for p in procs:
        p.join(timeout=30)
    for p in procs:
        if p.is_alive():  # a worker that ignored the interrupt: end it, it is ours
            p.terminate()
            p.join(timeout=5)
