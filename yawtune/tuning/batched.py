"""The trial loop of ``yawtune optimise``: K trials asked, evaluated in one compiled call
and written in one storage transaction.

Why: with Optuna's ``study.optimize`` on SQLite a trial cost ≈ 6 commits (create the
trial, one per suggested parameter, the result) and a read of the running trials per
``ask``; that, not the filter, was 75 % of a trial. Here the sampler runs on an
in-memory *mirror* of the study, the K sets of a batch go through
:meth:`~yawtune.filters.batch.BatchEvaluator.values` at once, and the shared storage
sees each finished trial once, complete, the whole batch in one transaction on a
database (:func:`write_finished`; one appended record per trial on a journal file).

Guarantees (tests in tests/test_tuning_batched.py, tests/test_tuning.py and
tests/reliability/):

- ``target`` is the study's total of finished (COMPLETE) trials. A batch never asks for
  more than the trials still missing (divided among the ``workers`` of this run), and the
  finished count is re-read from the shared storage after every batch (one read per
  batch, not per trial), so other workers and machines count too. On a database (SQLite,
  PostgreSQL) the count and the write are one locked transaction and what would exceed
  the target is dropped unwritten: the study ends with exactly ``target`` (plus at most
  R − 1 with R runners if the target falls within the enqueued presets, which are run one
  at a time). On a journal file the last 2·K trials go one at a time, each written only
  after a fresh count: as with one trial per runner, at most R − 1 above the target. The
  workers of one run share a ``budget`` (runner.TrialBudget) and together end exactly at
  the target on any storage; R counts the runners that do not share one (other runs).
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

from ..errors import YawtuneError
from ..filters.batch import BatchEvaluator
from . import _optuna_rdb
from ._optuna_rdb import _within, write_finished
from .space import SearchSpace

BATCH_SIZE = 8  # K: with 8 the sampler's constant liar sees few running trials, and the kernel has 8 sets to share
#: H: the sampler fits on at most 2·H finished trials. When the mirror holds more, it is
#: rebuilt from the H/4 best and the latest of the rest (H in all): a fit costs in
#: proportion to the trials it sees, so without a bound each suggestion of a 1000-trial
#: study fitted on up to 1000 trials and the sampler's time grew with the square of the
#: trials, the same in every worker (docs/performance.md). With 2·H = 200 a study of
#: up to 200 trials (the README's) is sampled exactly as on the whole history; TPE splits
#: off at most 25 trials as the good ones (Optuna's default gamma), all among the kept best.
HISTORY = 100
_ONE_BY_ONE = 2  # on a journal file, the last 2·K trials of the target go one at a time
_WAIT_FOR_SLOT = 0.05  # s: a worker whose missing trials are all in flight elsewhere asks again after this
WORKER_ATTR = "yawtune_worker"  # trial user attribute: which runner (one call of run_batched) wrote it
OWNER_ATTR = "yawtune_owner"    # trial user attribute: "host:pid" of the process that ran it


def run_batched(study_name: str, storage, space: SearchSpace, evaluator: BatchEvaluator, sampler, target: int, *,
                batch: int = BATCH_SIZE, workers: int = 1, seed: int | None = None, owner: str = "",
                history: int | None = HISTORY,
                on_trial: Callable[[Any], None] | None = None, should_stop: Callable[[], bool] | None = None,
                timing: dict | None = None, budget=None) -> int:
    """Run trials of the shared study ``study_name`` in ``storage`` (an Optuna storage
    object) until it has ``target`` finished trials; returns the trials this call wrote.

    space        the search space (its ``ranges`` suggest; ``params`` makes the FilterParams)
    evaluator    the objective of K sets at once; its values (K, n_objectives) are told
    sampler      the Optuna sampler of the mirror (seeded for repeatable studies)
    batch        K: trials asked, evaluated and written together
    workers      how many runners of this run share the study (only to split the last trials)
    seed         seeds the sampling of searched parameters an enqueued trial leaves open
    history      H: the sampler sees at most 2·H finished trials (:func:`bounded_mirror`); None: all
    owner        ``host:pid`` stored on every trial (runner.owner_tag())
    on_trial     called with each written trial (FrozenTrial: state, values, params)
    should_stop  polled between batches (a signal, a vanished parent): True ends the loop
    budget       shared by the workers of one run (runner.TrialBudget.for_worker): a batch
                 is taken from it, counting the others' trials in flight, so that together
                 they never pass ``target``; None: this runner alone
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
    seen: set[int] = set()  # numbers of the shared trials already in the mirror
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
            if tr.number not in seen:
                seen.add(tr.number)
                if tr.user_attrs.get(WORKER_ATTR) != me:
                    new.append(tr)
        if new:
            mirror.add_trials(new)
        parts["sync_s"] += time.perf_counter() - t0
        return done

    def bounded() -> None:
        """The mirror cut to ``history`` trials once it holds twice that (between batches:
        it has no running trial then)."""
        nonlocal mirror
        if history is not None and len(mirror.get_trials(deepcopy=False)) > 2 * history:
            t0 = time.perf_counter()
            mirror = bounded_mirror(mirror, history)
            parts["sample_s"] += time.perf_counter() - t0

    def waiting() -> bool:
        return bool(shared.get_trials(deepcopy=False, states=(TrialState.WAITING,)))

    def one_preset(k: int = 1) -> None:
        """Claim the next enqueued trial through the shared study and run it."""
        nonlocal written
        # (if another runner took the last one meanwhile, this is a random trial: as good as any)
        tr = shared.ask()
        try:
            tr.set_user_attr(OWNER_ATTR, owner)
            tr.set_user_attr(WORKER_ATTR, me)
            values = evaluate([tr])[0]
            t0 = time.perf_counter()
            frozen = _tell(shared, tr, values)
            parts["write_s"] += time.perf_counter() - t0
        except (optuna.exceptions.UpdateFinishedTrialError, ValueError):
            # SQLite cannot lock the row: two runners may pop the same enqueued trial,
            # and the other one finished it first. Its result counts; ours is dropped.
            if not _optuna_rdb.trial_state(shared, tr.number).is_finished():
                raise
            return
        written += 1
        if on_trial is not None:
            on_trial(frozen)

    def one_batch(k: int) -> None:
        """Ask, evaluate and write a batch of ``k`` trials."""
        nonlocal written, failed_in_a_row
        bounded()
        t0 = time.perf_counter()
        trials = [mirror.ask() for _ in range(k)]
        parts["sample_s"] += time.perf_counter() - t0
        values = evaluate(trials)
        t0 = time.perf_counter()
        frozen = []  # each finished (a NaN objective makes it FAIL, as in optimize: see _tell)
        for tr, v in zip(trials, values, strict=True):
            tr.set_user_attr(OWNER_ATTR, owner)
            tr.set_user_attr(WORKER_ATTR, me)
            frozen.append(_tell(mirror, tr, v, skip_if_finished=False))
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
        scored = any(f.state == TrialState.COMPLETE for f in frozen)
        failed_in_a_row = 0 if scored else failed_in_a_row + len(frozen)
        if failed_in_a_row >= _MAX_FAILED_IN_A_ROW:
            raise YawtuneError(_NOTHING_SCORED.replace("{n}", str(failed_in_a_row)), also=("items",))

    def run(want: Callable[[int], int], step: Callable[[int], None], done: int) -> int:
        """``step(k)`` until the study has ``target`` finished trials (or ``want`` is 0: no
        enqueued trial left), the count re-read after each; with a ``budget``, each ``k``
        taken from it (the read then done there, under its lock) and given back once written."""
        while done < target and not stop() and (k := want(done)):
            if budget is None:
                step(k)
                done = sync()
                continue
            k, done = budget.take(want, sync, target)
            if not k:  # the rest is in flight in the other workers, or the target is reached
                if done < target:
                    time.sleep(_WAIT_FOR_SLOT)
                continue
            try:
                step(k)
            finally:
                budget.written(k)
        return done

    def batch_size(done: int) -> int:
        last = not exact and target - done <= _ONE_BY_ONE * batch
        return 1 if last else max(1, min(batch, (target - done) // max(1, workers)))

    failed_in_a_row = 0  # trials in a row that scored nothing
    t_start = time.perf_counter()
    try:
        # enqueued trials (the presets): claimed through the shared study, one by one
        done = run(lambda done: int(waiting()), one_preset, sync())
        # a database counts and writes in one transaction (write_finished); a journal file
        # cannot: there the last trials go one at a time, each after a fresh count
        exact = _optuna_rdb.counts_atomically(shared)
        run(batch_size, one_batch, done)
    finally:
        if timing is not None:
            total = time.perf_counter() - t_start
            timing["objective_s"] = timing.get("objective_s", 0.0) + parts["objective_s"]
            timing["optuna_s"] = timing.get("optuna_s", 0.0) + total - parts["objective_s"]
            for key in ("sample_s", "write_s", "sync_s"):
                timing[key] = timing.get(key, 0.0) + parts[key]
    return written


def bounded_mirror(mirror, history: int):
    """A new in-memory study with the same sampler and ``history`` of ``mirror``'s finished
    trials, in their order (TPE weighs the latest most): the ``history // 4`` best (on one
    objective the lowest values; on several the first Pareto fronts' trials, as many) and
    the latest of the others. FAIL trials go: the sampler does not fit on them."""
    import optuna
    from optuna.trial import TrialState

    done = mirror.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    n_best = history // 4
    if len(mirror.directions) == 1:
        sign = 1.0 if mirror.direction == optuna.study.StudyDirection.MINIMIZE else -1.0
        best = sorted(done, key=lambda t: (sign * t.value, t.number))[:n_best]
    else:
        best = [t for t in mirror.best_trials][:n_best]
    keep = {t.number for t in best}
    rest = [t for t in done if t.number not in keep]
    keep.update(t.number for t in rest[max(0, len(rest) - (history - len(keep))):])
    fresh = optuna.create_study(directions=mirror.directions, sampler=mirror.sampler)
    fresh.add_trials([t for t in done if t.number in keep])
    return fresh


#: a runner stops when this many trials in a row scored nothing: the study's target of
#: finished trials would never be reached (it ran on, failing trials, until interrupted)
_MAX_FAILED_IN_A_ROW = 200
_NOTHING_SCORED = ("the last {n} trials all failed: nothing was scored (their objective is NaN: no sample of a "
                   "training log could be scored); narrow the {items} ranges and run the same command again (the "
                   "finished trials are kept)")


def _tell(study, trial, values: list[float], **kw):
    """``study.tell(trial, values)``, with a trial whose objective is not finite (a log on
    which nothing could be scored) told FAIL directly: what Optuna does with
    it too, but Optuna says so with a Python warning and its source line on stderr ("The
    value nan is not acceptable"); the result's count of failed trials says it here."""
    import math

    from optuna.trial import TrialState

    if all(math.isfinite(v) for v in values):
        return study.tell(trial, values, **kw)
    return study.tell(trial, state=TrialState.FAIL, **kw)
