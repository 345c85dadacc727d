"""The trial loop of ``yawtune optimise``: K trials asked, evaluated in one compiled call
and written in one storage transaction (issue 13).

Why: with Optuna's ``study.optimize`` on SQLite a trial cost ≈ 6 commits (create the
trial, one per suggested parameter, the result) and a read of the running trials per
``ask``; that, not the filter, was 75 % of a trial. Here the sampler runs on an
in-memory *mirror* of the study, the K sets of a batch go through
:meth:`~yawtune.filters.batch.BatchEvaluator.values` at once, and the shared storage
sees each finished trial once, complete, the whole batch in one transaction on a
database (:func:`write_finished`; one appended record per trial on a journal file).

Guarantees (tests in tests/test_tuning_batched.py, tests/test_tuning.py and
tests/test_reliability.py):

- ``target`` is the study's total of finished (COMPLETE) trials. A batch never asks for
  more than the trials still missing (divided among the ``workers`` of this run), and the
  finished count is re-read from the shared storage after every batch (one read per
  batch, not per trial), so other workers and machines count too. On a database (SQLite,
  PostgreSQL) the count and the write are one locked transaction and what would exceed
  the target is dropped unwritten: the study ends with exactly ``target`` (plus at most
  R − 1 with R runners if the target falls within the enqueued presets, which are run one
  at a time). On a journal file the last 2·K trials go one at a time, each written only
  after a fresh count: as with one trial per runner, at most R − 1 above the target.
- A SIGKILL loses no finished trial: a trial reaches the shared storage only finished
  (COMPLETE, or FAIL for a NaN objective), its batch written before the next one starts.
  A kill loses at most the evaluated-but-unwritten batch, and leaves no RUNNING trial
  (the mirror's running trials are local) — except an enqueued preset being evaluated,
  which carries its ``host:pid`` owner so that a resume marks it FAIL.
- Several workers and machines on one study: every batch first takes the finished
  trials of the others into the mirror (the sampler sees them), and enqueued trials (the
  thesis presets) are claimed through the shared study's own ``ask``, atomically.
- ``seed`` with one worker repeats a study exactly: the mirror's sampler is seeded and
  its history is the study's trials in the same order, asked in batches of the same K.
"""

from __future__ import annotations

import time
import uuid
from collections.abc import Callable
from typing import Any

from ..filters.batch import BatchEvaluator
from .space import SearchSpace

BATCH_SIZE = 8  # K: with 8 the sampler's constant liar sees few running trials, and the kernel has 8 sets to share
_ONE_BY_ONE = 2  # on a journal file, the last 2·K trials of the target go one at a time
WORKER_ATTR = "yawtune_worker"  # trial user attribute: which runner (one call of run_batched) wrote it
OWNER_ATTR = "yawtune_owner"    # trial user attribute: "host:pid" of the process that ran it


def _within(frozen: list, allowed: int) -> list:
    """The leading trials of ``frozen`` holding at most ``allowed`` COMPLETE ones."""
    from optuna.trial import TrialState

    out = []
    for f in frozen:
        if f.state == TrialState.COMPLETE:
            if allowed <= 0:
                break
            allowed -= 1
        out.append(f)
    return out


