"""Logs prepared once for tuning, with the reference each is scored against."""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import NOTHING_STORED, Interrupted, YawtuneError
from ..log import Log
from ..replay import PreparedLog
from ..scoring import Reference
from .progress import Reporter, stage
from .suite import SPLIT_HELDOUT, SPLIT_TRAIN, SuiteDefinition, emulated_logs, get_suite


@dataclass
class TuningLog:
    """One log of a tuning set, prepared once.

    label      how tables name it (file path, or ``scenario#seed``)
    split      'train', 'held-out seeds', 'held-out scenarios' or 'held-out'
    prepared   the log with its sensor steps cached per tilt mode
    reference  what it is scored against (truth, clean-window mag, or checkpoints)
    rate       (n,) deg/s yaw rate of the reference (for ``lag``), None for checkpoints
    """

    label: str
    split: str
    prepared: PreparedLog
    reference: Reference
    rate: np.ndarray | None = None

    def fingerprint(self) -> str:
        """A hash of what the filter and the score see (time, sensors, attitude, bias,
        reference), so a study is not resumed on logs that changed under the same name."""
        h = hashlib.sha1()
        pl = self.prepared
        for a in (pl.t, pl.gyro, pl.mag, pl.roll, pl.pitch, np.asarray(pl.bias, dtype=np.float64),
                  self.reference.mask, self.reference.values if self.reference.values is not None else np.zeros(0),
                  np.asarray(self.reference.checkpoints, dtype=np.float64)):
            h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()

    def to_json(self) -> dict:
        return {"label": self.label, "split": self.split, "samples": len(self.prepared),
                "duration_s": float(self.prepared.t[-1] - self.prepared.t[0]), "reference": self.reference.label}


def tuning_log(log: Log | PreparedLog, label: str, split: str, *, clean=None, checkpoints=None,
               calibration=None) -> TuningLog:
    """Prepare ``log`` for tuning with its best reference: truth where the log has it,
    else checkpoints, else the magnetic heading restricted to ``clean`` windows. A log
    with none of these is refused: scoring against the whole-log magnetic heading
    rewards a filter for copying the magnetometer (design §7). ``calibration`` (a
    :class:`~yawtune.calibration.Calibration`) replaces the log's own. A
    :class:`~yawtune.replay.PreparedLog` is used as it is (its sensor steps, already
    computed for a replay, are shared), unless ``calibration`` asks for another."""
    if isinstance(log, PreparedLog):
        prepared = log if calibration is None else PreparedLog(log.log, calibration, log.attitude)
        log = prepared.log
    else:
        prepared = PreparedLog(log, calibration)
    if log.has_truth() and checkpoints:
        raise YawtuneError(f"{label}: the log has ground truth, which optimise scores against, so the "
                           "{checkpoints} TIME:HEADING would be ignored; leave them out (they are for logs "
                           "without truth)", also=("checkpoints",))
    if log.has_truth():
        kind = "truth"
    elif checkpoints:
        kind = "checkpoint"
    elif clean:
        kind = "mag"
    else:
        raise YawtuneError(
            f"{label}: the log has no ground truth (truth_yaw or truth_qw … truth_qz), and optimise does not score "
            "against the whole-log magnetic heading (that rewards copying the magnetometer); give {clean} START:END "
            "windows known to be undisturbed, or {checkpoints} TIME:HEADING", also=("clean", "checkpoints"))
    ref = prepared.reference(kind, clean=clean or None, checkpoints=checkpoints or None)
    rate = None
    if ref.values is not None:
        rate = reference_rate(prepared.t, ref.values)
    return TuningLog(label, split, prepared, ref, rate)


