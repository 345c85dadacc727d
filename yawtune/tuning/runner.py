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
from ..signals import (StopRequest, end_children, handling_signals, ignoring_signals, starting_children,
                       worker_stop_request)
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


class TrialBudget:
    """The trials the workers of one run may still ask, shared by them: each takes a batch
    only after counting the study's finished trials and the ones the others are running,
    under one lock (:meth:`take`), and gives it back once written (:meth:`written`). So the
    run ends with exactly its target whatever the number of workers and the storage (a
    journal file cannot count and write in one transaction: 16 workers took a 400-trial
    study to 438). A worker that dies holding a batch has it given back by the parent
    (:meth:`forget`). A budget is made before the workers are started (shared memory).

    The lock is a POSIX record lock on an unlinked temporary file where there is fork: the
    kernel releases it when its holder dies, and a worker killed (``kill -9``, the OOM
    killer) inside :meth:`take` held a ``multiprocessing.Lock`` for ever, the other workers
    and the parent waiting on it."""

    def __init__(self, ctx, workers: int) -> None:
        self._running = ctx.Array("l", workers, lock=False)  # trials in flight, per worker
        self._fd = self._lock = None
        if ctx.get_start_method() == "fork":
            import tempfile

            self._fd, path = tempfile.mkstemp(prefix="yawtune-trials-")
            os.unlink(path)  # inherited by the forked workers, gone with the last of them
        else:  # spawned workers cannot inherit the file (no fork: not Linux or macOS)
            self._lock = ctx.Lock()

    @contextlib.contextmanager
    def _locked(self):
        if self._lock is not None:
            with self._lock:
                yield
            return
        import fcntl

        fcntl.lockf(self._fd, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.lockf(self._fd, fcntl.LOCK_UN)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def for_worker(self, index: int) -> _WorkerBudget:
        return _WorkerBudget(self, index)

    def take(self, index: int, want: Callable[[int], int], count: Callable[[], int], target: int) -> tuple[int, int]:
        """(how many trials worker ``index`` may ask now, the study's finished count): up to
        ``want(finished)``, within ``target`` less the finished (``count()``, read under the
        lock) and the ones in flight; 0 when all the rest are in flight elsewhere."""
        with self._locked():
            done = count()
            free = target - done - sum(self._running)
            k = max(0, min(want(done), free))
            self._running[index] += k
        return k, done

    def written(self, index: int, k: int) -> None:
        with self._locked():
            self._running[index] = max(0, self._running[index] - k)

    def forget(self, index: int) -> None:
        """Worker ``index`` is gone: its batch in flight will never be written."""
        with self._locked():
            self._running[index] = 0


class _WorkerBudget:
    """One worker's view of the :class:`TrialBudget` (what :func:`.batched.run_batched` calls)."""

    def __init__(self, budget: TrialBudget, index: int) -> None:
        self.budget, self.index = budget, index

    def take(self, want: Callable[[int], int], count: Callable[[], int], target: int) -> tuple[int, int]:
        return self.budget.take(self.index, want, count, target)

    def written(self, k: int) -> None:
        self.budget.written(self.index, k)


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
                stop: StopRequest | None = None, budget: _WorkerBudget | None = None) -> bool:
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
                        workers=workers, seed=seed, owner=owner_tag(), on_trial=on_trial, should_stop=should_stop,
                        budget=budget)
    return stop.requested


def _worker_main(index: int, setup: OptimiseSetup, n_trials: int, events, parent_pid: int, workers: int = 1,
                 evaluator: Evaluator | None = None, budget: TrialBudget | None = None) -> None:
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

        stopped = _run_trials(index, setup, evaluator, n_trials, on_trial, parent_pid, workers, stop,
                              None if budget is None else budget.for_worker(index))
        events.put(WorkerEvent("interrupted" if stopped else "done", index))
    except KeyboardInterrupt:
        events.put(WorkerEvent("interrupted", index))
    except YawtuneError as exc:
        events.put(WorkerEvent("error", index, error=exc))  # pickled whole: the CLI still sees its param
    except Exception as exc:  # noqa: BLE001 - reported by the parent as one line
        failed = YawtuneError(f"worker {index} failed: {type(exc).__name__}: {_one_line(exc)}")
        events.put(WorkerEvent("error", index, error=failed))


class WorkersEnd(NamedTuple):
    """How the workers of :func:`_run_workers` ended: the errors they reported, whether the
    run was interrupted (this process got a signal, or a worker stopped on a signal of its
    own and no other reached the target), and a line for each worker that ended otherwise
    than asked (killed, or stopped by a signal of its own while the others went on)."""

    errors: list[YawtuneError]
    interrupted: bool
    ends: list[str]
    owners: set[str]  # the workers' owner_tag()s


