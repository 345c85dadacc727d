"""Konzept II of the thesis (§3.3, §4.2): the magnetic yaw-drift compensation filter.

The filter is split in two compiled stages so that the parts which do not depend on
the thresholds are computed once per log (the optimiser replays thousands of
threshold sets over the same logs):

1. :func:`sensor_steps` — per sample, the calibrated field magnitude change
   ``|B_i − B_{i−1}|`` (G), the unwrapped raw magnetic heading ``Ψ_mag_raw`` (deg)
   and the gyro yaw increment ``ψ̇_i·(t_i − t_{i−1})`` (deg). This is the
   data-dependent part of ``calculate_mag_angle``.
2. :func:`filter_steps` — the mean filter, the filter status and ``correct_yaw``
   every ``period`` samples, exactly as design §3 orders them.

Both stages take and return a small state, so a log can be processed in chunks
(the emulator's firmware does that inside its control loop) with results identical
to one pass. :class:`ThesisFilter` wraps both stages with their state.

Where the thesis leaves the filter open, these readings are taken (switchable where
a user may want the other one):

* **Decision** ΣΔB sums the *absolute* change |B_i − B_{i−1}|, so a disturbance that
  comes and goes within one filter period is not cancelled out.
* **Decision** the filter period T_f (its own sample time in ``yaw_filter.h``, not given
  in the thesis) defaults to 100 ms = 10 samples: ``FilterParams.period``.
* **Decision** the heading starts at 0 (the thesis plots relative heading);
  ``heading="absolute"`` starts from the first magnetic heading (offset 0).
* **Decision** between two periods the output heading is propagated with the gyro
  (Ψ + ΣΔΨ_gyro so far); ``hold=True`` gives the held value of the last period.
* **Decision** a failed test makes the status not ready until ``mean_size`` new samples
  have entered the mean filter; a not-ready period does not restart that wait.
* **Erratum** the tilt compensation is the corrected formula by default
  (``tilt="corrected"``); ``tilt="thesis"`` is Glg. 16/17 as printed (see yawtune.tilt).

Variants share the kernel (same status logic, same test):
``thesis`` (Konzept II), ``reject`` (a failed test only ignores the magnetometer; the
offset is never changed), ``concept1`` (Konzept I: trust the magnetic change unless it
exceeds the gyro change; on an error use the gyro and re-set the offset).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..._aot import compiled
from ...calibration import Calibration
from ...errors import YawtuneError
from ...tilt import TILT_CODES
from ..params import FilterParams
from ._core import _filter_core, _filter_kernel, _filter_kernel_variants, _filter_kernel_yaw, any_variant_on
from ._layout import (FAILED_DIFF, FAILED_GYRO, FAILED_NONE, FAILED_NORM, FAILED_REF, FilterOutputs, N_OPTS, OPT_BIAS,
                      OPT_BIAS_GAIN, OPT_BIAS_MAX, OPT_BLEND_TC, OPT_DT_TAU, OPT_GATE, OPT_GUARD, OPT_GUARD_RATE,
                      OPT_LAG, OPT_MEAN_RESET, OPT_REF, OPT_REF_GAIN, OPT_REF_TIMEOUT, OPT_SUM_SIGNED, OPT_TAU_MAG,
                      OPT_TH_REF_DIP, OPT_TH_REF_NORM, OPT_TRUST_MAG, OUTPUT_NAMES, VARIANTS, VARIANT_CONCEPT1,
                      VARIANT_REJECT, VARIANT_THESIS, _ALPHA, _BIAS, _COUNT, _COUNTDOWN, _ENTERED, _FAILED,
                      _FIRST_DONE, _GUARD_TRIPS, _OFFSET, _PASSED, _POS, _PSI, _PSI_MAG_PREV, _REF_DIP, _REF_NORM,
                      _S1_B, _S1_PSI_RAW, _S1_PSI_UNWRAPPED, _S1_SIZE, _S1_STARTED, _S1_T, _S2_SIZE, _STARTED, _SUM,
                      _SUM_DB, _SUM_DPSI, _TRUST, _YAW_GYRO)
from ._sensor import _SENSOR_BLOCK, _field_kernel, _sample_kernel, _sample_rows, _sensor_kernel, _sequence_kernel

__all__ = [  # the names other modules import from here; the kernels' private ones too
    "FAILED_DIFF", "FAILED_GYRO", "FAILED_NONE", "FAILED_NORM", "FAILED_REF", "N_OPTS", "OUTPUT_NAMES",
    "VARIANT_CONCEPT1", "VARIANT_REJECT", "VARIANT_THESIS", "VARIANTS", "FilterOutputs", "FilterState", "SensorSteps",
    "ThesisFilter", "Workspace", "any_variant_on", "field_arrays", "filter_steps", "new_filter_state",
    "new_sensor_state", "sensor_steps", "variant_options", "OPT_BIAS", "OPT_BIAS_GAIN", "OPT_BIAS_MAX", "OPT_GUARD",
    "OPT_GUARD_RATE", "OPT_LAG", "OPT_MEAN_RESET", "OPT_REF", "OPT_REF_GAIN", "OPT_REF_TIMEOUT", "OPT_SUM_SIGNED",
    "OPT_TH_REF_DIP", "OPT_TH_REF_NORM", "OPT_TRUST_MAG", "OPT_BLEND_TC", "OPT_DT_TAU", "OPT_GATE", "OPT_TAU_MAG",
    "log_sample_time", "_S1_SIZE", "_S2_SIZE", "_SENSOR_BLOCK", "_field_kernel", "_filter_core", "_filter_kernel",
    "_filter_kernel_variants", "_filter_kernel_yaw", "_rows", "_sample_kernel", "_sample_rows", "_sensor_kernel",
    "_sequence_kernel"
]


@dataclass
class SensorSteps:
    """Per-sample inputs of the filter stage, all (n,) float64.

    d_norm      G    |B_i − B_{i−1}| of the calibrated field (0 for the first sample)
    mag_heading deg  raw tilt-compensated magnetic heading, unwrapped
    d_yaw_gyro  deg  ψ̇_i·(t_i − t_{i−1}), the Euler yaw increment of the gyro
    norm        G    |B_i| of the calibrated field (the signed ΣΔB and the reference criterion)
    vertical    G    its down component in the level frame (the dip of the reference criterion)
    sample_time s    the log's sample time, the median step of its times (the time-constant
                     blend's dt), from the times on first use (:meth:`log_sample_time`); None where unknown

    ``norm`` and ``vertical`` are computed on first use by :meth:`fields` where the steps
    come from :func:`sensor_steps` (the plain filter never reads them); None in hand-made
    steps without them.
    """

    d_norm: np.ndarray
    mag_heading: np.ndarray
    d_yaw_gyro: np.ndarray
    norm: np.ndarray | None = None
    vertical: np.ndarray | None = None
    sample_time: float | None = None
    source: tuple | None = field(default=None, repr=False, compare=False)
    # the times (n,) s they were made from: sample_time from them on first use (a median per
    # call would cost the emulator's firmware, which makes steps every filter period, a third)
    times: np.ndarray | None = field(default=None, repr=False, compare=False)

    def log_sample_time(self) -> float | None:
        """:attr:`sample_time`, taken from :attr:`times` on first use."""
        if self.sample_time is None and self.times is not None:
            self.sample_time = log_sample_time(self.times)
        return self.sample_time

    def fields(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        """(norm, vertical), computed from the sensor inputs on first use."""
        if self.norm is None and self.source is not None:
            mag3, roll, pitch, calibration, tilt = self.source
            n = roll.shape[0]
            self.norm, self.vertical = np.empty(n), np.empty(n)
            compiled(_field_kernel)(mag3, roll, pitch, calibration.hard_iron, calibration.soft_iron, TILT_CODES[tilt],
                          self.norm, self.vertical)
            self.source = None
        return self.norm, self.vertical

    def __len__(self) -> int:
        return self.d_norm.shape[0]


def new_sensor_state() -> np.ndarray:
    return np.zeros(_S1_SIZE)


def new_filter_state(params: FilterParams) -> tuple[np.ndarray, np.ndarray]:
    """(state (:data:`_S2_SIZE`,), ring (2·mean_size,)): the mean filter's ring of the
    magnetic heading, then that of the gyro heading (lag alignment)."""
    return np.zeros(_S2_SIZE), np.zeros(2 * params.mean_size)


def variant_options(params: FilterParams, sample_time: float | None = None) -> np.ndarray:
    """(:data:`N_OPTS`,) float64: the variants' switches (0/1) and parameters of
    ``params`` in the kernel's slots (``OPT_*``). All zero switches = the plain filter.
    ``sample_time`` s (the log's, :func:`log_sample_time`) gives the blend's dt/τ; only
    ``blend=time_constant`` needs it."""
    o = np.zeros(N_OPTS)
    o[OPT_BIAS] = float(params.bias_estimation)
    o[OPT_BIAS_GAIN] = params.bias_gain
    o[OPT_BIAS_MAX] = params.bias_max
    o[OPT_LAG] = float(params.lag_align)
    o[OPT_GUARD] = float(params.guard)
    o[OPT_GUARD_RATE] = params.guard_rate
    o[OPT_REF] = float(params.ref_criterion)
    o[OPT_TH_REF_NORM] = params.th_ref_norm
    o[OPT_TH_REF_DIP] = params.th_ref_dip
    o[OPT_REF_GAIN] = params.ref_gain
    o[OPT_REF_TIMEOUT] = params.ref_timeout
    o[OPT_MEAN_RESET] = float(params.mean_reset)
    o[OPT_TRUST_MAG] = float(params.trust_weight == "mag")
    o[OPT_SUM_SIGNED] = float(params.sum_db == "signed")
    o[OPT_BLEND_TC] = float(params.blend == "time_constant")
    o[OPT_GATE] = float(params.gate)
    o[OPT_TAU_MAG] = params.tau_mag
    if params.blend == "time_constant":
        if sample_time is None or not (math.isfinite(sample_time) and sample_time > 0.0):
            raise YawtuneError("blend=time_constant needs the log's sample time (dt/tau_mag per sample); these "
                               "sensor steps have none: make them with sensor_steps (at least two samples) or "
                               "give sample_time", param="params")
        if sample_time > params.tau_mag:  # dt/tau > 1: each sample's pull overshoots the magnetic heading
            raise YawtuneError(f"tau_mag = {params.tau_mag:g} s is shorter than the log's sample time "
                               f"{sample_time:g} s: the pull would overshoot every sample and the heading diverge; "
                               f"give tau_mag ≥ {sample_time:g} s", param="params")
        o[OPT_DT_TAU] = sample_time / params.tau_mag
    return o


def log_sample_time(t) -> float | None:
    """The sample time s of a log with times ``t`` (n,) s: the median step (as
    :func:`yawtune.geometry.sample_time`, VQF's), None with fewer than two samples or no
    positive step. The time-constant blend takes dt/tau_mag per sample from it."""
    t = np.asarray(t, dtype=np.float64)
    if t.shape[0] < 2:
        return None
    dt = float(np.median(np.diff(t)))
    return dt if math.isfinite(dt) and dt > 0.0 else None


_EMPTY = np.zeros(0)


def field_arrays(steps: SensorSteps, params: FilterParams) -> tuple[np.ndarray, np.ndarray]:
    """``(norm, vertical)`` of ``steps`` for the kernel: empty arrays when no variant of
    ``params`` reads them, else the steps' own (an error when they have none)."""
    if not (params.ref_criterion or params.sum_db == "signed"):
        return _EMPTY, _EMPTY
    norm, vertical = steps.fields()
    if norm is None or vertical is None:
        raise YawtuneError("these sensor steps have no |B| or vertical field: ref_criterion and sum_db=signed "
                           "need steps from sensor_steps or the 6D path", param="params")
    return norm, vertical


def _f64(a, shape=None) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=np.float64)
    return a if shape is None else a.reshape(shape)


def _rows(a, n: int) -> np.ndarray:
    """(3, n) C-contiguous view of an (n, 3) array — free when it is Fortran-ordered."""
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64).reshape(n, 3).T)


