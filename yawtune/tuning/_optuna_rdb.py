"""The one door to Optuna's internals: everything yawtune does below Optuna's
public API is here, checked against the installed Optuna, with the public API as the
fallback: the batched write of finished trials (below) and the all-or-nothing journal
appends (:func:`all_or_nothing_journal_backend`).

Why it exists: the batched trial loop (:mod:`.batched`) writes a batch of finished trials in
one database transaction, counted against the target under the study's write lock, where
Optuna's public ``add_trials`` commits once per trial (≈ 7 ms each on SQLite) and cannot
count atomically. That needs Optuna's SQLAlchemy models and its scoped session
(``optuna.storages._rdb``), the storage behind a ``Study`` and its id. Optuna may change them
in any release; :func:`rdb_internals_usable` checks that the pieces exist with the columns
used, and when they do not, :func:`write_finished` takes the public ``add_trials`` (still
correct, one commit per trial, the count checked just before the write instead of inside it).
"""

from __future__ import annotations

import functools

_MODELS = ("StudyModel", "TrialModel", "TrialValueModel", "TrialParamModel", "TrialUserAttributeModel",
           "TrialSystemAttributeModel", "TrialIntermediateValueModel")
_COLUMNS = {"StudyModel": ("study_id", "study_name"), "TrialModel": ("trial_id", "study_id", "number", "state"),
            "TrialValueModel": ("trial_id", "objective", "value", "value_type")}


@functools.cache
def rdb_internals_usable() -> bool:
    """Whether the installed Optuna has the internals :func:`write_finished` uses (checked once)."""
    try:
        from optuna.storages._rdb import models
        from optuna.storages._rdb.storage import _create_scoped_session  # noqa: F401
    except ImportError:
        return False
    for name in _MODELS:
        if not hasattr(models, name):
            return False
    for name, columns in _COLUMNS.items():
        model = getattr(models, name)
        if not all(hasattr(model, c) for c in columns):
            return False
    return hasattr(models.TrialValueModel, "value_to_stored_repr") and hasattr(
        models.TrialIntermediateValueModel, "intermediate_value_to_stored_repr")


def _backend(study):
    """The storage object behind ``study`` (under Optuna's cache wrapper, if any)."""
    storage = getattr(study, "_storage", None)
    return getattr(storage, "_backend", storage)


def _rdb_backend(study):
    """The RDBStorage behind ``study`` when the batch write may use its internals, else None."""
    from optuna.storages import RDBStorage

    backend = _backend(study)
    return backend if isinstance(backend, RDBStorage) and rdb_internals_usable() else None


def counts_atomically(study) -> bool:
    """Whether :func:`write_finished` counts and writes ``study``'s trials in one transaction."""
    return _rdb_backend(study) is not None


def trial_state(study, number: int):
    """The current state of trial ``number`` of ``study``, read from its storage (public API)."""
    return next(t.state for t in study.get_trials(deepcopy=False) if t.number == number)


def fail_running_trial(study, trial) -> None:
    """Mark the RUNNING ``trial`` (a FrozenTrial) of ``study`` FAIL, by the public ``tell``
    (which another process may race: it raises when the trial finished meanwhile)."""
    from optuna.trial import TrialState

    study.tell(trial.number, state=TrialState.FAIL, skip_if_finished=False)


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
    backend = _rdb_backend(study)
    if backend is None:
        if target is not None:  # no transaction to count in: as close as the public API gets
            from optuna.trial import TrialState

            frozen = _within(frozen, target - len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))))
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


class JournalWriteError(OSError):
    """An ``OSError`` of a write to a journal file (a full disk, a read-only file system):
    the storage's error, which :func:`storage_errors` turns into one line."""


