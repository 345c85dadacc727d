"""The BROAD benchmark (Laidig et al. 2021) with the benchmark's own metric.

Per trial, for every filter row, the orientation error in the earth frame
q_err = q_est ⊗ q_true⁻¹ (both normalised; the metric is the same in ENU and in NED,
because changing the earth frame conjugates q_err by a rotation that keeps w and |z|):

    heading error      2·atan(|z / w|)
    inclination error  2·acos(√(w² + z²))
    total error        2·acos(|w|)

RMSE in degrees over the ``movement`` samples, rows with a NaN truth left out, no
heading offset removed (the truth is aligned to magnetic north). A group's score
(undisturbed / magnetic disturbance) is the mean of its trials' RMSEs.

Rows: the thesis filter with ``tab4`` and ``tab6`` (and a given parameter set), ``gyro``,
``dcm`` when it is registered, and the peers ``vqf``, ``fusion``, ``madgwick``. The yaw-only
filters start from the absolute magnetic heading (``heading="absolute"``) and their
heading is composed with the 6D orientation (:mod:`yawtune.attitude`) into a full
orientation; the peers and ``dcm`` give their own full orientation (quaternion). A
registered filter that gives neither a quaternion nor roll/pitch has its Euler yaw put on
the 6D tilt.

>>> result = benchmark_broad("data/broad")
>>> result.to_json()["groups"]
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .geometry import heading_of_rotation, quat_conj, quat_mul, quat_normalise
from .errors import YawtuneError
from .filters import FILTERS, run_filter
from .filters.params import FilterParams
from .records import finite_or_none as _num  # JSON has no NaN: a score without samples is null

GROUP_UNDISTURBED = "undisturbed"
GROUP_DISTURBED = "magnetic disturbance"
THESIS_PRESETS = ("tab4", "tab6")
PEER_ROWS = ("vqf", "fusion", "madgwick")


def orientation_errors(q_est: np.ndarray, q_true: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(heading, inclination, total) error (n,) deg of estimates ``q_est`` against
    ``q_true``, both (n, 4) [w, x, y, z] body → earth; NaN where either is NaN."""
    e = quat_mul(quat_normalise(q_est), quat_conj(quat_normalise(q_true)))
    w, z = e[:, 0], e[:, 3]
    with np.errstate(invalid="ignore", divide="ignore"):
        heading = np.abs(heading_of_rotation(e))  # = 2·atan(|z / w|)
        inclination = 2.0 * np.arccos(np.clip(np.sqrt(w * w + z * z), 0.0, 1.0))
        total = 2.0 * np.arccos(np.clip(np.abs(w), 0.0, 1.0))
    return heading, np.degrees(inclination), np.degrees(total)


def _mean(values: list[float]) -> float:
    """The mean of the finite ``values`` (NaN when there are none, without numpy's warning)."""
    finite = [v for v in values if math.isfinite(v)]
    return float(np.mean(finite)) if finite else math.nan


def rmse(errors: np.ndarray, mask: np.ndarray | None = None) -> float:
    """RMS (deg) of ``errors`` (n,) deg over ``mask`` (n,) bool, NaN samples left out."""
    e = np.asarray(errors, dtype=np.float64)
    keep = np.isfinite(e) if mask is None else (np.asarray(mask, dtype=bool) & np.isfinite(e))
    if not keep.any():
        return math.nan
    return float(np.sqrt(np.mean(e[keep] ** 2)))


@dataclass(frozen=True)
class TrialScore:
    trial: str
    group: str
    filter: str
    heading_rmse: float  # deg
    inclination_rmse: float  # deg
    total_rmse: float  # deg
    #: the fraction of the scored span the row was not ready (a filter with thresholds), else None
    not_ready: float | None = None
    #: deg, the truth frame's heading offset removed from the heading and total RMSE (a
    #: truth not aligned with north, docs/logs.md §5), else None
    heading_offset: float | None = None

    def to_json(self) -> dict:
        out = {"trial": self.trial, "group": self.group, "filter": self.filter,
               "heading_rmse": _num(self.heading_rmse), "inclination_rmse": _num(self.inclination_rmse),
               "total_rmse": _num(self.total_rmse)}
        out |= {"not_ready": self.not_ready} if self.not_ready is not None else {}
        return out | ({"heading_offset": self.heading_offset} if self.heading_offset is not None else {})


