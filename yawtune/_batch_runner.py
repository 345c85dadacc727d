"""Prototype (issue 13): an optimiser loop that asks K trials, evaluates them in one
:class:`~yawtune.filters.batch.BatchEvaluator` call and writes them in one storage
round trip each — not wired into ``yawtune optimise`` yet.

Why: with Optuna's ``study.optimize`` on SQLite a trial costs ≈ 6 commits (create the
trial, one per suggested parameter, the result) and a read of the running trials per
``ask``; that, not the filter, was 75 % of a trial. Here the sampler runs on an
in-memory *mirror* of the study, and the shared storage sees each finished trial once,
complete (``study.add_trials``: one transaction holding its parameters and values).

Guarantees kept (each is tested in tests/test__batch_runner.py):

- ``target`` is the study's total of finished trials: a batch never asks for more than
  the trials still missing (divided among ``workers``), and the count of finished
  trials is re-read from the shared storage after every batch (one read per batch,
  not per trial), so other workers and machines count too. With W workers the study
  may end up to W·K − 1 above the target (K the batch size), as W − 1 today.
- A SIGKILL loses no finished trial: a trial reaches the shared storage only finished
  (COMPLETE, or FAIL for a NaN objective), written before the next batch starts. What
  a kill loses is the evaluated-but-unwritten rest of one batch — never a stale
  RUNNING trial in the storage (the mirror's running trials are local).
- Several workers and machines on one study: every batch first takes the finished
  trials of the others into its mirror (the sampler sees them), and enqueued trials
  (the thesis presets) are claimed through the shared study's own ``ask``, atomically.
- ``seed`` with one worker repeats a study exactly: the mirror's sampler is seeded, and
  its history is the study's own trials in the same order. (Same batch size needed:
  with constant liar the sampler sees a batch's earlier trials as running.)
"""

from __future__ import annotations

import os
import time
import uuid
from collections.abc import Callable
from typing import Any

from .filters.batch import BatchEvaluator

WORKER_ATTR = "yawtune_worker"  # user attribute: which runner wrote a trial