class Workspace:
    """Output buffers reused from one log to the next, for a caller that replays many logs
    (or one log many times) and is done with one log's outputs before the next: the
    benchmark over BROAD's trials, the variant comparison. An output array in fresh pages
    costs its memory twice (the system zeroes each page, then the kernel writes it): a
    one-shot replay spends about a third of its time so (benchmarks/bench_replay.py).

    Given a workspace, :func:`sensor_steps` and :func:`filter_steps` write into buffers
    kept here (grown when a longer log comes) and return views of them: valid until the
    next call with this workspace, so copy what must outlive it. One thread at a time."""

    def __init__(self) -> None:
        self._buffers: dict[str, np.ndarray] = {}

    def take(self, key: str, n: int, dtype=np.float64) -> np.ndarray:
        """An (n,) array of ``dtype`` for the output ``key``: its buffer, or a new one."""
        buf = self._buffers.get(key)
        if buf is None or buf.shape[0] < n or buf.dtype != dtype:
            buf = self._buffers[key] = np.empty(n, dtype)
        return buf[:n]

    @property
    def nbytes(self) -> int:
        """Bytes held in its buffers."""
        return sum(b.nbytes for b in self._buffers.values())


def _fresh(key: str, n: int, dtype=np.float64) -> np.ndarray:
    return np.empty(n, dtype)