@dataclass(frozen=True)
class GroupScore:
    group: str
    filter: str
    heading_rmse: float  # deg, mean of the group's trial RMSEs
    inclination_rmse: float
    total_rmse: float
    trials: int

    def to_json(self) -> dict:
        return {"group": self.group, "filter": self.filter, "heading_rmse": _num(self.heading_rmse)}


@dataclass
class BenchmarkResult:
    """Scores per trial and filter row, and per group (mean over the group's trials)."""

    trials: list[TrialScore] = field(default_factory=list)
    groups: list[GroupScore] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)  # a trial with nothing to score, as replay warns

    @property
    def group_names(self) -> list[str]:
        return list(dict.fromkeys(g.group for g in self.groups))

    def best(self, group: str) -> str | None:
        """The filter row with the lowest mean heading RMSE in ``group``."""
        rows = [g for g in self.groups if g.group == group and math.isfinite(g.heading_rmse)]
        return min(rows, key=lambda g: g.heading_rmse).filter if rows else None

    def to_json(self) -> dict:
        out = {"trials": [t.to_json() for t in self.trials], "groups": [g.to_json() for g in self.groups]}
        return out | ({"warnings": list(self.warnings)} if self.warnings else {})


def trial_group(name: str, info: str = "") -> str:
    """'undisturbed' or 'magnetic disturbance' from a BROAD file name (``NN_undisturbed_…``,
    ``NN_disturbed_…``), else from the file's ``info`` attribute."""
    for text in (name, info):
        m = re.search(r"(?:^|[_\s:])(un)?disturbed[_\s]", text)
        if m:
            return GROUP_UNDISTURBED if m.group(1) else GROUP_DISTURBED
    return "other"


def broad_trials(directory: str | Path) -> list[Path]:
    """The ``*.hdf5`` trials of a BROAD directory, sorted by name."""
    d = Path(directory)
    if not d.exists():
        raise YawtuneError(f"{d}: no such directory")
    if not d.is_dir():
        raise YawtuneError(f"{d}: not a directory; give the directory that holds the BROAD .hdf5 trials")
    trials = sorted(p for p in d.iterdir() if p.suffix.lower() in (".hdf5", ".h5") and p.is_file())
    if not trials:
        raise YawtuneError(f"{d}: no BROAD trials (*.hdf5) in this directory")
    return trials


def default_rows(params: FilterParams | None = None) -> list[str]:
    rows = [f"thesis[{p}]" for p in THESIS_PRESETS]
    if params is not None:
        if params.name in THESIS_PRESETS:
            raise YawtuneError("{params}: the set is named " + repr(params.name) + " like a preset row; "
                               "give it another name = \"…\" in its [filter] table", param="params")
        rows.append(f"thesis[{params.name}]")
    rows.append("gyro")
    if "dcm" in FILTERS:
        rows.append("dcm")
    rows.extend(PEER_ROWS)
    return rows


def select_rows(names: list[str] | None, params: FilterParams | None = None) -> list[str]:
    """Rows for ``--filter`` names: a row label (``thesis[tab4]``, ``vqf`` …) or ``thesis`` for all thesis rows."""
    rows = default_rows(params)
    if not names:
        return rows
    out: list[str] = []
    for n in names:
        picked = [r for r in rows if r == n or r.startswith(f"{n}[")]
        if not picked:
            raise YawtuneError(f"the benchmark's rows are {', '.join(rows)} (or 'thesis' for all)",
                               param="filters", value=repr(n))
        out.extend(r for r in picked if r not in out)
    return out


def _row_params(row: str, params: FilterParams | None) -> FilterParams:
    if row.startswith("thesis["):
        name = row[len("thesis["):-1]
        base = params if params is not None and params.name == name else FilterParams.preset(name)
    else:
        base = FilterParams()
    return base.replace(heading="absolute")