def run_batched(study_name: str, storage, space, evaluator: BatchEvaluator, sampler, target: int, *,
                batch: int = 8, workers: int = 1, seed: int | None = None,
                on_trial: Callable[[Any], None] | None = None, parent_pid: int | None = None,
                timing: dict | None = None) -> int:
    """Run trials of the shared study ``study_name`` in ``storage`` (an Optuna storage
    object) until it has ``target`` finished trials; returns the trials this call wrote.

    space      a ``tuning.SearchSpace`` (its ``ranges`` suggest, its ``base`` fills in)
    sampler    the Optuna sampler of the mirror (seeded for repeatable studies)
    batch      K: trials asked, evaluated and written together
    workers    how many runners share the study (only to split the last trials)
    seed       seeds the sampling of searched parameters an enqueued trial leaves open
    timing     if given, gets seconds added: 'objective_s' (the evaluator), 'optuna_s'
               (all the rest), and of that for the batched trials 'sample_s' (the
               mirror's asks: the sampler), 'write_s' (add_trials), 'sync_s' (reads)
    """
    import optuna
    from optuna.trial import TrialState

    # derived, not ``seed`` itself: the mirror's TPE draws its start-up trials from a random
    # sampler seeded alike, and the two would propose the same first sets
    shared_seed = None if seed is None else (seed * 7919 + 104_729) % 2**32
    shared = optuna.load_study(study_name=study_name, storage=storage,
                               sampler=optuna.samplers.RandomSampler(seed=shared_seed))
    mirror = optuna.create_study(directions=shared.directions, sampler=sampler)
    me = uuid.uuid4().hex
    seen: set[int] = set()  # shared trial ids already in the mirror
    base = space.base()
    t_obj = 0.0
    t_parts = {"sample_s": 0.0, "write_s": 0.0, "sync_s": 0.0}  # of the batched trials
    written = 0

    def evaluate(trials) -> list:
        nonlocal t_obj
        t0 = time.perf_counter()
        sets = [base.replace(**{r.name: r.suggest(tr) for r in space.ranges}, name="trial") for tr in trials]
        t_parts["sample_s"] += time.perf_counter() - t0  # the sampler runs at the first suggestion
        t0 = time.perf_counter()
        values = evaluator.values(sets)
        t_obj += time.perf_counter() - t0
        return [list(v) for v in values]

    def sync() -> int:
        """Take the others' finished trials into the mirror; the study's finished count."""
        done = 0
        new = []
        for tr in shared.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.FAIL)):
            if tr.state == TrialState.COMPLETE:
                done += 1
            if tr._trial_id not in seen:
                seen.add(tr._trial_id)
                if tr.user_attrs.get(WORKER_ATTR) != me:
                    new.append(tr)
        if new:
            mirror.add_trials(new)
        return done

    t_start = time.perf_counter()
    try:
        done = sync()
        # enqueued trials (the presets): claimed through the shared study, one by one
        while done < target and any(t.state == TrialState.WAITING
                                    for t in shared.get_trials(deepcopy=False, states=(TrialState.WAITING,))):
            # (if another runner took the last one meanwhile, this is a random trial: as good as any)
            tr = shared.ask()
            try:
                tr.set_user_attr(WORKER_ATTR, me)
                frozen = shared.tell(tr, evaluate([tr])[0])
            except (optuna.exceptions.UpdateFinishedTrialError, ValueError):
                # SQLite cannot lock the row: two runners may pop the same enqueued trial,
                # and the other one finished it first. Its result counts; ours is dropped.
                if not storage.get_trial(tr._trial_id).state.is_finished():
                    raise
                done = sync()
                continue
            written += 1
            if on_trial is not None:
                on_trial(frozen)
            mirror.add_trials([frozen])
            done = sync()
        while done < target:
            if parent_pid is not None and os.getppid() != parent_pid:
                break
            k = max(1, min(batch, (target - done) // max(1, workers)))
            t0 = time.perf_counter()
            trials = [mirror.ask() for _ in range(k)]
            t_parts["sample_s"] += time.perf_counter() - t0  # the suggestions are timed in evaluate
            values = evaluate(trials)
            frozen = []  # each finished (a NaN objective makes it FAIL, as in optimize)
            for tr, v in zip(trials, values, strict=True):
                tr.set_user_attr(WORKER_ATTR, me)
                frozen.append(mirror.tell(tr, v))
            t0 = time.perf_counter()
            shared.add_trials(frozen)
            t_parts["write_s"] += time.perf_counter() - t0
            written += len(frozen)
            if on_trial is not None:
                for f in frozen:
                    on_trial(f)
            t0 = time.perf_counter()
            done = sync()
            t_parts["sync_s"] += time.perf_counter() - t0
    finally:
        if timing is not None:
            timing["objective_s"] = timing.get("objective_s", 0.0) + t_obj
            timing["optuna_s"] = timing.get("optuna_s", 0.0) + (time.perf_counter() - t_start - t_obj)
            for key, sec in t_parts.items():
                timing[key] = timing.get(key, 0.0) + sec
    return written


def run_workers(study_name: str, storage_spec: str, space, evaluator: BatchEvaluator, make_sampler, target: int, *,
                batch: int = 8, workers: int = 2, seed: int | None = None) -> dict:
    """``workers`` forked processes running :func:`run_batched` on one study (each opens
    the storage itself; the evaluator's prepared logs are inherited). ``make_sampler(i)``
    gives worker i its sampler. Returns per-worker trials written and timings."""
    import multiprocessing

    from .tuning import close_storage, open_storage

    ctx = multiprocessing.get_context("fork")
    results = ctx.Queue()

    def main(i: int) -> None:
        timing: dict = {}
        try:
            st = open_storage(storage_spec)
            try:
                n = run_batched(study_name, st, space, evaluator, make_sampler(i), target, batch=batch,
                                workers=workers, seed=None if seed is None else seed + i, parent_pid=parent,
                                timing=timing)
            finally:
                close_storage(st)
            results.put((i, n, timing))
        except BaseException as exc:  # noqa: BLE001 - reported by the parent
            results.put((i, -1, {"error": f"{type(exc).__name__}: {exc}"}))

    parent = os.getpid()
    procs = [ctx.Process(target=main, args=(i,)) for i in range(workers)]
    for p in procs:
        p.start()
    keys = ("objective_s", "optuna_s", "sample_s", "write_s", "sync_s")
    out = {"written": [0] * workers, **{key: [0.0] * workers for key in keys}}
    for _ in procs:
        i, n, timing = results.get(timeout=3600)
        if n < 0:
            for p in procs:
                p.join(timeout=60)
            raise RuntimeError(f"worker {i} failed: {timing['error']}")
        out["written"][i] = n
        for key in keys:
            out[key][i] = timing.get(key, 0.0)
    for p in procs:
        p.join(timeout=60)
    if any(p.exitcode != 0 for p in procs):
        raise RuntimeError(f"a worker exited with status {[p.exitcode for p in procs]}")
    return out
