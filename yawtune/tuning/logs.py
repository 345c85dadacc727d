"""Logs prepared once for tuning, with the reference each is scored against."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from ..errors import YawtuneError
from ..log import Log
from ..replay import PreparedLog
from ..scoring import Reference
from .suite import SPLIT_TRAIN, SuiteDefinition, emulated_log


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


def tuning_log(log: Log, label: str, split: str, *, clean=None, checkpoints=None) -> TuningLog:
    """Prepare ``log`` for tuning with its best reference: truth where the log has it,
    else checkpoints, else the magnetic heading restricted to ``clean`` windows. A log
    with none of these is refused: scoring against the whole-log magnetic heading
    rewards a filter for copying the magnetometer (SPEC §7)."""
    prepared = PreparedLog(log)
    if log.has("truth_yaw"):
        kind = "truth"
    elif checkpoints:
        kind = "checkpoint"
    elif clean:
        kind = "mag"
    else:
        raise YawtuneError(
            f"{label}: the log has no ground truth (truth_yaw), and optimise does not score against the "
            "whole-log magnetic heading (that rewards copying the magnetometer); give {clean} START:END "
            "windows known to be undisturbed, or {checkpoints} TIME:HEADING", also=("clean", "checkpoints"))
    ref = prepared.reference(kind, clean=clean or None, checkpoints=checkpoints or None)
    rate = None
    if ref.values is not None:
        unwrapped = np.unwrap(ref.values, period=360.0)
        rate = np.ascontiguousarray(np.gradient(unwrapped, prepared.t)) if len(unwrapped) > 1 else np.zeros(1)
    return TuningLog(label, split, prepared, ref, rate)


def suite_logs(suite: SuiteDefinition) -> tuple[list[TuningLog], list[TuningLog]]:
    """(train, held-out) tuning logs of an emulated suite."""
    suite.check()
    train, held = [], []
    for scenario, seed, split in suite.members():
        log = emulated_log(scenario, seed, suite.duration)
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

    def __call__(self) -> list[TuningLog]:
        if self.suite is not None:
            return suite_logs(self.suite)[0]
        return file_logs(self.paths, SPLIT_TRAIN, clean=list(self.clean) or None,
                         checkpoints=list(self.checkpoints) or None)


def file_logs(paths, split: str, *, clean=None, checkpoints=None) -> list[TuningLog]:
    """Load log files (any format :func:`yawtune.io.load_log` reads) as tuning logs."""
    from ..io import load_log

    return [tuning_log(load_log(p), str(p), split, clean=clean, checkpoints=checkpoints) for p in paths]