def run_row(row: str, prepared, params: FilterParams | None = None, workspace=None) -> dict[str, np.ndarray]:
    """The outputs of one benchmark row over a prepared trial (:func:`~yawtune.filters.run_filter`;
    ``workspace``: the kernel's output buffers, reused from row to row and trial to trial, so
    the outputs are valid until the next call with it)."""
    return run_filter(row.split("[", 1)[0], prepared, _row_params(row, params), workspace=workspace)


def orientation_of_run(outputs: dict, prepared) -> np.ndarray:
    """The full orientation (n, 4) body → NED of a run's ``outputs`` over a prepared trial:
    its own quaternion (peers, dcm, the yaw filters composed on the 6D path), else its Euler
    angles, else its Euler yaw put on the 6D tilt."""
    from .filters.peers import QUAT_OUTPUTS, orientation_of

    if all(k in outputs for k in QUAT_OUTPUTS):
        return orientation_of(outputs)
    from .attitude import quat_about_z, quat_from_euler, yaw_of

    if "roll" in outputs and "pitch" in outputs:  # an AHRS with its own tilt (Euler angles)
        return quat_from_euler(outputs["yaw"], outputs["pitch"], outputs["roll"])
    if prepared.sixd is not None:
        # an Euler yaw without a tilt: turned about the vertical so that the 6D orientation
        # gets exactly that Euler yaw (R_z(a)·R_z(ψ)R_y(θ)R_x(φ) has yaw ψ + a)
        q6 = prepared.sixd.quat
        return quat_mul(quat_about_z(outputs["yaw"] - yaw_of(q6)), q6)
    return prepared.orientation(outputs["yaw"])


def load_trial(path: str | Path):
    """A BROAD trial as a :class:`~yawtune.log.Log`, refused (one line) when it cannot be
    scored: unreadable, malformed, without a movement dataset or without optical truth.
    ``report --broad`` calls it for every trial before any work."""
    from .io import load_log
    from .io.broad import truth_quaternion

    path = Path(path)
    log = load_log(path)
    if not log.has("movement"):
        raise YawtuneError(f"{path}: no 'movement' dataset; the benchmark scores the movement phase only")
    truth_quaternion(log)  # no opt_quat: refused here
    return log


def prepare_trials(paths, calibration=None) -> dict:
    """{trial path: PreparedLog} of the trials ``paths``, each loaded by :func:`load_trial`
    (refused there, one line) — what :func:`benchmark_broad` takes as ``prepared``, so that a
    caller that scores the trials more than once loads each once."""
    from .replay import PreparedLog

    return {Path(p): PreparedLog(load_trial(p), calibration) for p in paths}


def unscored_reason(log, q_true: np.ndarray) -> str | None:
    """Why no sample of a trial can be scored (None: some can): the benchmark scores the
    movement phase where the optical truth is there (a log without ``movement``: every
    sample with a truth)."""
    if not log.has("movement"):
        return None if np.all(np.isfinite(q_true), axis=1).any() else "no finite orientation truth"
    moving = log.array("movement") > 0.5
    if not moving.any():
        return "no movement samples (the benchmark scores the movement phase only)"
    if not (moving & np.all(np.isfinite(q_true), axis=1)).any():
        return "no optical truth (opt_quat) during the movement phase"
    return None


def score_trial(path: str | Path, rows: list[str], params: FilterParams | None = None,
                calibration=None, workspace=None, warnings: list[str] | None = None,
                prepared=None) -> list[TrialScore]:
    """Every row's RMSEs on one trial. ``calibration`` (a :class:`~yawtune.calibration.Calibration`,
    e.g. an ellipsoid fit with hard and soft iron) replaces the trial's own (none: identity)
    for every row: the thesis kernel (6D path), dcm and the peers.

    The heading RMSE is the ``rmse_abs`` of :func:`yawtune.scoring.score_run_heading`
    against the trial's north-aligned truth — the number ``replay`` shows for the same
    trial and set, and the one ``optimise`` minimises on BROAD trials (design §7, one
    heading error per reference kind).

    ``prepared``: the trial already loaded (:func:`load_trial`) as a
    :class:`~yawtune.replay.PreparedLog` with ``calibration`` (the report loads each trial once
    for all its rows and its held-out blend)."""
    from .replay import PreparedLog

    path = Path(path)
    if prepared is None:
        prepared = PreparedLog(load_trial(path), calibration)
    if prepared.sixd is None:
        raise YawtuneError(f"{path}: no accelerometer for the 6D attitude; the benchmark scores full orientations")
    return score_log(prepared, rows, path.stem, trial_group(path.stem, prepared.log.meta.get("info", "")), params,
                     workspace, warnings)