def all_or_nothing_journal_backend(path, *, repair: bool = True):
    """Optuna's journal file backend, with every append all or nothing.

    Optuna appends an operation as one JSON line; a write that fails part-way (a full disk,
    a quota, Ctrl-C, ``kill -9``) leaves a torn line, and the next append joins the torn
    line to its own, after which the journal no longer loads (every resume failed with an
    ``AttributeError``). Here a failed append cuts the file back to its length before the
    append, under the journal's lock, and opening a journal cuts a torn last line left by
    a process killed mid-write: the journal only ever holds whole operations, so a study
    resumes with every trial that was finished. ``repair=False`` (a command that only
    reads) leaves a torn line where it is: the reader skips it."""
    import contextlib
    import os

    from optuna.storages.journal import JournalFileBackend

    try:  # the journal's own lock, which Optuna's writers hold: an internal name (checked here)
        from optuna.storages.journal._file import get_lock_file
    except ImportError:  # an Optuna without it: its plain backend (a torn line stays possible)
        return JournalFileBackend(str(path))

    class AllOrNothingJournalFileBackend(JournalFileBackend):
        def __init__(self, file_path: str) -> None:
            super().__init__(file_path)
            if repair:
                self._cut_torn_tail()

        def _cut_torn_tail(self) -> None:
            try:
                if not os.path.getsize(self._file_path) or not os.access(self._file_path, os.W_OK):
                    return  # a read-only journal is only read, and the reader skips a torn last line
                with open(self._file_path, "rb") as f:  # the usual case, whole, needs no lock
                    f.seek(-1, os.SEEK_END)
                    if f.read(1) == b"\n":
                        return
                # torn, or an append in progress: look again under the lock writers hold
                with get_lock_file(self._lock), open(self._file_path, "rb+") as f:
                    size = f.seek(0, os.SEEK_END)
                    f.seek(size - 1)
                    if f.read(1) == b"\n":
                        return
                    keep, step = size, 1 << 16
                    while keep > 0:  # back to the last line end
                        start = max(0, keep - step)
                        f.seek(start)
                        chunk = f.read(keep - start)
                        at = chunk.rfind(b"\n")
                        if at >= 0:
                            keep = start + at + 1
                            break
                        keep = start
                    f.truncate(keep)
                    f.flush()
                    os.fsync(f.fileno())
            except OSError:
                return  # cannot take the lock or write (a read-only place): the reader copes

        def append_logs(self, logs) -> None:
            import json

            text = "\n".join(json.dumps(log, separators=(",", ":")) for log in logs) + "\n"
            try:
                with get_lock_file(self._lock):
                    size = os.path.getsize(self._file_path)
                    try:
                        with open(self._file_path, "ab") as f:
                            f.write(text.encode("utf-8"))
                            f.flush()
                            os.fsync(f.fileno())
                    except BaseException:
                        with contextlib.suppress(OSError):  # shrinking a file needs no free space
                            os.truncate(self._file_path, size)
                        raise
            except OSError as exc:
                raise JournalWriteError(exc.errno, exc.strerror or str(exc), self._file_path) from exc

    return AllOrNothingJournalFileBackend(str(path))


@functools.cache
def vectorised_tpe_tails() -> bool:
    """Let Optuna's TPE compute the log of the normal CDF with scipy's vectorised
    ``log_ndtr`` instead of its own scalar Python function mapped over the array (once per
    process; returns whether it is in place).

    Why: for an integer parameter (``mean_size``) every suggestion evaluates the Gaussian
    mass of each candidate under each of the study's trials, and Optuna 5 does that one
    Python call per number: 24 candidates × every trial, per suggestion, which made the
    sampler cost grow with the square of the trials (28 s of 45 s for 1000 trials, see
    docs/performance.md). scipy's function is the same quantity; it is checked here
    against Optuna's on its whole range (both tails and the series below −20) and not
    used when they differ or the private function is not where it was."""
    try:
        import numpy as np
        from optuna.samplers._tpe import _truncnorm
        from scipy.special import log_ndtr
    except ImportError:
        return False
    original = getattr(_truncnorm, "_log_ndtr", None)
    if original is None or getattr(original, "_yawtune", False):
        return original is not None
    grid = np.concatenate([np.linspace(-60.0, 60.0, 4801), [-1e4, -20.0, 0.0, 6.0, 1e4]])
    if not np.allclose(original(grid), log_ndtr(grid), rtol=1e-6, atol=1e-12):
        return False

    def _log_ndtr(a):
        return log_ndtr(np.asarray(a, dtype=float))

    _log_ndtr._yawtune = True
    _truncnorm._log_ndtr = _log_ndtr
    return True