def sensor_steps(t, gyro, mag, roll, pitch, bias, calibration: Calibration, tilt: str,
                 state: np.ndarray | None = None, *, workspace: Workspace | None = None) -> SensorSteps:
    """Stage 1 over arrays: t (n,) s, gyro (n, 3) deg/s raw, mag (n, 3) G raw,
    roll/pitch (n,) deg, bias (3,) deg/s. ``state`` (from :func:`new_sensor_state`)
    is updated in place for chunked use; with a ``workspace`` the three (n,) steps are
    views of its buffers (see :class:`Workspace`)."""
    t = _f64(t)
    n = t.shape[0]
    state = new_sensor_state() if state is None else state
    take = _fresh if workspace is None else workspace.take
    out = SensorSteps(take("d_norm", n), take("mag_heading", n), take("d_yaw_gyro", n))
    mag3, roll, pitch = _rows(mag, n), _f64(roll), _f64(pitch)
    # compiled(): the kernel's ahead-of-time build when installed (yawtune._aot)
    compiled(_sensor_kernel)(t, _rows(gyro, n), mag3, roll, pitch, _f64(bias),
                   calibration.hard_iron, calibration.soft_iron, TILT_CODES[tilt], state,
                   out.d_norm, out.mag_heading, out.d_yaw_gyro)
    out.source = (mag3, roll, pitch, calibration, tilt)
    out.times = t
    return out


