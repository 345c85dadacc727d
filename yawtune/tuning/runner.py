"""Running trials of one study in this process or in N worker processes."""

from __future__ import annotations

import contextlib
import datetime as _dt
import multiprocessing
import os
import queue as _queue
import signal
import socket
import time
from dataclasses import dataclass
from typing import Any, NamedTuple
from collections.abc import Callable

from ..errors import YawtuneError
from ..signals import StopRequest, handling_signals, ignoring_signals, worker_stop_request
from .space import SearchSpace
from .logs import TuningLog
from .objective import Evaluator
from ._optuna_rdb import fail_running_trial
from .storage import opened_storage, _one_line, storage_errors
from .samplers import make_sampler
from .progress_bar import _Progress
from .batched import BATCH_SIZE, OWNER_ATTR, run_batched
from ..filters.batch import BatchEvaluator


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
    aggregate: str = "mean"


class WorkerEvent(NamedTuple):
    """What a worker process tells the parent through the events queue: ``kind`` is
    "trial" (one finished: its ``trial`` number, ``state`` name and ``values``), "done",
    "interrupted" or "error" (with the :class:`YawtuneError`, pickled whole so that the CLI
    still sees its param)."""

    kind: str
    worker: int
    trial: int | None = None
    state: str | None = None
    values: list[float] | None = None
    error: YawtuneError | None = None


_STOP_WITHIN = 2.5    # s: after an interrupt, how long workers get to end their trial before being killed


def owner_tag(pid: int | None = None) -> str:
    """``host:pid`` of the process that runs a trial (so a later run can tell whether the
    process that left it RUNNING is gone)."""
    return f"{socket.gethostname()}:{os.getpid() if pid is None else pid}"


def _process_gone(owner: str | None) -> bool:
    """Whether the ``host:pid`` owner of a trial is a process of this machine that no
    longer exists (one of another machine, or an unknown owner, is never assumed gone)."""
    if not owner or ":" not in owner:
        return False
    host, _, pid = owner.rpartition(":")
    if host != socket.gethostname() or not pid.isdigit():
        return False
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return True
    except OSError:  # exists, but is not ours to signal
        return False
    return False


#: When this process started (naive local time, as Optuna stamps a trial's start).
_PROCESS_START = _dt.datetime.now()


def _ownerless_orphan(trial) -> bool:
    """A RUNNING trial without an owner, claimed before this process started: yawtune sets
    the owner right after claiming a trial, so this is one whose owner could not be written
    (the storage failed in between, e.g. a full disk). A living run sets it within
    milliseconds, long before a resume that started later gets here (seconds of loading)."""
    start = trial.datetime_start
    return OWNER_ATTR not in trial.user_attrs and start is not None and start < _PROCESS_START


def fail_orphaned_trials(study, owners: set[str] | None = None) -> int:
    """Mark FAIL the RUNNING trials of ``study`` whose process is gone: those owned by
    ``owners`` (processes of this run that have ended), or, with None, those whose owner
    no longer exists on this machine (a killed run, on resume) or that have no owner (see
    :func:`_ownerless_orphan`). Returns how many."""
    from optuna.trial import TrialState

    failed = 0
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        owner = t.user_attrs.get(OWNER_ATTR)
        if (owner in owners) if owners is not None else (_process_gone(owner) or _ownerless_orphan(t)):
            with contextlib.suppress(Exception):  # finished meanwhile by its own process: leave it
                fail_running_trial(study, t)
                failed += 1
    return failed


def batch_evaluator(evaluator: Evaluator, threads: int | None = None) -> BatchEvaluator:
    """The :class:`BatchEvaluator` of ``evaluator`` (:meth:`Evaluator.batch`)."""
    return evaluator.batch(threads)