def reference_rate(t: np.ndarray, values: np.ndarray) -> np.ndarray:
    """The yaw rate (n,) deg/s of a reference heading ``values`` (n,) deg over ``t`` (n,) s
    (for ``lag``). Samples without a reference (NaN: an optical dropout of BROAD's truth) are
    bridged linearly, so that a gap neither ends the unwrapping nor turns the rate NaN."""
    values = np.asarray(values, dtype=np.float64)
    if len(values) < 2:
        return np.zeros(max(1, len(values)))
    finite = np.isfinite(values)
    if not finite.any():
        return np.zeros(len(values))
    unwrapped = np.unwrap(values[finite], period=360.0)
    if not finite.all():
        unwrapped = np.interp(t, t[finite], unwrapped)
    return np.ascontiguousarray(np.gradient(unwrapped, t))


def suite_logs(suite: SuiteDefinition, progress: Reporter | None = None, *,
               emulated: Callable[[list[tuple]], list] | None = None) -> tuple[list[TuningLog], list[TuningLog]]:
    """(train, held-out) tuning logs of an emulated suite; ``progress`` reports the stage
    (emulating and preparing take seconds for the thesis suite). ``emulated``: where the
    logs come from, called with the [(scenario, seed, duration)] of the suite's members and
    returning a Log or PreparedLog each (default: :func:`~yawtune.tuning.suite.emulated_logs`,
    this process's cache; the report gives its own, which its pages share)."""
    suite.check()
    train, held = [], []
    members = list(suite.members())
    keys = [(scenario, seed, suite.duration) for scenario, seed, _split in members]
    with stage(progress, "emulating the suite", len(members)) as bar:
        logs = emulated_logs(keys, bar.update) if emulated is None else emulated(keys)
        for (scenario, seed, split), log in zip(members, logs, strict=True):
            tl = tuning_log(log, f"{scenario}#{seed}", split)
            (train if split == SPLIT_TRAIN else held).append(tl)
    return train, held


@dataclass(frozen=True)
class TrainingSource:
    """Where the training logs come from, so that a worker started with the *spawn*
    method (platforms without fork) can build them once itself. Picklable."""

    paths: tuple[str, ...] = ()
    suite: SuiteDefinition | None = None
    clean: tuple[tuple[float, float], ...] = ()
    checkpoints: tuple[tuple[float, float], ...] = ()
    manifest: str | None = None
    strict_time: bool = False
    mapping: str | None = None  # the column mapping of every file in ``paths``

    def __call__(self) -> list[TuningLog]:
        if self.suite is not None:
            return suite_logs(self.suite)[0]
        if self.manifest is not None:
            from ..manifest import read_manifest

            return manifest_logs(read_manifest(self.manifest).train, SPLIT_TRAIN, source=self.manifest)
        return file_logs(self.paths, SPLIT_TRAIN, clean=list(self.clean) or None,
                         checkpoints=list(self.checkpoints) or None, strict_time=self.strict_time,
                         mapping=self.mapping)


def file_logs(paths, split: str, *, clean=None, checkpoints=None, progress: Reporter | None = None,
              label: str = "preparing logs", strict_time: bool = False, mapping=None) -> list[TuningLog]:
    """Load log files (any format :func:`yawtune.io.load_log` reads; ``strict_time``: a
    repeated time stamp refused, not spread; ``mapping``: the column mapping of CSV exports,
    docs/logs.md) as tuning logs."""
    from ..io import load_log

    out = []
    with stage(progress, label, len(paths)) as bar:
        for p in paths:
            out.append(tuning_log(load_log(p, strict_time=strict_time, mapping=mapping), str(p), split, clean=clean,
                                  checkpoints=checkpoints))
            bar.advance()
    return out