def _run_workers(setup: OptimiseSetup, evaluator: Evaluator, remaining: int, workers: int,
                 progress: _Progress, start_method: str | None = None) -> WorkersEnd:
    """Run ``workers`` processes on the study until it has ``setup.target`` finished trials."""
    ctx = _context(start_method, setup)
    events = ctx.Queue()
    shares = [remaining // workers + (1 if i < remaining % workers else 0) for i in range(workers)]
    budget = TrialBudget(ctx, workers)
    procs = _worker_processes(ctx, setup, evaluator, shares, events, budget)
    errors: list[YawtuneError] = []
    ends: dict[int, str] = {}
    interrupted = False
    try:
        starting_children(procs.values())
        interrupted = _collect(events, procs, progress, errors, budget, ends)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        with ignoring_signals():  # a second Ctrl-C must not cut the ending short
            if interrupted:
                end_children(procs.values(), grace=_STOP_WITHIN, meanwhile=lambda: _drain(events, progress))
            _join(procs.values(), events, progress)
            if interrupted or errors or ends or any(p.exitcode != 0 for p in procs.values()):
                # a worker that failed on the storage (a full disk) may have left its trial
                # RUNNING; if the storage still refuses, the next run marks it (its process is gone)
                with contextlib.suppress(YawtuneError):
                    fail_trials_of(setup, {owner_tag(p.pid) for p in procs.values() if p.pid is not None})
        budget.close()
    if not interrupted:
        for i, p in procs.items():
            if p.exitcode not in (0, None) and i not in ends:
                ends[i] = _end_of(i, p)
    return WorkersEnd(errors, interrupted, [ends[i] for i in sorted(ends)],
                      {owner_tag(p.pid) for p in procs.values() if p.pid is not None})


def _end_of(index: int, proc) -> str:
    """How worker ``index`` ended, in words ("worker 1 was killed by SIGKILL")."""
    code = proc.exitcode
    if code is not None and code < 0:
        with contextlib.suppress(ValueError):
            return f"worker {index} was killed by {signal.Signals(-code).name}"
        return f"worker {index} was killed by signal {-code}"
    return f"worker {index} exited with status {code}"


def finished_counts(setup: OptimiseSetup, owners: set[str], since: _dt.datetime) -> tuple[int, int]:
    """(the study's finished trials, those of them run by the processes ``owners`` and
    finished after ``since``): what a run reports, read from the storage rather than
    counted from the workers' messages (two workers that claim the same enqueued preset
    both report it, and it is one trial)."""
    import optuna
    from optuna.trial import TrialState

    with opened_storage(setup.storage) as storage, storage_errors(setup.storage, "read"):
        study = optuna.load_study(study_name=setup.study_name, storage=storage)
        done = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    return len(done), sum(1 for t in done if t.user_attrs.get(OWNER_ATTR) in owners
                          and t.datetime_complete is not None and t.datetime_complete >= since)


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


def _worker_processes(ctx, setup: OptimiseSetup, evaluator: Evaluator, shares: list[int], events,
                      budget: TrialBudget) -> dict[int, Any]:
    """One process (not started) per non-empty share of the trials, by worker index;
    forked ones inherit ``evaluator``."""
    procs = {}
    workers = sum(1 for n in shares if n)
    # a forked child has the parent's memory: the evaluator (its prepared logs, the loaded
    # kernels) goes as an argument that is never pickled; a spawned one would pickle it, so
    # it builds its own (setup.build)
    inherited = evaluator if ctx.get_start_method() == "fork" else None
    for i, n in enumerate(shares):
        if n == 0:
            continue
        procs[i] = ctx.Process(target=_worker_main,
                               args=(i, setup, n, events, os.getpid(), workers, inherited, budget), daemon=False)
    return procs


def _collect(events, procs, progress: _Progress, errors: list[YawtuneError],
             budget: TrialBudget | None = None, ends: dict[int, str] | None = None) -> bool:
    """Route the workers' events (trials to the progress bar, errors to ``errors``) until
    each has reported its end, or all are gone. ``procs``: the workers by index (or a list).
    Returns whether this process was asked to stop, or a worker stopped on a signal of its
    own and none reached the target (``ends`` gets a line for such a worker, and for one
    gone without a word, whose batch in flight ``budget`` then forgets)."""
    ends = {} if ends is None else ends
    procs = procs if isinstance(procs, dict) else dict(enumerate(procs))
    interrupted = reached = False
    reported: set[int] = set()
    stop = StopRequest()
    # A signal here only sets the request, checked between reads: raised as KeyboardInterrupt
    # inside a queue read it could leave half a message in the pipe, and the next read
    # (the drain after the interrupt) would then fail instead of stopping cleanly.
    with handling_signals(stop.flag):
        while len(reported) < len(procs) and not stop.requested:
            try:
                event: WorkerEvent = events.get(timeout=0.1)
            except _queue.Empty:
                for i, p in procs.items():
                    if i not in reported and i not in ends and not p.is_alive() and p.exitcode:
                        ends[i] = _end_of(i, p)  # killed: the others go on, its batch given back
                        if budget is not None:
                            budget.forget(i)
                if not any(p.is_alive() for p in procs.values()):
                    _drain(events, progress)
                    break
                continue
            if event.kind == "trial":
                progress.update(event.state, event.values)
                continue
            reported.add(event.worker)
            if event.kind == "error":
                errors.append(event.error)
            elif event.kind == "interrupted":
                # a signal to this worker alone: the others carry on to the target, and the
                # run is interrupted only if none of them reaches it
                ends[event.worker] = f"worker {event.worker} stopped on a signal"
                interrupted = True
            elif event.kind == "done":
                reached = True  # one ended at the target: the study is finished
    return (interrupted and not reached) or stop.requested


def _drain(events, progress: _Progress) -> None:
    """The trials still queued by workers that are gone."""
    try:
        while True:
            event: WorkerEvent = events.get_nowait()
            if event.kind == "trial":
                progress.update(event.state, event.values)
    except _queue.Empty:
        pass


def _join(procs, events, progress: _Progress) -> None:
    """Wait for the workers to end (up to 30 s, reading their last events), then end any
    still there (:func:`yawtune.signals.end_children`)."""
    procs = list(procs)
    deadline = time.monotonic() + 30
    while any(p.is_alive() for p in procs) and time.monotonic() < deadline:
        _drain(events, progress)
        for p in procs:
            p.join(timeout=0.05)
    end_children(procs)  # a worker that ignored the interrupt: end it, it is ours
    _drain(events, progress)