def filter_steps(steps: SensorSteps, params: FilterParams, variant: str = "thesis",
                 state: tuple[np.ndarray, np.ndarray] | None = None, *,
                 workspace: Workspace | None = None, sample_time: float | None = None,
                 options: np.ndarray | None = None) -> FilterOutputs:
    """Stage 2: mean filter, status and correct_yaw over ``steps``.

    Returns a dict of (n,) arrays: ``yaw`` deg (continuous, not wrapped), ``yaw_gyro``
    deg (gyro integration only), ``mag_angle`` deg (Ψ_mag, mean-filtered), ``offset``
    deg, ``alpha`` –, ``trust`` 0..1, ``ready`` bool (status when the sample arrived),
    ``passed`` bool and ``failed`` int8 (criterion 1/2/3, 4 = the reference criterion,
    0 = none) of the latest test; with ``params.guard`` also ``guard_trips`` int32, the
    worst-case guard's trips so far. ``state`` (from :func:`new_filter_state`) is
    updated in place for chunked use. With a ``workspace`` the outputs are views of its
    buffers (see :class:`Workspace`): the same values, without fresh pages.
    ``sample_time`` s: the log's, for ``blend=time_constant`` (default: the steps' own,
    ``steps.sample_time``; a chunked caller gives the whole log's). ``options``: the
    :func:`variant_options` of ``params`` at that sample time, for a chunked caller that
    works them out once (read only).
    """
    params.require_samples()  # a set in seconds is converted where it meets a log (FilterParams.for_times)
    n = len(steps)
    st, ring = new_filter_state(params) if state is None else state
    norm, vertical = field_arrays(steps, params)
    take = _fresh if workspace is None else workspace.take
    out: FilterOutputs = {name: take(name, n) for name in OUTPUT_NAMES[:6]}  # type: ignore[assignment]
    out["ready"] = take("ready", n, np.bool_)
    out["passed"] = take("passed", n, np.bool_)
    out["failed"] = take("failed", n, np.int8)
    guard = take("guard_trips", n if params.variants_on else 0, np.int32)  # the variants kernel writes it
    if options is None:
        if sample_time is None and params.blend != "thesis":  # only the blend reads dt
            sample_time = steps.log_sample_time()
        options = variant_options(params, sample_time)
    kernel = compiled(_filter_kernel_variants if params.variants_on else _filter_kernel)
    kernel(steps.d_norm, steps.mag_heading, steps.d_yaw_gyro, norm, vertical,
                   float(params.th_gyro), float(params.th_norm), float(params.th_diff),
                   int(params.mean_size), int(params.period), float(params.alpha_max),
                   float(params.trust_step), params.heading == "absolute", bool(params.hold),
                   VARIANTS[variant], options, st, ring,
                   out["yaw"], out["yaw_gyro"], out["mag_angle"], out["offset"], out["alpha"],
                   out["trust"], out["ready"], out["passed"], out["failed"], guard)
    if params.guard:
        out["guard_trips"] = guard  # type: ignore[typeddict-unknown-key]
    return out