def write_finished(study, frozen: list, target: int | None = None) -> tuple[list, bool]:
    """Add the finished trials ``frozen`` (FrozenTrial list) to ``study``, without taking
    it above ``target`` COMPLETE trials; returns (the trials written, whether the count was
    checked atomically with the write).

    On a database (SQLite, PostgreSQL, …) in one transaction: the study row is locked by
    a write first, the COMPLETE trials are counted, as many as still fit are inserted
    as Optuna's ``add_trial`` stores them (:func:`_insert`) and committed at once — all or
    none of them reach the storage, and the study never exceeds ``target``. (Optuna's own
    ``add_trials`` commits once per trial, ≈ 7 ms each on SQLite.) Elsewhere (a journal
    file) through ``study.add_trials``, the caller having checked the count just before."""
    from optuna.storages import RDBStorage

    backend = getattr(study._storage, "_backend", study._storage)  # under optuna's _CachedStorage
    if not isinstance(backend, RDBStorage):
        study.add_trials(frozen)
        return frozen, False
    from optuna.storages._rdb import models
    from optuna.storages._rdb.storage import _create_scoped_session
    from optuna.trial import TrialState

    for f in frozen:
        f._validate()
    sid = study._study_id
    # (optuna's cache reads the trials above its last finished id from the database: it sees these)
    with _create_scoped_session(backend.scoped_session) as session:
        # a write first: it takes SQLite's write lock (then the count below is the latest) and
        # PostgreSQL's row lock on the study, which Optuna's own trial creation takes too
        session.query(models.StudyModel).filter(models.StudyModel.study_id == sid).update(
            {models.StudyModel.study_name: models.StudyModel.study_name}, synchronize_session=False)
        if target is not None:
            done = session.query(models.TrialModel).filter(models.TrialModel.study_id == sid,
                                                           models.TrialModel.state == TrialState.COMPLETE).count()
            frozen = _within(frozen, target - done)
        _insert(session, sid, frozen)
    return frozen, True


def _insert(session, study_id: int, frozen: list) -> None:
    """The rows of the finished trials ``frozen``, as Optuna's ``add_trial`` stores them
    (numbers after the study's trials, values, parameters in their internal form with
    their distribution, attributes as JSON), inserted in two flushes rather than ≈ 12
    queries per trial. The caller holds the study's write lock. (The distributions need no
    compatibility check against the stored ones: a resumed study has the same search
    space, or optimise refuses it.)"""
    import json

    from optuna import distributions
    from optuna.storages._rdb import models
    from sqlalchemy import func

    n_before = session.query(func.count(models.TrialModel.trial_id)).filter(
        models.TrialModel.study_id == study_id).scalar()
    trials = [models.TrialModel(study_id=study_id, number=n_before + i, state=f.state,
                                datetime_start=f.datetime_start, datetime_complete=f.datetime_complete)
              for i, f in enumerate(frozen)]
    session.add_all(trials)
    session.flush()  # the trial ids
    rows = []
    for t, f in zip(trials, frozen, strict=True):
        for objective, value in enumerate(f.values or ()):
            stored, kind = models.TrialValueModel.value_to_stored_repr(value)
            rows.append(models.TrialValueModel(trial_id=t.trial_id, objective=objective, value=stored,
                                               value_type=kind))
        for name, value in f.params.items():
            dist = f.distributions[name]
            rows.append(models.TrialParamModel(trial_id=t.trial_id, param_name=name,
                                               param_value=dist.to_internal_repr(value),
                                               distribution_json=distributions.distribution_to_json(dist)))
        for key, value in f.user_attrs.items():
            rows.append(models.TrialUserAttributeModel(trial_id=t.trial_id, key=key, value_json=json.dumps(value)))
        for key, value in f.system_attrs.items():
            rows.append(models.TrialSystemAttributeModel(trial_id=t.trial_id, key=key,
                                                         value_json=json.dumps(value)))
        for step, value in f.intermediate_values.items():
            stored, kind = models.TrialIntermediateValueModel.intermediate_value_to_stored_repr(value)
            rows.append(models.TrialIntermediateValueModel(trial_id=t.trial_id, step=step,
                                                           intermediate_value=stored,
                                                           intermediate_value_type=kind))
    session.add_all(rows)