def score_log(prepared, rows: list[str], trial: str, group: str, params: FilterParams | None = None,
              workspace=None, warnings: list[str] | None = None) -> list[TrialScore]:
    """Every row's RMSEs on one prepared log with an orientation truth (a
    :class:`~yawtune.replay.PreparedLog`): :func:`score_trial` for a BROAD trial and
    :func:`benchmark_logs` for any log, so both compute one number for one log and set.
    The heading RMSE is the ``rmse_abs`` of :func:`yawtune.scoring.score_run_heading`
    (the number ``replay`` shows); the rows are scored on the samples the heading is, the
    same for every row (docs/scoring.md). With a truth frame not aligned with north, each
    row's heading offset is removed from its heading and total error (the inclination has
    none)."""
    from .geometry import quat_about_z
    from .scoring import score_run_heading

    log = prepared.log
    reference = prepared.reference("truth")
    q_true = reference.orientation
    if q_true is None:
        why = ("its Euler truth is scored as the Euler yaw difference on the thesis path (the log has roll/pitch "
               "columns, docs/logs.md §5); give the truth as truth_qw … truth_qz"
               if log.has("truth_yaw", "truth_pitch", "truth_roll") else
               "no orientation truth (truth_qw … truth_qz, or truth_yaw, truth_pitch and truth_roll)")
        raise YawtuneError(f"{log.source}: {why}; the benchmark scores full orientations")
    mask = reference.mask
    reason = unscored_reason(log, q_true)
    if reason is not None and warnings is not None:
        warnings.append(f"{log.source}: {reason}, so nothing is scored; the trial is left out of its group's means")
    out = []
    for row in rows:
        outputs = run_row(row, prepared, params, workspace)
        scores = score_run_heading(prepared.t, outputs, reference)
        heading = scores["rmse_abs"]
        not_ready = scores.get("not_ready") if FILTERS[row.split("[", 1)[0]].uses_params else None
        offset = scores.get("heading_offset")
        q_est = orientation_of_run(outputs, prepared)
        if offset is not None:  # the truth frame turned onto north: q_z(−offset) ⊗ q_est ⊗ q_true⁻¹
            q_est = quat_mul(quat_about_z(np.full(len(q_est), -offset)), q_est)
        _, i, t = orientation_errors(q_est, q_true)
        out.append(TrialScore(trial, group, row, math.nan if heading is None else heading, rmse(i, mask),
                              rmse(t, mask), not_ready, offset))
    return out


def not_ready_warnings(trials: list[TrialScore]) -> list[str]:
    """One line per row not ready for more than half of the scored span of some trials
    (:data:`~yawtune.scoring.NOT_READY_WARN`): its heading there is the gyro's alone."""
    from .scoring import NOT_READY_WARN

    out = []
    for row in dict.fromkeys(t.filter for t in trials):
        mine = [t for t in trials if t.filter == row]
        late = [t for t in mine if t.not_ready is not None and t.not_ready > NOT_READY_WARN]
        if late:
            worst = max(late, key=lambda t: t.not_ready)
            out.append(f"{row} not ready for over half of {len(late)} of {len(mine)} trials (up to "
                       f"{100 * worst.not_ready:.1f} %, {worst.trial}; scored as gyro only there)")
    return out