def manifest_logs(entries, split: str, *, source: str = "manifest", progress: Reporter | None = None,
                  label: str = "preparing logs") -> list[TuningLog]:
    """The logs of manifest entries (:class:`~yawtune.manifest.ManifestEntry`), each with its
    own clean windows, checkpoints and calibration, labelled with the entry's label. A log
    that cannot be read or scored is one line naming the manifest (``source``) and entry."""
    out = []
    with stage(progress, label, len(entries)) as bar:
        for e in entries:
            where = f"{source}: log {e.index} ({e.label})"
            try:
                log = e.load()
                if not (log.has_truth() or e.clean or e.checkpoints):
                    raise YawtuneError("the log has no ground truth (truth_yaw); give its [[log]] table "
                                       "clean = [[START, END], …] windows known to be undisturbed, or "
                                       "checkpoints = [[TIME, HEADING], …]")
                tl = tuning_log(log, e.label, split, clean=e.clean or None, checkpoints=e.checkpoints or None,
                                calibration=e.load_calibration())
            except YawtuneError as exc:
                if str(e.path) in exc.message:  # the reader named the file already
                    raise YawtuneError(f"{source}: log {e.index}: {exc.message}", param=exc.param,
                                       value=exc.value, also=exc.also) from None
                raise YawtuneError(f"{where}: {exc.message}", param=exc.param, value=exc.value,
                                   also=exc.also) from None
            out.append(tl)
            bar.advance()
    return out


@dataclass(frozen=True)
class TrainingSet:
    """The logs a study tunes on and is judged on, and how a worker rebuilds them.

    train    tuning logs the study sees; heldout: logs it never sees (result table only)
    suite    the emulated suite they come from, None for log files
    source   rebuilds ``train`` in a spawned worker (``optimise(build=…)``)
    """

    train: list[TuningLog]
    heldout: list[TuningLog]
    suite: SuiteDefinition | None
    source: TrainingSource


def check_distinct_logs(paths, holdout) -> None:
    """Refuse a log given twice (it would count twice in the mean) and a held-out log that
    is also a training log (its "held-out" score would be a training score), as the
    manifest does: by inode, so a symlink or a hard link to a listed log is caught too, and
    by content, so a byte-identical copy under another name is too."""
    from pathlib import Path

    from ..fileio import duplicate_of, same_file

    seen: list[tuple[str, Path]] = []
    for param, given in [("paths", Path(p)) for p in paths] + [("holdout", Path(p)) for p in holdout]:
        for other_param, other in seen:
            what = duplicate_of(given, other)
            if what is None:
                continue
            link = same_file(given, other)  # (the held-out message says which)
            if param == other_param == "paths":
                message = f"is given twice ({what}); each log counts once"
            elif param == other_param:
                message = f"is held out twice ({what})"
            else:
                message = (f"is the training log {other}{'' if link else ' (a copy: the same bytes)'}; a "
                           "held-out log must be one the study never saw: hold out another log")
            raise YawtuneError(message, param=param, value=given)
        seen.append((param, given))


def training_set(paths=None, *, manifest=None, suite: str | None = None, holdout=None, scenarios=None,
                 train_seeds=None,
                 heldout_seeds=None, duration: float | None = None, clean=None, checkpoints=None,
                 announce: Callable[[SuiteDefinition], None] | None = None,
                 progress: Reporter | None = None, strict_time: bool = False, mapping=None) -> TrainingSet:
    """Log files (``paths``, with ``holdout`` files held out), a log ``manifest`` (a TOML
    file, :mod:`yawtune.manifest`: each log with its own split, clean windows, checkpoints
    and calibration) or an emulated suite
    (``suite`` name, default ``thesis``, changed by ``scenarios``, ``train_seeds``,
    ``heldout_seeds``, ``holdout`` scenario names and ``duration`` s), prepared for tuning.

    ``clean`` [(start, end)] s windows and ``checkpoints`` [(time s, heading deg)] give the
    reference of files without truth. ``announce`` is called with the suite before its
    logs are emulated (the CLI prints what is about to be built); ``progress`` reports the
    emulating and preparing of the logs (:mod:`.progress`)."""
    from ..signals import sigterm_as_interrupt

    try:
        with sigterm_as_interrupt():  # emulating the suite takes a while: Ctrl-C or kill may come now
            return _training_set(paths, manifest=manifest, suite=suite, holdout=holdout, scenarios=scenarios,
                                 train_seeds=train_seeds, heldout_seeds=heldout_seeds, duration=duration,
                                 clean=clean, checkpoints=checkpoints, announce=announce, progress=progress,
                                 strict_time=strict_time, mapping=mapping)
    except KeyboardInterrupt:
        raise Interrupted(NOTHING_STORED) from None