@dataclass(frozen=True)
class FilterState:
    """A readable copy of :class:`ThesisFilter`'s state (the kernels keep two float
    arrays indexed by slot; this names the slots and gives their units).

    Stage 1 (sensor steps), from the last sample seen:
    sensor_started      a sample has been seen
    t                   s, its time
    field_norm          G, its calibrated field magnitude |B|
    mag_heading_raw     deg, its tilt-compensated magnetic heading (wrapped)
    mag_heading         deg, the same heading unwrapped (continuous)

    Stage 2 (mean filter, status, correct_yaw):
    started             the first sample has set the heading
    yaw                 deg, Ψ at the last correction (the output adds the period's gyro steps)
    yaw_gyro            deg, gyro integration only
    mag_angle_prev      deg, Ψ_mag at the last correction
    offset              deg, Ψ − Ψ_mag
    trust               0..1, grows by trust_step per passed test, 0 after a failed one
    alpha               –, gyro weight of the last correction
    passed              the last test passed; failed: its criterion 1/2/3, 0 = none
    first_done          the first period has been corrected
    countdown           samples to the next correction (0 before the first sample)
    entered             samples taken by the mean filter since it last restarted
                        (ready once ≥ mean_size)
    period_gyro_sum     deg, ΣΔΨ_gyro over the current period
    period_field_sum    G, Σ|ΔB| over the current period
    mean_count          samples in the mean filter's ring (≤ mean_size)
    mean_sum            deg, their sum; mean_pos: the ring slot written next

    Variants (design §10; 0 while off):
    gyro_bias_estimate  deg per period, the run-time gyro drift (bias_estimation)
    ref_norm, ref_dip   G, deg: the learned reference field (ref_criterion)
    guard_trips         corrections the worst-case guard has bounded (guard)
    """

    sensor_started: bool
    t: float
    field_norm: float
    mag_heading_raw: float
    mag_heading: float
    started: bool
    yaw: float
    yaw_gyro: float
    mag_angle_prev: float
    offset: float
    trust: float
    alpha: float
    passed: bool
    failed: int
    first_done: bool
    countdown: int
    entered: int
    period_gyro_sum: float
    period_field_sum: float
    mean_count: int
    mean_sum: float
    mean_pos: int
    gyro_bias_estimate: float = 0.0
    ref_norm: float = 0.0
    ref_dip: float = 0.0
    guard_trips: int = 0

    @classmethod
    def of(cls, sensor: np.ndarray, filt: np.ndarray) -> FilterState:
        """The view of a stage-1 state (:func:`new_sensor_state`) and a stage-2 state
        array (the first of :func:`new_filter_state`)."""
        s, f = sensor, filt
        return cls(
            sensor_started=bool(s[_S1_STARTED]), t=float(s[_S1_T]), field_norm=float(s[_S1_B]),
            mag_heading_raw=float(s[_S1_PSI_RAW]), mag_heading=float(s[_S1_PSI_UNWRAPPED]),
            started=bool(f[_STARTED]), yaw=float(f[_PSI]), yaw_gyro=float(f[_YAW_GYRO]),
            mag_angle_prev=float(f[_PSI_MAG_PREV]), offset=float(f[_OFFSET]), trust=float(f[_TRUST]),
            alpha=float(f[_ALPHA]), passed=bool(f[_PASSED]), failed=int(f[_FAILED]),
            first_done=bool(f[_FIRST_DONE]), countdown=int(f[_COUNTDOWN]), entered=int(f[_ENTERED]),
            period_gyro_sum=float(f[_SUM_DPSI]), period_field_sum=float(f[_SUM_DB]),
            mean_count=int(f[_COUNT]), mean_sum=float(f[_SUM]), mean_pos=int(f[_POS]),
            gyro_bias_estimate=float(f[_BIAS]), ref_norm=float(f[_REF_NORM]), ref_dip=float(f[_REF_DIP]),
            guard_trips=int(f[_GUARD_TRIPS]),
        )


