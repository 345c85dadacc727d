"""Scores of a heading against a reference (design §7).

For a filter heading Ψ(t) and a reference R(t) the error is e(t) = Ψ − R − c, unwrapped
so that no score jumps by 360° when a heading crosses ±180°:

drift       e at the last scored sample, c = the error at the first scored sample
drift_rate  slope of a straight-line fit of e over time, deg/min
rmse        RMS of e over the scored samples (c as for drift)
max_abs     max |e| over the scored samples
rmse_abs    RMS with c = 0 (north-aligned references such as BROAD or emulator truth)
not_ready   the fraction of the scored span in which the filter was not ready

**Decision (every set on the same samples).** The scored span does not depend on the
filter or its parameters: it starts at the reference's first sample (the first truth
sample, the first clean window; for checkpoints the sample they are relative to) and ends
with the log. A filter's output before it is ready (the gyro-integrated heading, as the
firmware outputs it, §4.2.1) is scored as it is, so two sets are always compared on the
same samples and no set can improve its score by never becoming ready (docs/scoring.md).

**Decision (one heading error per reference kind, design §7).** Every score of a run is
derived from one error, e = Ψ − R, where :func:`run_heading` picks the run's heading Ψ in
the frame of the reference's values R:

* the thesis path (onboard roll/pitch: emulated logs, I8QuatPlay exports): Ψ is the run's
  Euler yaw and R the Euler truth ``truth_yaw`` (or the magnetic heading), as the thesis
  plots it;
* the 6D path (no roll/pitch: BROAD, bare IMU recordings; design §6.1): Ψ is the yaw kernel's
  gimbal-free heading (``heading_6d``), and R is expressed in that frame. With a
  full-orientation truth (BROAD's optical quaternion, or a complete Euler truth) R is the
  benchmark's earth-frame heading reference (:meth:`~yawtune.attitude.SixD.heading_reference`),
  so wrap(Ψ − R) *is* the heading error of q_est ⊗ q_true⁻¹ and ``rmse_abs`` is the
  benchmark's heading RMSE; the absolute error of such a reference (``wrap_abs``) is
  wrapped per sample as the benchmark's is. A filter that gives its own orientation (the
  peers, dcm) is scored through that same error of its quaternion.
* an orientation truth on the thesis path (a CSV with roll/pitch and ``truth_qw`` …):
  R = −heading(q_tilt ⊗ q_true⁻¹) with q_tilt the log's roll and pitch, so wrap(Ψ − R) is
  the same earth-frame error of the run's orientation (Ψ, pitch, roll); an Euler truth
  there keeps the Euler yaw difference, as the thesis plots it.

**Decision (a truth frame not aligned with north).** Unless the log declares its truth
frame north-aligned (``log.meta["truth_frame"] == "north"``: BROAD, the emulator, a
mapping's ``truth_frame = "north"``), the constant heading offset between the truth's
frame and the filter's is estimated per run as the circular mean of Ψ − R over the scored
samples and removed before ``rmse_abs`` (``heading_offset`` in the scores); the relative
scores (drift, rmse, max_abs: ``c`` at the first scored sample) do not change
(docs/logs.md §5).

The compiled objective of the optimiser (:func:`yawtune.scoring._pass.score_pass`) runs
exactly these expressions on the same Ψ and R.

References: ``truth`` (ground truth columns), ``mag`` (the mean-filtered, tilt-compensated
magnetic heading — only meaningful where the field is clean, so it is labelled as
unvalidated unless restricted by ``--clean`` windows) and checkpoints (``T:H``: the true
heading at T s differed by H deg from the true heading at the first scored sample).
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass, field

import numpy as np

from ..errors import YawtuneError
from ..records import finite_or_none
from ..tilt import wrap

REFERENCE_MEAN_SIZE = 100  # samples; the mean filter of the magnetic reference (§5.2.1)
MAX_CHECKPOINT_HEADING = 3600.0  # deg: a checkpoint's heading change, ten turns at most
SCORE_NAMES = ("drift", "drift_rate", "rmse", "max_abs", "rmse_abs")
#: a set not ready for more than this fraction of a log's scored span is warned about
NOT_READY_WARN = 0.5


@dataclass
class Reference:
    """What a heading is scored against.

    kind        'truth', 'mag' or 'checkpoint'
    label       how tables and JSON name it
    values      (n,) deg reference heading, or None for checkpoints
    mask        (n,) bool, samples that may be scored (clean windows)
    checkpoints list of (t s, heading change deg) for kind 'checkpoint'
    validated   False for a magnetic reference over a whole log nobody vouched for
    frame       'euler': ``values`` are compared with a run's Euler yaw (the thesis path);
                '6d': with the yaw kernel's gimbal-free heading (the 6D path, design §6.1)
    north_aligned  the truth's frame is declared aligned with north; else (kind 'truth')
                the heading offset is estimated per run and removed from ``rmse_abs``
    orientation (n, 4) the orientation truth body → reference frame behind the values
                (their absolute error wraps per sample, as the benchmark's heading
                error; runs that give their own orientation are scored through it); else None
    euler_offset (n,) deg on the 6D path: a run's Euler yaw minus the kernel frame's
                heading (:meth:`~yawtune.attitude.SixD.euler_offset`); else None
    """

    kind: str
    label: str
    values: np.ndarray | None
    mask: np.ndarray
    checkpoints: list[tuple[float, float]] = field(default_factory=list)
    validated: bool = True
    frame: str = "euler"
    north_aligned: bool = True
    orientation: np.ndarray | None = None
    euler_offset: np.ndarray | None = None

    @property
    def wrap_abs(self) -> bool:
        """The absolute error is wrapped per sample: an orientation truth (the benchmark's error)."""
        return self.orientation is not None

    @property
    def find_offset(self) -> bool:
        """The truth frame's heading offset is estimated per run (a truth not declared north-aligned)."""
        return self.kind == "truth" and not self.north_aligned

    @property
    def frame_note(self) -> str | None:
        """How the tables name the truth's frame (None: not a truth)."""
        if self.kind != "truth":
            return None
        return "north-aligned" if self.north_aligned else "offset estimated per run"

    def to_json(self) -> dict:
        d = {"kind": self.kind, "label": self.label, "validated": self.validated,
             "scored_samples": int(self.mask.sum())}
        if self.frame != "euler" or self.orientation is not None:
            d.update(frame=self.frame, orientation_truth=self.orientation is not None)
        if self.kind == "truth":
            d["truth_frame"] = self.frame_note
        if self.checkpoints:
            d["checkpoints"] = [{"t": t, "heading": h} for t, h in self.checkpoints]
        return d


def parse_windows(text: str | None) -> list[tuple[float, float]]:
    """``"0:120,200:300"`` → [(0, 120), (200, 300)] seconds."""
    if not text:
        return []
    out = []
    for part in text.split(","):
        m = re.fullmatch(r"\s*([0-9.eE+-]+)\s*:\s*([0-9.eE+-]+)\s*", part)
        try:  # (the pattern also lets through "1..2" and "+-", which are no numbers)
            a, b = float(m.group(1)), float(m.group(2))
        except (AttributeError, ValueError):
            raise YawtuneError("write windows as START:END seconds, e.g. 0:120,200:300", param="clean",
                               value=repr(text)) from None
        if not (math.isfinite(a) and math.isfinite(b) and b > a):
            raise YawtuneError(f"{{clean}} window {part.strip()!r}: END must be after START", param="clean")
        out.append((a, b))
    return out


def parse_checkpoints(items: list[str] | None) -> list[tuple[float, float]]:
    """``["245:0"]`` → [(245.0, 0.0)]: at 245 s the heading was back at its start (+0°)."""
    out = []
    for item in items or []:
        for part in item.split(","):
            m = re.fullmatch(r"\s*([0-9.eE+-]+)\s*:\s*([0-9.eE+-]+)\s*", part)
            try:  # (the pattern also lets through "1e5e5" and "+-", which are no numbers)
                out.append((float(m.group(1)), float(m.group(2)), part.strip()))
            except (AttributeError, ValueError):
                raise YawtuneError("write it as TIME:HEADING, e.g. 245:0", param="checkpoints",
                                   value=repr(part)) from None
    return check_checkpoints(out)


def check_checkpoints(marks) -> list[tuple[float, float]]:
    """Checkpoints ``[(t s, heading change deg)]`` (or ``(t, heading, as written)``) checked and
    sorted by time: finite times, headings within ±:data:`MAX_CHECKPOINT_HEADING`, and one
    heading per time (two at one time made a degenerate drift-rate fit)."""
    out = []
    for mark in marks:
        tc, heading = float(mark[0]), float(mark[1])
        shown = repr(mark[2]) if len(mark) > 2 else repr(f"{mark[0]:g}:{mark[1]:g}")
        if not math.isfinite(tc):
            raise YawtuneError("the time must be a finite number of seconds", param="checkpoints", value=shown)
        # the scores wrap the error to ±180°, so a huge heading would silently score as
        # whatever its float rounding leaves (30:1e20 scored a drift of 0.0)
        if not (math.isfinite(heading) and abs(heading) <= MAX_CHECKPOINT_HEADING):
            raise YawtuneError(f"the heading change must be a number of degrees within "
                               f"±{MAX_CHECKPOINT_HEADING:g} (ten turns)", param="checkpoints", value=shown)
        out.append((tc, heading))
    out.sort()
    for (t0, h0), (t1, h1) in itertools.pairwise(out):
        if t0 == t1:
            raise YawtuneError(f"two {{checkpoints}} at {t0:g} s ({h0:g}° and {h1:g}°): give one heading per "
                               "time", param="checkpoints")
    return out


def moving_mean(x: np.ndarray, n: int) -> np.ndarray:
    """Causal moving average over the last ``n`` samples (fewer at the start)."""
    c = np.cumsum(np.asarray(x, dtype=np.float64))
    out = c.copy()
    out[n:] = c[n:] - c[:-n]
    counts = np.minimum(np.arange(1, len(x) + 1), n)
    return out / counts


def make_reference(t: np.ndarray, *, kind: str, truth_yaw: np.ndarray | None = None,
                   mag_heading: np.ndarray | None = None, clean: list[tuple[float, float]] | None = None,
                   checkpoints: list[tuple[float, float]] | None = None, source: str = "log",
                   frame: str = "euler", orientation: np.ndarray | None = None,
                   euler_offset: np.ndarray | None = None, north_aligned: bool = True) -> Reference:
    """Build a reference. ``kind``: 'auto' (truth if present, else checkpoints if given,
    else mag), 'truth', 'mag' or 'checkpoint'. ``mag_heading`` (n,) is the raw,
    unwrapped, tilt-compensated magnetic heading; it is mean-filtered here.

    On the 6D path (``frame`` '6d') ``truth_yaw`` and ``mag_heading`` are already in the
    kernel's frame, ``euler_offset`` (n,) deg is :meth:`~yawtune.attitude.SixD.euler_offset`,
    and ``orientation`` (n, 4), when given, is the full-orientation truth that
    ``truth_yaw`` was derived from (its absolute error then wraps per sample).
    ``north_aligned`` False: the truth's frame has an unknown heading, estimated per run."""
    n = len(t)
    mask = np.ones(n, dtype=bool)
    if clean:
        mask[:] = False
        for a, b in clean:
            mask |= (t >= a) & (t <= b)
        if not mask.any():
            raise YawtuneError(f"{source}: no sample lies in the {{clean}} windows (log spans {t[0]:g}–{t[-1]:g} s)",
                               param="clean")
    asked = kind
    if kind == "auto":
        kind = "truth" if truth_yaw is not None else ("checkpoint" if checkpoints else "mag")
    if checkpoints and kind in ("truth", "mag"):
        # a checkpoint the reference does not use would be dropped without a word
        why = ("the log has ground truth, so {reference} auto scores against it" if asked == "auto"
               else f"{{reference}} {kind} scores against the {'ground truth' if kind == 'truth' else 'magnetometer'}")
        raise YawtuneError(f"{source}: {why} and would ignore the {{checkpoints}} TIME:HEADING; pass {{reference}} "
                           "checkpoint to score at the checkpoints, or leave them out", param="reference",
                           also=("checkpoints",))
    if kind == "truth":
        if truth_yaw is None:
            raise YawtuneError(f"{source}: {{reference}} truth needs a truth_yaw column, and the log has none",
                               param="reference")
        label = "truth (earth-frame heading)" if orientation is not None else "truth"
        return Reference("truth", f"{label} (clean windows)" if clean else label,
                         np.asarray(truth_yaw, dtype=np.float64), mask, frame=frame, north_aligned=north_aligned,
                         orientation=orientation, euler_offset=euler_offset)
    if kind == "checkpoint":
        if not checkpoints:
            raise YawtuneError("{reference} checkpoint needs at least one {checkpoints} TIME:HEADING",
                               param="reference",
                               also=("checkpoints",))
        for tc, _ in checkpoints:
            if not (t[0] <= tc <= t[-1]):
                raise YawtuneError(f"{{checkpoints}} at {tc:g} s lies outside the log ({t[0]:g}–{t[-1]:g} s)",
                                   param="checkpoints")
        step = float(np.median(np.diff(t))) if n > 1 else 0.0
        for (t0, h0), (t1, h1) in itertools.pairwise(checkpoints):
            # closer than a sample step, the heading is interpolated between the same two
            # samples: a drift rate over 1e-7 s made -5.4e10 deg/min of two headings
            if t1 - t0 < step:
                raise YawtuneError(f"{source}: {{checkpoints}} {t0:.10g}:{h0:g} and {t1:.10g}:{h1:g} are closer "
                                   f"than one sample step ({step:g} s): give one heading per sample, at least a step "
                                   "apart", param="checkpoints")
        return Reference("checkpoint", "checkpoints", None, mask, list(checkpoints), frame=frame,
                         euler_offset=euler_offset)
    if kind == "mag":
        values = moving_mean(mag_heading, REFERENCE_MEAN_SIZE)
        label = "mag (clean windows)" if clean else "mag (whole log, not validated: rewards copying the magnetometer)"
        return Reference("mag", label, values, mask, validated=bool(clean), frame=frame, euler_offset=euler_offset)
    raise YawtuneError("choose auto, truth, mag or checkpoint", param="reference", value=repr(kind))


def line_slope(x: np.ndarray, y: np.ndarray) -> float | None:
    """The least-squares slope of y (n,) over x (n,), in closed form, Σ(x − x̄)(y − ȳ) / Σ(x − x̄)².
    Not ``np.polyfit``: its LAPACK solve gave other last digits on other processors (the
    golden files could not hold), and at one distinct x it fits nothing (None here)."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    dx = x - np.mean(x)
    sxx = float(np.sum(dx * dx))
    if not sxx > 0.0:
        return None
    return float(np.sum(dx * (y - np.mean(y))) / sxx)


QUAT_OUTPUTS = ("quat_w", "quat_x", "quat_y", "quat_z")


def run_heading(outputs: dict, ref: Reference) -> np.ndarray:
    """The heading Ψ (n,) deg of a run's ``outputs`` that ``ref.values`` are compared with
    (see the module's Decision): the Euler yaw on the thesis path; on the 6D path the yaw
    kernel's own heading (``heading_6d``), else, for a filter with its own orientation
    against a north-aligned truth, R + the earth-frame heading error of that orientation,
    else its Euler yaw turned into the kernel's frame."""
    if ref.frame != "euler" and "heading_6d" in outputs:
        return np.asarray(outputs["heading_6d"], dtype=np.float64)
    if ref.orientation is not None and all(k in outputs for k in QUAT_OUTPUTS):
        from ..geometry import heading_of_rotation, quat_conj, quat_mul, quat_normalise

        q_est = quat_normalise(np.stack([outputs[k] for k in QUAT_OUTPUTS], axis=1))
        finite = np.all(np.isfinite(ref.orientation), axis=1)
        q_true = quat_normalise(np.where(finite[:, None], ref.orientation, 1.0))
        return ref.values + heading_of_rotation(quat_mul(q_est, quat_conj(q_true)))
    if ref.frame == "euler":
        return np.asarray(outputs["yaw"], dtype=np.float64)
    return np.asarray(outputs["yaw"], dtype=np.float64) - ref.euler_offset


def score_run_heading(t: np.ndarray, outputs: dict, ref: Reference, work: np.ndarray | None = None) -> dict:
    """:func:`score_heading` of a run's heading (:func:`run_heading`) and its ``ready``."""
    return score_heading(t, run_heading(outputs, ref), outputs.get("ready"), ref, work)


def span_start(ref: Reference) -> int:
    """The first sample of ``ref``'s scored span (its first ``mask`` sample; the mask's
    length when it has none): the same for every filter and set (the module's Decision)."""
    mask = np.asarray(ref.mask, bool)
    first = int(np.argmax(mask)) if mask.size else 0  # (a bool argmax stops at the first True)
    return first if mask.size and mask[first] else mask.size


def not_ready_warning(label: str, not_ready: float | None, source: str) -> str | None:
    """The one-line warning for a run not ready for more than :data:`NOT_READY_WARN` of the
    scored span of log ``source`` (None otherwise): its scores are mostly the gyro's."""
    if not_ready is None or not not_ready > NOT_READY_WARN:
        return None
    return f"{source}: {label} not ready for {100 * not_ready:.1f} % of the log (scored as gyro only there)"


def score_heading(t: np.ndarray, yaw: np.ndarray, ready: np.ndarray | None, ref: Reference,
                  work: np.ndarray | None = None) -> dict:
    """Scores of heading ``yaw`` (n,) deg against ``ref`` over the reference's scored span,
    ready or not (the module's Decision); ``not_ready`` (with ``ready``) is the fraction of
    the span not ready. Undefined scores are None. ``yaw`` is in the frame of
    the reference (:func:`run_heading`). ``work`` (2, ≥ n) float64: the pass's scratch,
    for a caller that scores many runs (else a fresh one)."""
    t = np.asarray(t, dtype=np.float64)
    yaw = np.asarray(yaw, dtype=np.float64)
    ready = None if ready is None else np.asarray(ready, bool)
    first = span_start(ref)
    out: dict = {name: None for name in SCORE_NAMES}
    if ready is not None:
        n_not_ready, n_span = not_ready_counts(ready, first)
        out["not_ready"] = n_not_ready / n_span if n_span else None
    if first >= len(t):  # nothing is scored
        out["scored_samples"] = 0
        return out
    if ref.kind == "checkpoint":
        i0 = first  # the first scored sample: what the checkpoints' headings are relative to
        tk = np.array([c[0] for c in ref.checkpoints])
        hk = np.array([c[1] for c in ref.checkpoints])
        yk = np.interp(tk, t, yaw)
        e = wrap(yk - yaw[i0] - hk)
        out.update(drift=float(e[-1]), rmse=float(np.sqrt(np.mean(e * e))), max_abs=float(np.max(np.abs(e))))
        if len(e) >= 2:
            slope = line_slope(tk, e)
            out["drift_rate"] = None if slope is None else slope * 60.0
        out["scored_samples"] = len(e)
        return out
    from .._aot import compiled
    from ._pass import score_pass

    values = np.asarray(ref.values, dtype=np.float64)
    ready_all = np.ones(len(t), dtype=np.bool_) if ready is None else np.asarray(ready, dtype=np.bool_)
    # contiguous float64 (the values unchanged): the one layout the ahead-of-time build takes
    yaw, t = np.ascontiguousarray(yaw, dtype=np.float64), np.ascontiguousarray(t, dtype=np.float64)
    n, drift, s2, mx, _, _, _, _, s2_abs, slope, offset = compiled(score_pass)(
        yaw, ready_all, values, np.asarray(ref.mask, dtype=np.bool_), np.zeros(1), False, ref.wrap_abs,
        ref.find_offset, np.empty((2, len(t))) if work is None else work, t, True)
    out["drift"] = float(drift)
    out["drift_rate"] = finite_or_none(float(slope) * 60.0)
    out["rmse"] = math.sqrt(s2 / n)
    out["max_abs"] = float(mx)
    out["rmse_abs"] = math.sqrt(s2_abs / n)
    out["scored_samples"] = int(n)
    if ref.find_offset:
        out["heading_offset"] = float(offset)
    return out


def truth_north_aligned(meta: dict) -> bool:
    """Whether a log's ``meta`` declares its truth frame aligned with north: ``truth_frame``
    "north" (BROAD, a mapping's option), or an emulated log's sidecar, whose truth is the
    heading from magnetic north (its ``truth`` entry says so) and which predates the key."""
    frame = meta.get("truth_frame", "north" if "emulator" in meta else None)
    return frame == "north"


def disturbance_events(disturbed: np.ndarray) -> list[tuple[int, int]]:
    """[(first, last)] sample ranges where ``disturbed`` (n,) is set."""
    d = np.asarray(disturbed) > 0.5
    if not d.any():
        return []
    edges = np.diff(np.r_[0, d.astype(np.int8), 0])
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def not_ready_counts(ready: np.ndarray, start: int = 0) -> tuple[int, int]:
    """(samples not ready, samples) of ``ready`` (n,) bool from the scored span's first
    sample ``start`` (:func:`span_start`) to the end: the filter's "not ready" share is
    their ratio (the compiled score pass counts the same two numbers in its loop)."""
    ready = np.asarray(ready, bool)[start:]
    return len(ready) - int(np.count_nonzero(ready)), len(ready)


def detection_scores(t: np.ndarray, failed: np.ndarray, ready: np.ndarray, disturbed: np.ndarray,
                     period: int, lag_samples: int, step: float | None = None, start: int = 0) -> dict:
    """Precision and recall of the filter's failed tests against disturbance intervals.

    A failed test (a period whose test ran and failed, ``failed`` > 0 at its last
    sample) counts as a true detection when it falls inside a disturbance interval or
    within ``lag_samples`` after it (the mean filter holds a disturbance that long).
    Recall is per interval: detected when at least one failed test falls there.
    ``not_ready`` is the fraction of the scored span, from its first sample ``start``
    (:func:`span_start`), in which the filter was not ready (gyro only); tests before
    ``start`` are not counted. ``step`` s: the median sample step of ``t``, for a
    caller that scores many runs of one log (else computed here)."""
    n = len(t)
    ends = np.arange(period - 1, n, period)
    tests = ends[np.asarray(failed)[ends] > 0]
    tests = tests[tests >= start]
    events = disturbance_events(disturbed)
    window = np.zeros(n, dtype=bool)
    for a, b in events:
        window[a:min(n, b + lag_samples + 1)] = True
    hits = window[tests]
    detected = sum(bool(np.any((tests >= a) & (tests <= b + lag_samples))) for a, b in events)
    n_not_ready, n_started = not_ready_counts(ready, start)
    dt = (np.median(np.diff(t)) if step is None else step) if n > 1 else 0.0
    return {
        "detections": int(len(tests)),
        "precision": float(hits.mean()) if len(tests) else None,
        "recall": float(detected / len(events)) if events else None,
        "events": len(events),
        "not_ready": n_not_ready / max(1, n_started),
        "time_not_ready": float(n_not_ready * dt),
    }