def _run_trials(index: int, setup: OptimiseSetup, evaluator: Evaluator, n_trials: int,
                on_trial: Callable[[Any], None], parent_pid: int | None = None, workers: int = 1,
                stop: StopRequest | None = None) -> bool:
    """Run trials of the study in this process, in batches (:func:`.batched.run_batched`),
    until the study has ``setup.target`` finished trials (other workers or machines count
    too), the parent process is gone, or a signal asked to stop through ``stop`` (then
    returns True).
    ``n_trials`` is this worker's share; the study's total is what ends the loop.
    One worker computes a batch's sets on all cores; of several, each on one."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    seed = None if setup.seed is None else setup.seed + index
    stop = StopRequest() if stop is None else stop

    def should_stop() -> bool:
        return stop.requested or (parent_pid is not None and os.getppid() != parent_pid)

    with opened_storage(setup.storage) as storage:  # opened first: a bad storage fails before the batch is built
        batch = batch_evaluator(evaluator, None if workers == 1 else 1)
        with storage_errors(setup.storage, "open"):
            optuna.load_study(study_name=setup.study_name, storage=storage)
        with storage_errors(setup.storage, "write to"):
            run_batched(setup.study_name, storage, setup.space, batch,
                        make_sampler(setup.sampler, seed, evaluator.n_objectives, BATCH_SIZE), setup.target,
                        workers=workers, seed=seed, owner=owner_tag(), on_trial=on_trial, should_stop=should_stop)
    return stop.requested


def _worker_main(index: int, setup: OptimiseSetup, n_trials: int, events, parent_pid: int, workers: int = 1,
                 evaluator: Evaluator | None = None) -> None:
    """Entry point of a worker process: :class:`WorkerEvent` s go to the parent through
    ``events``. A forked worker is given the parent's ``evaluator`` (inherited in memory,
    never pickled); a spawned one builds its own from ``setup.build``."""
    stop = worker_stop_request()
    try:
        if evaluator is None:  # spawned: load the logs once, here
            evaluator = Evaluator(setup.build(), setup.filter, setup.objective, setup.second, setup.aggregate)

        def on_trial(trial):
            events.put(WorkerEvent("trial", index, trial.number, trial.state.name,
                                   None if trial.values is None else list(trial.values)))

        stopped = _run_trials(index, setup, evaluator, n_trials, on_trial, parent_pid, workers, stop)
        events.put(WorkerEvent("interrupted" if stopped else "done", index))
    except KeyboardInterrupt:
        events.put(WorkerEvent("interrupted", index))
    except YawtuneError as exc:
        events.put(WorkerEvent("error", index, error=exc))  # pickled whole: the CLI still sees its param
    except Exception as exc:  # noqa: BLE001 - reported by the parent as one line
        failed = YawtuneError(f"worker {index} failed: {type(exc).__name__}: {_one_line(exc)}")
        events.put(WorkerEvent("error", index, error=failed))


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
        with ignoring_signals():  # a second Ctrl-C must not cut the ending short
            if interrupted:
                _stop(procs, events, progress)
            _join(procs, events, progress)
            if interrupted or errors or any(p.exitcode != 0 for p in procs):
                # a worker that failed on the storage (a full disk) may have left its trial
                # RUNNING; if the storage still refuses, the next run marks it (its process is gone)
                with contextlib.suppress(YawtuneError):
                    fail_trials_of(setup, {owner_tag(p.pid) for p in procs})
    bad = [p.exitcode for p in procs if p.exitcode not in (0, None) and not interrupted]
    if bad and not errors:
        errors.append(YawtuneError(f"a worker process exited with status {bad[0]}"))
    return errors, interrupted


def _stop(procs: list, events, progress: _Progress) -> None:
    """End the workers after an interrupt: SIGTERM (each ends its trial as FAIL), and
    SIGKILL for one still there after ``_STOP_WITHIN`` s. The queue is drained meanwhile:
    a worker cannot exit while its last events are unread."""
    for p in procs:
        if p.is_alive():
            with contextlib.suppress(OSError):
                os.kill(p.pid, signal.SIGTERM)
    deadline = time.monotonic() + _STOP_WITHIN
    while any(p.is_alive() for p in procs) and time.monotonic() < deadline:
        _drain(events, progress)
        time.sleep(0.02)
    for p in procs:
        if p.is_alive():
            p.kill()


def fail_trials_of(setup: OptimiseSetup, owners: set[str]) -> None:
    """Trials of the study left RUNNING by the processes ``owners`` (:func:`owner_tag` s)
    become FAIL: this process's, interrupted outside the objective (where optuna does not
    mark it), or this run's ended workers', killed mid-trial."""
    import optuna

    with opened_storage(setup.storage) as storage, storage_errors(setup.storage, "write to"):
        fail_orphaned_trials(optuna.load_study(study_name=setup.study_name, storage=storage), owners)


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
    procs = []
    workers = sum(1 for n in shares if n)
    # a forked child has the parent's memory: the evaluator (its prepared logs, the loaded
    # kernels) goes as an argument that is never pickled; a spawned one would pickle it, so
    # it builds its own (setup.build)
    inherited = evaluator if ctx.get_start_method() == "fork" else None
    for i, n in enumerate(shares):
        if n == 0:
            continue
        p = ctx.Process(target=_worker_main, args=(i, setup, n, events, os.getpid(), workers, inherited),
                        daemon=False)
        p.start()
        procs.append(p)
    return procs


def _collect(events, procs: list, progress: _Progress, errors: list[YawtuneError]) -> bool:
    """Route the workers' events (trials to the progress bar, errors to ``errors``) until
    each has reported its end, or all are gone. Returns whether one was interrupted."""
    interrupted = False
    finished = 0
    stop = StopRequest()
    # A signal here only sets the request, checked between reads: raised as KeyboardInterrupt
    # inside a queue read it could leave half a message in the pipe, and the next read
    # (the drain after the interrupt) would then fail instead of stopping cleanly.
    with handling_signals(stop.flag):
        while finished < len(procs) and not stop.requested:
            try:
                event: WorkerEvent = events.get(timeout=0.1)
            except _queue.Empty:
                if not any(p.is_alive() for p in procs):
                    _drain(events, progress)
                    break
                continue
            if event.kind == "trial":
                progress.update(event.state, event.values)
                continue
            finished += 1
            if event.kind == "error":
                errors.append(event.error)
            elif event.kind == "interrupted":
                interrupted = True
    return interrupted or stop.requested


def _drain(events, progress: _Progress) -> None:
    """The trials still queued by workers that are gone."""
    try:
        while True:
            event: WorkerEvent = events.get_nowait()
            if event.kind == "trial":
                progress.update(event.state, event.values)
    except _queue.Empty:
        pass


def _join(procs: list, events, progress: _Progress) -> None:
    deadline = time.monotonic() + 30
    while any(p.is_alive() for p in procs) and time.monotonic() < deadline:
        _drain(events, progress)
        for p in procs:
            p.join(timeout=0.05)
    for p in procs:
        if p.is_alive():  # a worker that ignored the interrupt: end it, it is ours
            p.kill()
        p.join(timeout=5)
    _drain(events, progress)