class ThesisFilter:
    """The thesis filter with its state, for sample-chunk processing.

    >>> f = ThesisFilter(FilterParams.preset("tab4"), Calibration(gyro_bias=[0, 0, 0]))
    >>> out = f.update(t, gyro, mag, roll, pitch)   # repeat for the next chunk

    ``gyro_bias`` must be known in advance for chunked use; when the calibration has
    none, the bias is taken from the first chunk (its first 2000 samples). Likewise the
    sample time s (``blend=time_constant``'s dt): given, or the median step of the first
    chunk with two samples (with the previous chunk's last sample), then kept.
    """

    def __init__(self, params: FilterParams, calibration: Calibration | None = None,
                 variant: str = "thesis", sample_time: float | None = None) -> None:
        if variant not in VARIANTS:
            raise ValueError(f"unknown variant {variant!r}")
        params.require_samples()
        self.params = params
        self.calibration = calibration or Calibration()
        self.variant = variant
        self._given_sample_time = sample_time
        self.reset()

    @property
    def state(self) -> FilterState:
        """A readable copy of the state (names and units); the filter keeps its arrays."""
        return FilterState.of(self._sensor_state, self._filter_state[0])

    def reset(self) -> None:
        """Back to the state before the first sample (as PyVQF's ``resetState``); a gyro
        bias taken from an earlier first chunk is forgotten too."""
        self.bias = self.calibration.gyro_bias
        self.sample_time = self._given_sample_time
        self._sensor_state = new_sensor_state()
        self._filter_state = new_filter_state(self.params)
        self._options, self._options_dt = None, None

    def update(self, t, gyro, mag, roll=None, pitch=None) -> FilterOutputs:
        """Process one chunk: t (n,) s, gyro (n, 3) deg/s, mag (n, 3) G, roll/pitch (n,) deg."""
        t = _f64(t)
        n = t.shape[0]
        gyro = _f64(gyro, (n, 3))
        if self.bias is None:
            self.bias = self.calibration.resolved_gyro_bias(gyro)
        zeros = np.zeros(n)
        roll = zeros if roll is None else roll
        pitch = zeros if pitch is None else pitch
        if self.sample_time is None and n > 0:
            started = self._sensor_state[_S1_STARTED] != 0.0
            self.sample_time = log_sample_time(np.concatenate(([self._sensor_state[_S1_T]], t)) if started else t)
        steps = sensor_steps(t, gyro, mag, roll, pitch, self.bias, self.calibration,
                             self.params.tilt, self._sensor_state)
        # a first chunk of one sample has no sample time yet; the blend does not pull
        # before the first correction, so dt/τ is not read there (any positive value)
        dt = self.sample_time if self.sample_time is not None else 1.0
        if self._options is None or self._options_dt != dt:  # once per log: the firmware calls per period
            self._options, self._options_dt = variant_options(self.params, dt), dt
        return filter_steps(steps, self.params, self.variant, self._filter_state, sample_time=dt,
                            options=self._options)