def benchmark_broad(directory: str | Path, filters: list[str] | None = None, params: FilterParams | None = None,
                    progress: Callable[[int, int, str], None] | None = None, calibration=None,
                    prepared: dict | None = None) -> BenchmarkResult:
    """Score every trial of a BROAD directory.

    filters   row names (see :func:`select_rows`); default all rows
    params    an extra thesis parameter set (row ``thesis[<name>]``)
    calibration  a Calibration for every trial and row (hard + soft iron, e.g. an ellipsoid fit)
    progress  called as progress(done, total, trial) after each trial
    prepared  {trial path: PreparedLog} of trials already loaded (with ``calibration``)
    """
    from .filters.thesis import Workspace

    trials = broad_trials(directory)
    rows = select_rows(filters, params)
    result = BenchmarkResult()
    workspace = Workspace()  # each row's outputs are scored before the next row runs
    for k, path in enumerate(trials):
        result.trials.extend(score_trial(path, rows, params, calibration, workspace, result.warnings,
                                         None if prepared is None else prepared.get(path)))
        if progress is not None:
            progress(k + 1, len(trials), path.stem)
    return _grouped(result, rows)


def _grouped(result: BenchmarkResult, rows: list[str]) -> BenchmarkResult:
    """``result`` with its not-ready warnings and its groups' means over the scored trials."""
    result.warnings.extend(not_ready_warnings(result.trials))
    groups = list(dict.fromkeys(t.group for t in result.trials))
    for g in groups:
        for row in rows:
            ts = [t for t in result.trials if t.group == g and t.filter == row]
            ts = [t for t in ts if math.isfinite(t.heading_rmse)] or ts  # unscored trials (warned) left out
            result.groups.append(GroupScore(g, row, _mean([t.heading_rmse for t in ts]),
                                            _mean([t.inclination_rmse for t in ts]),
                                            _mean([t.total_rmse for t in ts]), len(ts)))
    return result


GROUP_LOGS = "logs"
#: what ``benchmark logs`` takes from a directory: CSV exports, BROAD trials, PX4 ULog files
LOG_SUFFIXES = (".csv", ".hdf5", ".h5", ".ulg")
#: files read with their own names and units (a mapping is for CSV exports only)
SELF_DESCRIBING = (".hdf5", ".h5", ".ulg")


def log_files(paths) -> list[Path]:
    """The files of ``paths`` (files, or directories: their ``*.csv``, ``*.hdf5``, ``*.h5``
    and ``*.ulg`` files, sorted by name), each once, in the order given."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(q for q in p.iterdir() if q.suffix.lower() in LOG_SUFFIXES and q.is_file())
            if not found:
                raise YawtuneError(f"{p}: no logs ({', '.join('*' + s for s in LOG_SUFFIXES)}) in this directory")
            out.extend(found)
        elif p.exists():
            out.append(p)
        else:
            raise YawtuneError(f"{p}: no such file or directory")
    return list(dict.fromkeys(out))


def benchmark_logs(paths, filters: list[str] | None = None, params: FilterParams | None = None,
                   mapping=None, progress: Callable[[int, int, str], None] | None = None,
                   calibration=None) -> BenchmarkResult:
    """The benchmark's rows and metric on any logs with an orientation truth (``truth_qw`` …
    or a complete Euler truth): CSV exports (through ``mapping``), BROAD trials, ULog files.
    Each log is scored by :func:`score_log` over its whole truth span (a BROAD trial: its
    movement phase, so its numbers are ``benchmark broad``'s), with the truth frame's heading
    offset removed per run unless the log declares it north-aligned (docs/logs.md §5).
    ``trial`` is the file's name; BROAD trials keep their groups, other logs are group
    ``logs``. Arguments as :func:`benchmark_broad`."""
    from .filters.thesis import Workspace
    from .io import load_log
    from .replay import PreparedLog

    files = log_files(paths)
    rows = select_rows(filters, params)
    result = BenchmarkResult()
    workspace = Workspace()
    for k, path in enumerate(files):
        log = load_log(path, mapping=None if path.suffix.lower() in SELF_DESCRIBING else mapping)
        prepared = PreparedLog(log, calibration)
        if prepared.acc is None:
            raise YawtuneError(f"{path}: no accelerometer (acc_x, acc_y, acc_z); the benchmark's peers need one")
        group = (trial_group(path.stem, log.meta.get("info", "")) if log.meta.get("format") == "BROAD"
                 else GROUP_LOGS)
        result.trials.extend(score_log(prepared, rows, path.name, group, params, workspace, result.warnings))
        if progress is not None:
            progress(k + 1, len(files), path.name)
    return _grouped(result, rows)
