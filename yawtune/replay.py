"""Replay: run filters over a log offline and score them (design §4).

>>> from yawtune import load_log, replay
>>> result = replay(load_log("logs/static_magnet.csv"), filters=["gyro", "thesis"])
>>> result.runs[1].scores["drift"]
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .calibration import Calibration
from .errors import YawtuneError
from .filters import DEFAULT_FILTERS, FILTERS, check_filter_names, run_filter
from .filters.params import FilterParams
from .filters.thesis import SensorSteps, Workspace, sensor_steps
from .log import Log
from .scoring import (Reference, detection_scores, make_reference, not_ready_warning, score_run_heading,
                      span_start)


class PreparedLog:
    """A log with its calibration resolved and the threshold-independent sensor steps
    cached per tilt mode, so that many parameter sets replay without recomputing them.

    attitude  'auto': the onboard roll/pitch columns when the log has them (the thesis
              path of design §3/§6, unchanged), else the 6D path when it has an
              accelerometer, else level; 'vqf6d': the 6D path (design §6.1, see
              :mod:`yawtune.attitude`) even when roll/pitch were logged; 'onboard': the
              Euler path with what the log has (roll/pitch columns, else the
              accelerometer's static tilt, else level).
    """

    def __init__(self, log: Log, calibration: Calibration | None = None, attitude: str = "auto") -> None:
        from .attitude import ATTITUDE_CHOICES
        from .log import ACC

        if attitude not in ATTITUDE_CHOICES:
            raise YawtuneError(f"choose one of {', '.join(ATTITUDE_CHOICES)}", param="attitude", value=repr(attitude))
        self.log = log
        self.calibration = calibration if calibration is not None else log.calibration()
        self.t = log.t
        self.gyro = log.gyro()
        self.mag = log.mag()
        has_acc = log.has(*ACC)
        self.bias = self.calibration.resolved_gyro_bias(self.gyro)
        self.warnings: list[str] = []
        if self.calibration.gyro_bias is None:
            from .calibration import BIAS_SAMPLES, STILL_GYRO_STD, STILL_MAG_STD, STILL_SECONDS, start_is_still

            if start_is_still(self.gyro, log.rate, self.mag) is False:
                self.warnings.append(
                    f"the gyro bias is the mean of the first {BIAS_SAMPLES} samples (as the firmware takes it), "
                    f"but the sensor is not still there (within {STILL_SECONDS:g} s a gyro axis spreads more than "
                    f"{STILL_GYRO_STD:g} deg/s or a field axis more than {STILL_MAG_STD:g} G): the heading will "
                    "drift; give the bias with a calibration file from `yawtune calibrate`")
        if attitude == "vqf6d" and not has_acc:
            raise YawtuneError(f"{log.source}: {{attitude}} vqf6d needs accelerometer columns acc_x, acc_y, acc_z",
                               param="attitude")
        # (a one-sample log has no sample time for VQF: it keeps the static tilt)
        use_6d = attitude == "vqf6d" or (attitude == "auto" and not log.has("roll", "pitch") and has_acc
                                         and len(self.t) > 1)
        self.attitude = "vqf6d" if use_6d else "onboard"
        self.sixd = None
        if use_6d:
            from .attitude import sixd_inputs

            self.sixd = sixd_inputs(self.t, self.gyro, self.acc, self.mag, self.bias, self.calibration)
            self.roll, self.pitch = self.sixd.roll_pitch()
            self.attitude_source = "VQF 6D (gyro + accelerometer)"
        else:
            self.roll, self.pitch, self.attitude_source = log.attitude()
        self._steps: dict[str, SensorSteps] = {}

    def __len__(self) -> int:
        return len(self.t)

    @functools.cached_property
    def step(self) -> float:
        """The median sample step (s) of ``t``: every run's detection scores need it."""
        return float(np.median(np.diff(self.t))) if len(self.t) > 1 else 0.0

    @functools.cached_property
    def acc(self) -> np.ndarray | None:
        """(n, 3) g, or None without an accelerometer: made on first use (the 6D path, the
        peers), as a log with roll/pitch columns replays without it."""
        from .log import ACC

        return self.log.vector(ACC) if self.log.has(*ACC) else None

    def steps(self, tilt: str) -> SensorSteps:
        """The kernel's inputs; on the 6D path the same for every ``tilt`` (it has no tilt formula)."""
        if self.sixd is not None:
            return self.sixd.steps
        if tilt not in self._steps:
            self._steps[tilt] = sensor_steps(self.t, self.gyro, self.mag, self.roll, self.pitch,
                                             self.bias, self.calibration, tilt)
        return self._steps[tilt]

    def orientation(self, heading) -> np.ndarray:
        """Full orientation (n, 4) [w, x, y, z] body → NED from a yaw filter's ``heading``
        (n,) deg: composed with the 6D orientation on the 6D path, else from the Euler
        angles (heading, the log's pitch and roll)."""
        from .attitude import quat_from_euler

        if self.sixd is not None:
            return self.sixd.compose(heading)
        return quat_from_euler(heading, self.pitch, self.roll)

    def reference(self, kind: str = "auto", clean=None, checkpoints=None) -> Reference:
        """What runs over this log are scored against (design §7; kinds as
        :func:`~yawtune.scoring.make_reference`). On the 6D path the values are in the yaw
        kernel's frame: a full-orientation truth gives the benchmark's earth-frame heading
        reference (north-aligned), an Euler yaw truth is turned by the 6D orientation's
        Euler offset (:mod:`yawtune.scoring`, its Decision)."""
        from .attitude import truth_orientation
        from .scoring import truth_north_aligned

        truth = self.log.array("truth_yaw") if self.log.has("truth_yaw") else None
        mag = self.steps("corrected").mag_heading
        on_6d = {}
        has_q = self.log.has("truth_qw", "truth_qx", "truth_qy", "truth_qz")
        wants_truth = kind in ("auto", "truth")
        if self.sixd is not None:
            offset = self.sixd.euler_offset()
            q_true = truth_orientation(self.log) if wants_truth and (truth is not None or has_q) else None
            if q_true is not None:
                truth = self.sixd.heading_reference(q_true)
            elif truth is not None:
                truth = truth - offset
            on_6d = {"frame": "6d", "orientation": q_true, "euler_offset": offset}
        elif has_q and wants_truth:
            # an orientation truth on the thesis path: the earth-frame error of the run's
            # orientation (Ψ, the log's pitch and roll), never the Euler yaw of q_true
            from .attitude import quat_from_euler
            from .geometry import heading_of_rotation, quat_conj, quat_mul

            q_true = truth_orientation(self.log)
            finite = np.all(np.isfinite(q_true), axis=1)
            q_tilt = quat_from_euler(np.zeros(len(self.t)), self.pitch, self.roll)
            truth = -heading_of_rotation(quat_mul(q_tilt, quat_conj(np.where(finite[:, None], q_true, 1.0))))
            truth[~finite] = np.nan
            on_6d = {"orientation": q_true}
        ref = make_reference(self.t, kind=kind, truth_yaw=truth, mag_heading=mag, clean=clean,
                             checkpoints=checkpoints, source=self.log.source,
                             north_aligned=truth_north_aligned(self.log.meta), **on_6d)
        # a reference that is no ground truth (a ULog's onboard estimate) says so
        named, said = self.log.meta.get("reference_label"), self.log.meta.get("reference_kind")
        if ref.kind == "truth" and named:
            ref.label = f"{named} (clean windows)" if clean else named
        elif ref.kind == "truth" and said:
            ref.label = f"truth: {said}" + ref.label[len("truth"):]
        mask_col = self.log.meta.get("score_mask")
        if mask_col and self.log.has(mask_col):
            ref.mask &= self.log.array(mask_col) > 0.5  # e.g. BROAD: score the movement phase only
        if ref.values is not None:
            ref.mask &= np.isfinite(ref.values)
        return ref


@dataclass
class FilterRun:
    """One filter with one parameter set over one log."""

    filter: str
    params: FilterParams | None
    outputs: dict[str, np.ndarray]
    scores: dict
    #: the set as given when it was in seconds (``params`` is then the samples set it ran as)
    given: FilterParams | None = None

    @property
    def label(self) -> str:
        return self.filter if self.params is None else f"{self.filter}[{self.params.name}]"

    def to_json(self) -> dict:
        out = {"filter": self.filter, "label": self.label,
               "params": None if self.params is None else self.params.to_dict(), "scores": self.scores}
        if self.given is not None:  # the set in seconds as given; "params" is what it ran as
            out["params_given"] = self.given.to_dict()
        return out


@dataclass
class ReplayResult:
    log: Log
    reference: Reference
    runs: list[FilterRun] = field(default_factory=list)

    notes: list[str] = field(default_factory=list)

    @property
    def warnings(self) -> list[str]:
        """What the user should know: the log's import warnings, then the replay's own."""
        return list(self.log.meta.get("warnings", [])) + [w for w in self.notes
                                                          if w not in self.log.meta.get("warnings", [])]

    def to_json(self) -> dict:
        return {"log": self.log.source, "samples": len(self.log), "duration": self.log.duration,
                "reference": self.reference.to_json(), "warnings": self.warnings,
                "results": [r.to_json() for r in self.runs]}

    def to_frame(self) -> pd.DataFrame:
        """The logged columns beside every run's per-sample outputs (``<label>.<output>``)."""
        cols = {c: self.log.data[c].to_numpy() for c in self.log.columns}
        for r in self.runs:
            for k, v in r.outputs.items():
                cols[f"{r.label}.{k}"] = v
        if self.reference.values is not None:
            cols["reference"] = self.reference.values
        return pd.DataFrame(cols)


def default_params(log: Log) -> FilterParams:
    """The firmware's parameters when the log says which ones it ran with, else ``tab4``."""
    fw = log.meta.get("firmware_params")
    if fw:
        p = FilterParams.from_dict({k: v for k, v in fw.items() if k != "name"}, source=f"{log.source} sidecar")
        return p.replace(name="firmware")
    return FilterParams.preset("tab4")


def score_run(prepared: PreparedLog, name: str, params: FilterParams | None, outputs: dict,
              reference: Reference, workspace: Workspace | None = None) -> dict:
    """All scores of one run: heading scores, detection scores where the log knows the
    disturbances, and the difference to the onboard filtered yaw where it was logged.
    ``workspace`` lends the score pass its scratch (else a fresh one)."""
    log = prepared.log
    n = len(prepared)
    work = None if workspace is None else workspace.take("score_work", 2 * n).reshape(2, n)
    scores = score_run_heading(prepared.t, outputs, reference, work)
    if params is None:  # a filter without thresholds has no warm-up to count
        scores.pop("not_ready", None)
    scores["reference"] = reference.kind
    if "failed" in outputs and log.has("truth_disturbed") and params is not None:
        params = params.for_times(prepared.t, log.source)  # a set in seconds: the periods it ran in samples
        scores.update(detection_scores(prepared.t, outputs["failed"], outputs["ready"],
                                       log.array("truth_disturbed"), params.period,
                                       params.mean_size + params.period, prepared.step, span_start(reference)))
    if "guard_trips" in outputs:  # the worst-case guard (design §10): how often it bounded a correction
        trips = outputs["guard_trips"]
        scores["guard_trips"] = int(trips[-1]) if len(trips) else 0
    if name == "thesis" and log.has("yaw_filtered"):
        scores["max_diff_onboard"] = float(np.max(np.abs(outputs["yaw"] - log.array("yaw_filtered"))))
    return scores


def replay(log: Log | PreparedLog, filters=DEFAULT_FILTERS, params: FilterParams | list[FilterParams] | None = None,
           *, reference: str = "auto", clean=None, checkpoints=None,
           calibration: Calibration | None = None, attitude: str = "auto", keep_outputs: bool = True,
           workspace: Workspace | None = None) -> ReplayResult:
    """Run ``filters`` over ``log`` with each parameter set and score them.

    params       one set or a list (compared side by side); default: the firmware's
                 (sidecar) or ``tab4``
    reference    'auto' (truth if the log has it, else checkpoints if given, else mag),
                 'truth', 'mag' or 'checkpoint'
    clean        [(start, end)] s windows known to be undisturbed (restrict scoring)
    checkpoints  [(t, heading change)] known headings relative to the first scored sample
    calibration  overrides the log's own calibration
    attitude     auto | vqf6d | onboard (see :class:`PreparedLog`)
    keep_outputs False: the runs keep their scores only (``outputs`` is empty), and every
                 run writes its outputs into one set of buffers, ``workspace`` or a new
                 :class:`~yawtune.filters.thesis.Workspace`: a long log then needs memory
                 for one run's outputs, not for all of them
    """
    if workspace is not None and keep_outputs:
        raise ValueError("a workspace's outputs are overwritten by the next run: pass keep_outputs=False with it")
    if not keep_outputs and workspace is None:
        workspace = Workspace()
    prepared = log if isinstance(log, PreparedLog) else PreparedLog(log, calibration, attitude)
    names = check_filter_names(filters)
    if params is None:
        param_sets = [default_params(prepared.log)]
    elif isinstance(params, FilterParams):
        param_sets = [params]
    else:
        param_sets = list(params)
    labels = [p.name for p in param_sets]
    if len(set(labels)) != len(labels):
        raise YawtuneError(f"parameter sets need distinct names to be compared, got {', '.join(labels)}")
    ref = prepared.reference(reference, clean, checkpoints)
    result = ReplayResult(prepared.log, ref, notes=list(prepared.warnings))
    for name in names:
        sets = param_sets if FILTERS[name].uses_params else [param_sets[0]]
        for given in sets:
            # a set in seconds, converted for this log's rate (run_filter would do the same):
            # the run and its detection scores count the samples it ran with
            p = given.for_times(prepared.t, prepared.log.source)
            outputs = run_filter(name, prepared, p, workspace=workspace)
            run_params = p if FILTERS[name].uses_params else None
            run = FilterRun(name, run_params, outputs, score_run(prepared, name, run_params, outputs, ref, workspace),
                            given=given if FILTERS[name].uses_params and given != p else None)
            result.runs.append(run)
            why = unscored_reason(prepared, run, ref)
            if why:
                result.notes.append(why)
            if not keep_outputs:
                run.outputs = {}
    return result


def unscored_reason(prepared: PreparedLog, run: FilterRun, ref: Reference) -> str | None:
    """Why ``run`` has no scores (every one '–'), or why they are mostly its gyro-only
    warm-up's (not ready for more than half the scored span), or None."""
    if not run.scores.get("scored_samples"):
        return f"{run.label}: no sample may be scored (the reference covers none), so nothing is scored"
    n = len(prepared)
    ready = run.outputs.get("ready")
    p = run.params
    if ready is not None and p is not None and p.mean_size + p.period > n and not np.asarray(ready, bool).any():
        return (f"{run.label}: mean_size {p.mean_size} (+ period {p.period}) samples is longer than the log "
                f"({n} samples): the filter never becomes ready, so its scores are those of its gyro-only "
                "warm-up; lower mean_size")
    return not_ready_warning(run.label, run.scores.get("not_ready"), prepared.log.source)


REPLAY_SUFFIXES = (".csv", ".parquet")


def check_replay_path(path: str | Path, *, param: str = "path") -> Path:
    """``path`` as a per-sample output file name (``.csv`` or ``.parquet``), checked before
    the work so that a bad name does not cost a replay; ``param`` names it in the error."""
    path = Path(path)
    if path.suffix.lower() not in REPLAY_SUFFIXES:
        raise YawtuneError("use a .csv or .parquet file name", param=param, value=path)
    return path


def write_replay(result: ReplayResult, path: str | Path, *, param: str = "path") -> Path:
    """Write the per-sample replay (``.csv`` or ``.parquet``); atomic."""
    from .fileio import atomic_path

    path = check_replay_path(path, param=param)
    frame = result.to_frame()
    with atomic_path(path, param=param) as tmp:
        if path.suffix.lower() == ".csv":
            from .log import unit_of

            units = {c: unit_of(c.rsplit(".", 1)[-1]) for c in frame.columns}
            angles = (".yaw", ".yaw_gyro", ".mag_angle", ".offset", ".heading_6d")
            units.update({c: "deg" for c in frame.columns if c.endswith(angles)})
            units["reference"] = "deg"
            frame.columns = [f"{c} [{units[c]}]" if units.get(c) else c for c in frame.columns]
            frame.to_csv(tmp, index=False)
        else:
            frame.to_parquet(tmp, index=False)
    return path