def batch_tpe_sampler(batch: int, **options):
    """Optuna's TPE sampler (``options`` as ``TPESampler`` takes them) that suggests the
    ``batch`` trials asked together from one fit of its model instead of one fit each.

    Why: a fit (Parzen estimators of the good and the other trials, the acquisition of its
    candidates) costs ≈ 14 ms whatever the trials, more than the objective of a trial
    (≈ 12 ms): the sampler was the larger part of a study and did not get cheaper per trial
    with more workers (docs/performance.md). Here the first suggestion of a batch
    fits once, draws ``batch`` groups of the usual 24 candidates from the good trials'
    estimator and takes the best of each group: each proposal is one TPE would make from
    that model, the batch's others are the other groups' best. The model is refitted as
    soon as the study has a trial more that finished (every batch of the trial loop).
    The TPE internals used (``_sample``, ``_compute_acquisition_func``,
    ``_n_ei_candidates``) are checked; without them this is the plain TPE sampler."""
    import numpy as np
    import optuna
    from optuna.samplers import TPESampler
    from optuna.trial import TrialState

    usable = all(hasattr(TPESampler, a) for a in ("_sample", "_compute_acquisition_func", "_sample_relative"))
    if batch <= 1 or not usable:
        return TPESampler(**options)

    finished = (TrialState.COMPLETE, TrialState.PRUNED, TrialState.FAIL)

    class _BatchTPESampler(TPESampler):
        def __init__(self):
            super().__init__(**options)
            self._batch_key = None
            self._queue: list[dict] = []
            self._relative = False
            self._recorded = None
            if not hasattr(self, "_n_ei_candidates"):
                raise AttributeError("_n_ei_candidates")

        def _sample_relative(self, study, trial, search_space):
            self._relative = True
            try:
                return super()._sample_relative(study, trial, search_space)
            finally:
                self._relative = False

        def _compute_acquisition_func(self, samples, mpe_below, mpe_above):
            values = super()._compute_acquisition_func(samples, mpe_below, mpe_above)
            self._recorded = (samples, values)
            return values

        def _sample(self, study, trial, search_space):
            if not self._relative:  # a parameter outside the relative space: TPE's own way
                return super()._sample(study, trial, search_space)
            done = study.get_trials(deepcopy=False, states=finished)
            key = (id(study), len(done), max((t.number for t in done), default=-1), tuple(search_space))
            if key == self._batch_key and self._queue:
                return self._queue.pop(0)
            n_ei = self._n_ei_candidates
            self._n_ei_candidates = n_ei * batch
            self._recorded = None
            try:
                first = super()._sample(study, trial, search_space)
            finally:
                self._n_ei_candidates = n_ei
            self._batch_key, self._queue = key, []
            if self._recorded is None:
                return first
            samples, values = self._recorded
            groups = np.asarray(values).reshape(batch, n_ei)
            best = np.argmax(groups, axis=1) + np.arange(batch) * n_ei
            top = int(np.argmax(values))  # the one TPE itself returned (first)
            for idx in best:
                if int(idx) == top:
                    continue
                self._queue.append({name: dist.to_external_repr(samples[name][idx].item())
                                    for name, dist in search_space.items()})
            return first

    try:
        return _BatchTPESampler()
    except AttributeError:
        optuna.logging.get_logger("yawtune").debug("TPE internals changed: one fit per trial")
        return TPESampler(**options)