def _training_set(paths, *, manifest, suite, holdout, scenarios, train_seeds, heldout_seeds, duration, clean,
                  checkpoints, announce, progress, strict_time=False, mapping=None) -> TrainingSet:
    windows, marks = list(clean or []), list(checkpoints or [])
    if mapping is not None and (manifest is not None or not paths):
        # an emulated suite is read as the emulator wrote it, a manifest's logs as it says
        raise YawtuneError("{mapping} is for log files given as {paths}", param="mapping", also=("paths",))
    if strict_time and (manifest is not None or not paths):
        # an emulated suite's stamps never repeat, and a manifest's logs are read as it says
        raise YawtuneError("{strict_time} is for log files given as {paths}", param="strict_time", also=("paths",))
    if manifest is not None:
        return _manifest_set(manifest, paths=paths, suite=suite, holdout=holdout, scenarios=scenarios,
                             train_seeds=train_seeds, heldout_seeds=heldout_seeds, duration=duration,
                             clean=windows, checkpoints=marks, progress=progress)
    if paths and suite:
        raise YawtuneError("give either {paths} or {suite}, not both", param="paths", also=("suite",))
    if paths:
        for name, value in (("scenarios", scenarios), ("train_seeds", train_seeds),
                            ("heldout_seeds", heldout_seeds), ("duration", duration)):
            if value:
                raise YawtuneError("{" + name + "} belongs to {suite}; with {paths}, hold logs out with {holdout} FILE",
                                   param=name, also=("suite", "paths", "holdout"))
        check_distinct_logs(paths, holdout or [])
        train = file_logs(paths, SPLIT_TRAIN, clean=windows, checkpoints=marks, progress=progress,
                          label="preparing the training logs", strict_time=strict_time, mapping=mapping)
        held = file_logs(holdout or [], SPLIT_HELDOUT, clean=windows, checkpoints=marks, progress=progress,
                         label="preparing the held-out logs", strict_time=strict_time, mapping=mapping)
        source = TrainingSource(tuple(map(str, paths)), None, tuple(windows), tuple(marks), strict_time=strict_time,
                                mapping=None if mapping is None else str(mapping))
        return TrainingSet(train, held, None, source)
    for name, value in (("clean", windows), ("checkpoints", marks)):
        if value:  # an emulated log is scored against its ground truth: the option would be dropped
            raise YawtuneError("{" + name + "} is for log files without ground truth; the emulated suite is "
                               "scored against its truth, so give {paths} or leave it out", param=name, also=("paths",))
    suite_def = get_suite(suite or "thesis").with_changes(scenarios=scenarios, train_seeds=train_seeds,
                                                         heldout_seeds=heldout_seeds, holdout=holdout,
                                                         duration=duration)
    if announce is not None:
        announce(suite_def)
    train, held = suite_logs(suite_def, progress)
    return TrainingSet(train, held, suite_def, TrainingSource((), suite_def, tuple(windows), tuple(marks)))


def _manifest_set(manifest, *, progress, **others) -> TrainingSet:
    """The training set of a manifest; every other source of logs or references is refused
    (a manifest gives each log its own clean windows, checkpoints and split)."""
    from ..manifest import read_manifest

    for name, value in others.items():
        if value:
            where = "each [[log]] table gives its own " + name if name in ("clean", "checkpoints") else \
                "a manifest lists every log, its split with split = \"held-out\""
            raise YawtuneError("{" + name + "} does not go with {manifest}: " + where,
                               param=name, also=("manifest",))
    m = read_manifest(manifest)
    train = manifest_logs(m.train, SPLIT_TRAIN, source=str(m.path), progress=progress,
                          label="preparing the training logs")
    held = manifest_logs(m.held_out, SPLIT_HELDOUT, source=str(m.path), progress=progress,
                         label="preparing the held-out logs")
    return TrainingSet(train, held, None, TrainingSource(manifest=str(m.path)))