def run_batched(study_name: str, storage, space: SearchSpace, evaluator: BatchEvaluator, sampler, target: int, *,
                batch: int = BATCH_SIZE, workers: int = 1, seed: int | None = None, owner: str = "",
                on_trial: Callable[[Any], None] | None = None, should_stop: Callable[[], bool] | None = None,
                timing: dict | None = None) -> int:
    """Run trials of the shared study ``study_name`` in ``storage`` (an Optuna storage
    object) until it has ``target`` finished trials; returns the trials this call wrote.

    space        the search space (its ``ranges`` suggest; ``params`` makes the FilterParams)
    evaluator    the objective of K sets at once; its values (K, n_objectives) are told
    sampler      the Optuna sampler of the mirror (seeded for repeatable studies)
    batch        K: trials asked, evaluated and written together
    workers      how many runners of this run share the study (only to split the last trials)
    seed         seeds the sampling of searched parameters an enqueued trial leaves open
    owner        ``host:pid`` stored on every trial (runner.owner_tag())
    on_trial     called with each written trial (FrozenTrial: state, values, params)
    should_stop  polled between batches (a signal, a vanished parent): True ends the loop
    timing       if given, gets seconds added: 'objective_s' (the evaluator), 'optuna_s'
                 (all the rest), and of that 'sample_s' (the mirror's asks and
                 suggestions: the sampler), 'write_s' (the writes), 'sync_s' (the reads)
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
    parts = {"objective_s": 0.0, "sample_s": 0.0, "write_s": 0.0, "sync_s": 0.0}
    written = 0
    stop = should_stop or (lambda: False)

    def evaluate(trials) -> list[list[float]]:
        t0 = time.perf_counter()
        sets = [space.params({r.name: r.suggest(tr) for r in space.ranges}) for tr in trials]
        t1 = time.perf_counter()
        values = evaluator.values(sets)
        parts["sample_s"] += t1 - t0  # the relative sampler runs at the first suggestion
        parts["objective_s"] += time.perf_counter() - t1
        return [[float(x) for x in v] for v in values]

    def sync() -> int:
        """Take the others' finished trials into the mirror; the study's finished count."""
        t0 = time.perf_counter()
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
        parts["sync_s"] += time.perf_counter() - t0
        return done

    def waiting() -> bool:
        return bool(shared.get_trials(deepcopy=False, states=(TrialState.WAITING,)))

    t_start = time.perf_counter()
    try:
        done = sync()
        # enqueued trials (the presets): claimed through the shared study, one by one
        while done < target and not stop() and waiting():
            # (if another runner took the last one meanwhile, this is a random trial: as good as any)
            tr = shared.ask()
            try:
                tr.set_user_attr(OWNER_ATTR, owner)
                tr.set_user_attr(WORKER_ATTR, me)
                values = evaluate([tr])[0]
                t0 = time.perf_counter()
                frozen = shared.tell(tr, values)
                parts["write_s"] += time.perf_counter() - t0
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
            done = sync()
        from optuna.storages import RDBStorage

        # a database counts and writes in one transaction (write_finished); a journal file
        # cannot: there the last trials go one at a time, each after a fresh count
        exact = isinstance(getattr(shared._storage, "_backend", shared._storage), RDBStorage)
        while done < target and not stop():
            last = not exact and target - done <= _ONE_BY_ONE * batch
            k = 1 if last else max(1, min(batch, (target - done) // max(1, workers)))
            t0 = time.perf_counter()
            trials = [mirror.ask() for _ in range(k)]
            parts["sample_s"] += time.perf_counter() - t0
            values = evaluate(trials)
            t0 = time.perf_counter()
            frozen = []  # each finished (a NaN objective makes it FAIL, as in optimize)
            for tr, v in zip(trials, values, strict=True):
                tr.set_user_attr(OWNER_ATTR, owner)
                tr.set_user_attr(WORKER_ATTR, me)
                frozen.append(mirror.tell(tr, v, skip_if_finished=False))
            parts["sample_s"] += time.perf_counter() - t0
            if not exact:
                allowed = target - sync()
                frozen = _within(frozen, min(allowed, 1) if allowed <= _ONE_BY_ONE * batch else allowed)
            t0 = time.perf_counter()
            frozen, _ = write_finished(shared, frozen, target if exact else None)
            parts["write_s"] += time.perf_counter() - t0
            written += len(frozen)
            if on_trial is not None:
                for f in frozen:
                    on_trial(f)
            done = sync()
    finally:
        if timing is not None:
            total = time.perf_counter() - t_start
            timing["objective_s"] = timing.get("objective_s", 0.0) + parts["objective_s"]
            timing["optuna_s"] = timing.get("optuna_s", 0.0) + total - parts["objective_s"]
            for key in ("sample_s", "write_s", "sync_s"):
                timing[key] = timing.get(key, 0.0) + parts[key]
    return written
