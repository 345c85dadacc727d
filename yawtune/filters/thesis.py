"""Konzept II of the thesis (§3.3, §4.2): the magnetic yaw-drift compensation filter.

The filter is split in two compiled stages so that the parts which do not depend on
the thresholds are computed once per log (the optimiser replays thousands of
threshold sets over the same logs):

1. :func:`sensor_steps` — per sample, the calibrated field magnitude change
   ``|B_i − B_{i−1}|`` (G), the unwrapped raw magnetic heading ``Ψ_mag_raw`` (deg)
   and the gyro yaw increment ``ψ̇_i·(t_i − t_{i−1})`` (deg). This is the
   data-dependent part of ``calculate_mag_angle``.
2. :func:`filter_steps` — the mean filter, the filter status and ``correct_yaw``
   every ``period`` samples, exactly as SPEC §3 orders them.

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
from dataclasses import dataclass
from typing import TypedDict

import numpy as np
from numba import njit

from ..calibration import Calibration
from ..tilt import (TILT_CODES, heading_from_horizontal, horizontal_field, tilt_terms, wrap180,
                    yaw_rate_from_terms)
from .params import FilterParams

VARIANT_THESIS = 0
VARIANT_REJECT = 1
VARIANT_CONCEPT1 = 2
VARIANTS = {"thesis": VARIANT_THESIS, "reject": VARIANT_REJECT, "concept1": VARIANT_CONCEPT1}

# failed-criterion codes in the per-sample output
FAILED_NONE = 0  # passed, or not tested (not ready)
FAILED_GYRO = 1  # criterion 1: |ΣΔΨ_gyro| ≥ th_gyro (a fast turn)
FAILED_NORM = 2  # criterion 2: Σ|ΔB| ≥ th_norm (a strong field)
FAILED_DIFF = 3  # criterion 3: |ΔΨ_mag − ΣΔΨ_gyro| ≥ th_diff (a ferromagnetic body)

# Stage-1 state slots
_S1_STARTED, _S1_T, _S1_B, _S1_PSI_RAW, _S1_PSI_UNWRAPPED = range(5)
_S1_SIZE = 5
# Stage-2 state slots
(_COUNTDOWN, _ENTERED, _POS, _COUNT, _SUM, _PSI, _SUM_DPSI, _SUM_DB, _PSI_MAG_PREV, _OFFSET,
 _TRUST, _ALPHA, _FIRST_DONE, _PASSED, _FAILED, _YAW_GYRO, _STARTED) = range(17)
_S2_SIZE = 17

OUTPUT_NAMES = ("yaw", "yaw_gyro", "mag_angle", "offset", "alpha", "trust", "ready", "passed", "failed")


class FilterOutputs(TypedDict):
    """What :func:`filter_steps` returns (and ``run_filter`` for every filter): (n,) arrays."""

    yaw: np.ndarray        # deg, continuous (not wrapped): the corrected heading Ψ
    yaw_gyro: np.ndarray   # deg, gyro integration only
    mag_angle: np.ndarray  # deg, Ψ_mag, mean-filtered magnetic heading
    offset: np.ndarray     # deg, Ψ − Ψ_mag carried between passed tests
    alpha: np.ndarray      # –, gyro weight of the latest correction
    trust: np.ndarray      # 0..1
    ready: np.ndarray      # bool, status when the sample arrived
    passed: np.ndarray     # bool, latest test passed
    failed: np.ndarray     # int8, criterion 1/2/3 of the latest failed test, 0 = none


@njit(cache=True, error_model="numpy")
def _sample_kernel(gyro3, mag3, roll, pitch, bias, hard, soft, tilt_mode, out_b, out_psi, out_rate, tmp):
    """Per sample, independent of its neighbours: calibrate the field, its magnitude
    |B|, tilt compensation, the raw heading, the Euler yaw rate. ``gyro3``/``mag3`` are
    (3, n) with contiguous rows (see :func:`_sample_rows`)."""
    _sample_rows(gyro3[1], gyro3[2], mag3[0], mag3[1], mag3[2], roll, pitch, bias, hard, soft, tilt_mode,
                 out_b, out_psi, out_rate, tmp)


@njit(cache=True, error_model="numpy")
def _sample_rows(gyro_y, gyro_z, mag_x, mag_y, mag_z, roll, pitch, bias, hard, soft, tilt_mode,
                 out_b, out_psi, out_rate, tmp):
    """:func:`_sample_kernel` over one contiguous (n,) array per sensor axis. One array
    per axis, and the heading's atan2 in a loop of its own: both keep the loops simple
    enough for LLVM to vectorise them. (The kernels use numba's numpy error model:
    Python's zero-division checks would also stop vectorisation.)"""
    h0, h1, h2 = hard[0], hard[1], hard[2]
    s00, s01, s02 = soft[0, 0], soft[0, 1], soft[0, 2]
    s10, s11, s12 = soft[1, 0], soft[1, 1], soft[1, 2]
    s20, s21, s22 = soft[2, 0], soft[2, 1], soft[2, 2]
    b1, b2 = bias[1], bias[2]
    n = roll.shape[0]
    for i in range(n):
        rx = mag_x[i] - h0
        ry = mag_y[i] - h1
        rz = mag_z[i] - h2
        mx = s00 * rx + s01 * ry + s02 * rz
        my = s10 * rx + s11 * ry + s12 * rz
        mz = s20 * rx + s21 * ry + s22 * rz
        out_b[i] = math.sqrt(mx * mx + my * my + mz * mz)
        sphi, cphi, sth, cth = tilt_terms(roll[i], pitch[i])
        out_psi[i], tmp[i] = horizontal_field(mx, my, mz, sphi, cphi, sth, cth, tilt_mode)
        out_rate[i] = yaw_rate_from_terms(gyro_y[i] - b1, gyro_z[i] - b2, sphi, cphi, cth)
    for i in range(n):
        out_psi[i] = heading_from_horizontal(out_psi[i], tmp[i])


@njit(cache=True, error_model="numpy")
def _sequence_kernel(t, b, psi, rate, st, out_db, out_psi, out_dpsi):
    """Sample to sample: |ΔB|, unwrapping of the heading, ψ̇·dt (state carried in ``st``)."""
    started = st[_S1_STARTED] != 0.0
    t_prev = st[_S1_T]
    b_prev = st[_S1_B]
    raw_prev = st[_S1_PSI_RAW]
    u_prev = st[_S1_PSI_UNWRAPPED]
    for i in range(t.shape[0]):
        # read sample i before writing it: the outputs may share the inputs' buffers
        ti, bi, psi_i, rate_i = t[i], b[i], psi[i], rate[i]
        if started:
            out_db[i] = abs(bi - b_prev)
            out_dpsi[i] = rate_i * (ti - t_prev)
            u_prev = u_prev + wrap180(psi_i - raw_prev)
        else:
            out_db[i] = 0.0
            out_dpsi[i] = 0.0
            u_prev = psi_i
            started = True
        out_psi[i] = u_prev
        t_prev = ti
        b_prev = bi
        raw_prev = psi_i
    if t.shape[0] > 0:
        st[_S1_STARTED] = 1.0
        st[_S1_T] = t_prev
        st[_S1_B] = b_prev
        st[_S1_PSI_RAW] = raw_prev
        st[_S1_PSI_UNWRAPPED] = u_prev


# Samples per block of the fused sensor stage: its scratch (four arrays) stays in L1.
_SENSOR_BLOCK = 512


@njit(cache=True, error_model="numpy")
def _sensor_kernel(t, gyro3, mag3, roll, pitch, bias, hard, soft, tilt_mode, st, out_db, out_psi, out_dpsi):
    """Both sensor kernels block by block (:data:`_SENSOR_BLOCK` samples): the sample
    kernel writes the block's |B|, heading and rate into small scratch arrays that stay
    in cache, and the sequence kernel turns them into steps at once, carrying its state
    across blocks exactly as across chunks. One pass over memory instead of three, and
    no (n,) temporaries."""
    n = t.shape[0]
    b = np.empty(_SENSOR_BLOCK)
    rate = np.empty(_SENSOR_BLOCK)
    tmp = np.empty(_SENSOR_BLOCK)
    for a in range(0, n, _SENSOR_BLOCK):
        e = min(a + _SENSOR_BLOCK, n)
        m = e - a
        psi = out_psi[a:e]
        _sample_rows(gyro3[1, a:e], gyro3[2, a:e], mag3[0, a:e], mag3[1, a:e], mag3[2, a:e], roll[a:e],
                     pitch[a:e], bias, hard, soft, tilt_mode, b[:m], psi, rate[:m], tmp[:m])
        _sequence_kernel(t[a:e], b[:m], psi, rate[:m], st, out_db[a:e], psi, out_dpsi[a:e])


@njit(cache=True, error_model="numpy")
def _filter_kernel(db, psi_raw, dpsi, th_gyro, th_norm, th_diff, mean_size, period, alpha_max,
                   trust_step, absolute, hold, variant, st, ring,
                   o_yaw, o_yaw_gyro, o_mag, o_offset, o_alpha, o_trust, o_ready, o_passed, o_failed):
    """Stage 2 over (n,) sensor steps into the nine (n,) outputs (see :func:`filter_steps`)."""
    _filter_core(db, psi_raw, dpsi, th_gyro, th_norm, th_diff, mean_size, period, alpha_max, trust_step, absolute,
                 hold, variant, st, ring, o_yaw, o_yaw_gyro, o_mag, o_offset, o_alpha, o_trust, o_ready, o_passed,
                 o_failed, True)


@njit(cache=True, error_model="numpy")
def _filter_kernel_yaw(db, psi_raw, dpsi, th_gyro, th_norm, th_diff, mean_size, period, alpha_max,
                       trust_step, absolute, hold, variant, st, ring, o_yaw, o_ready):
    """:func:`_filter_kernel` storing only ``yaw`` and ``ready`` (what a score needs): the
    same core, with the other seven stores compiled out."""
    none_f = np.empty(0)
    none_b = np.empty(0, dtype=np.bool_)
    _filter_core(db, psi_raw, dpsi, th_gyro, th_norm, th_diff, mean_size, period, alpha_max, trust_step, absolute,
                 hold, variant, st, ring, o_yaw, none_f, none_f, none_f, none_f, none_f, o_ready, none_b,
                 np.empty(0, dtype=np.int8), False)


@njit(cache=True, inline="always", error_model="numpy")
def _filter_core(db, psi_raw, dpsi, th_gyro, th_norm, th_diff, mean_size, period, alpha_max,
                 trust_step, absolute, hold, variant, st, ring,
                 o_yaw, o_yaw_gyro, o_mag, o_offset, o_alpha, o_trust, o_ready, o_passed, o_failed, store_all):
    """The filter stage, once for both kernels. Inlined into each caller with
    ``store_all`` a constant there, so the branch on it is compiled out."""
    # State lives in locals inside the loop (registers), and goes back to ``st`` at the end.
    countdown = int(st[_COUNTDOWN]) if st[_STARTED] != 0.0 else period
    entered = int(st[_ENTERED])
    pos = int(st[_POS])
    count = int(st[_COUNT])
    ring_sum = st[_SUM]
    psi = st[_PSI]
    sum_dpsi = st[_SUM_DPSI]
    sum_db = st[_SUM_DB]
    psi_mag_prev = st[_PSI_MAG_PREV]
    offset = st[_OFFSET]
    trust = st[_TRUST]
    alpha = st[_ALPHA]
    first_done = st[_FIRST_DONE] != 0.0
    passed = st[_PASSED] != 0.0
    failed = int(st[_FAILED])
    yaw_gyro = st[_YAW_GYRO]
    started = st[_STARTED] != 0.0
    for k in range(db.shape[0]):
        # --- calculate_mag_angle: mean filter over the last mean_size raw headings
        x = psi_raw[k]
        if count < mean_size:
            ring_sum += x
            count += 1
        else:
            ring_sum += x - ring[pos]
        ring[pos] = x
        pos += 1
        if pos == mean_size:
            pos = 0
        psi_mag = ring_sum / count
        entered += 1
        ready = entered >= mean_size
        if not started:
            psi = psi_mag if absolute else 0.0
            yaw_gyro = psi
            started = True
        sum_dpsi += dpsi[k]
        sum_db += db[k]
        yaw_gyro += dpsi[k]
        # --- correct_yaw after samples period−1, 2·period−1, …
        countdown -= 1
        if countdown == 0:
            countdown = period
            if not first_done:
                # First period: Ψ_mag_prev = Ψ_mag and offset = Ψ − Ψ_mag, so the first
                # update is gyro-only whichever branch runs.
                target = psi_mag if absolute else psi + sum_dpsi
                offset = target - psi_mag
                psi = target - sum_dpsi
                psi_mag_prev = psi_mag
                first_done = True
            d_mag = wrap180(psi_mag - psi_mag_prev)
            d_gm = d_mag - sum_dpsi
            alpha = alpha_max if d_gm == 0.0 else min(abs(1.0 / d_gm), alpha_max)
            alpha *= trust
            failed = FAILED_NONE
            if variant == VARIANT_CONCEPT1:
                ok = ready and abs(d_mag) <= abs(sum_dpsi)
                if ready and not ok:
                    failed = FAILED_DIFF
                alpha = 0.0
            elif ready:
                if not abs(sum_dpsi) < th_gyro:
                    failed = FAILED_GYRO
                elif not sum_db < th_norm:
                    failed = FAILED_NORM
                elif not abs(d_gm) < th_diff:
                    failed = FAILED_DIFF
                ok = failed == FAILED_NONE
            else:
                ok = False
            if ok:
                if variant == VARIANT_CONCEPT1:
                    psi = psi_mag + offset
                else:
                    psi = alpha * (psi + sum_dpsi) + (1.0 - alpha) * (psi_mag + offset)
                trust = min(1.0, trust + trust_step)
            else:
                psi += sum_dpsi
                if variant != VARIANT_REJECT:
                    offset = psi - psi_mag
                trust = 0.0
                if failed != FAILED_NONE:
                    # a failed test makes the status not ready until the mean filter has
                    # taken mean_size new samples; a not-ready period does not restart it
                    entered = 0
            passed = ok
            psi_mag_prev = psi_mag
            sum_dpsi = 0.0
            sum_db = 0.0
        o_yaw[k] = psi if hold else psi + sum_dpsi
        o_ready[k] = ready
        if store_all:
            o_yaw_gyro[k] = yaw_gyro
            o_mag[k] = psi_mag
            o_offset[k] = offset
            o_alpha[k] = alpha
            o_trust[k] = trust
            o_passed[k] = passed
            o_failed[k] = failed
    st[_COUNTDOWN] = countdown
    st[_ENTERED] = entered
    st[_POS] = pos
    st[_COUNT] = count
    st[_SUM] = ring_sum
    st[_PSI] = psi
    st[_SUM_DPSI] = sum_dpsi
    st[_SUM_DB] = sum_db
    st[_PSI_MAG_PREV] = psi_mag_prev
    st[_OFFSET] = offset
    st[_TRUST] = trust
    st[_ALPHA] = alpha
    st[_FIRST_DONE] = 1.0 if first_done else 0.0
    st[_PASSED] = 1.0 if passed else 0.0
    st[_FAILED] = failed
    st[_YAW_GYRO] = yaw_gyro
    st[_STARTED] = 1.0 if started else 0.0


@dataclass
class SensorSteps:
    """Per-sample inputs of the filter stage, all (n,) float64.

    d_norm      G    |B_i − B_{i−1}| of the calibrated field (0 for the first sample)
    mag_heading deg  raw tilt-compensated magnetic heading, unwrapped
    d_yaw_gyro  deg  ψ̇_i·(t_i − t_{i−1}), the Euler yaw increment of the gyro
    """

    d_norm: np.ndarray
    mag_heading: np.ndarray
    d_yaw_gyro: np.ndarray

    def __len__(self) -> int:
        return self.d_norm.shape[0]


def new_sensor_state() -> np.ndarray:
    return np.zeros(_S1_SIZE)


def new_filter_state(params: FilterParams) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros(_S2_SIZE), np.zeros(params.mean_size)


def _f64(a, shape=None) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=np.float64)
    return a if shape is None else a.reshape(shape)


def _rows(a, n: int) -> np.ndarray:
    """(3, n) C-contiguous view of an (n, 3) array — free when it is Fortran-ordered."""
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64).reshape(n, 3).T)


def sensor_steps(t, gyro, mag, roll, pitch, bias, calibration: Calibration, tilt: str,
                 state: np.ndarray | None = None) -> SensorSteps:
    """Stage 1 over arrays: t (n,) s, gyro (n, 3) deg/s raw, mag (n, 3) G raw,
    roll/pitch (n,) deg, bias (3,) deg/s. ``state`` (from :func:`new_sensor_state`)
    is updated in place for chunked use."""
    t = _f64(t)
    n = t.shape[0]
    state = new_sensor_state() if state is None else state
    out = SensorSteps(np.empty(n), np.empty(n), np.empty(n))
    _sensor_kernel(t, _rows(gyro, n), _rows(mag, n), _f64(roll), _f64(pitch), _f64(bias),
                   calibration.hard_iron, calibration.soft_iron, TILT_CODES[tilt], state,
                   out.d_norm, out.mag_heading, out.d_yaw_gyro)
    return out


def filter_steps(steps: SensorSteps, params: FilterParams, variant: str = "thesis",
                 state: tuple[np.ndarray, np.ndarray] | None = None) -> FilterOutputs:
    """Stage 2: mean filter, status and correct_yaw over ``steps``.

    Returns a dict of (n,) arrays: ``yaw`` deg (continuous, not wrapped), ``yaw_gyro``
    deg (gyro integration only), ``mag_angle`` deg (Ψ_mag, mean-filtered), ``offset``
    deg, ``alpha`` –, ``trust`` 0..1, ``ready`` bool (status when the sample arrived),
    ``passed`` bool and ``failed`` int8 (criterion 1/2/3, 0 = none) of the latest test.
    ``state`` (from :func:`new_filter_state`) is updated in place for chunked use.
    """
    n = len(steps)
    st, ring = new_filter_state(params) if state is None else state
    out: FilterOutputs = {name: np.empty(n) for name in OUTPUT_NAMES[:6]}  # type: ignore[assignment]
    out["ready"] = np.empty(n, dtype=np.bool_)
    out["passed"] = np.empty(n, dtype=np.bool_)
    out["failed"] = np.empty(n, dtype=np.int8)
    _filter_kernel(steps.d_norm, steps.mag_heading, steps.d_yaw_gyro,
                   float(params.th_gyro), float(params.th_norm), float(params.th_diff),
                   int(params.mean_size), int(params.period), float(params.alpha_max),
                   float(params.trust_step), params.heading == "absolute", bool(params.hold),
                   VARIANTS[variant], st, ring,
                   out["yaw"], out["yaw_gyro"], out["mag_angle"], out["offset"], out["alpha"],
                   out["trust"], out["ready"], out["passed"], out["failed"])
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
        )


class ThesisFilter:
    """The thesis filter with its state, for sample-chunk processing.

    >>> f = ThesisFilter(FilterParams.preset("tab4"), Calibration(gyro_bias=[0, 0, 0]))
    >>> out = f.update(t, gyro, mag, roll, pitch)   # repeat for the next chunk

    ``gyro_bias`` must be known in advance for chunked use; when the calibration has
    none, the bias is taken from the first chunk (its first 2000 samples).
    """

    def __init__(self, params: FilterParams, calibration: Calibration | None = None,
                 variant: str = "thesis") -> None:
        if variant not in VARIANTS:
            raise ValueError(f"unknown variant {variant!r}")
        self.params = params
        self.calibration = calibration or Calibration()
        self.variant = variant
        self.reset()

    @property
    def state(self) -> FilterState:
        """A readable copy of the state (names and units); the filter keeps its arrays."""
        return FilterState.of(self._sensor_state, self._filter_state[0])

    def reset(self) -> None:
        """Back to the state before the first sample (as PyVQF's ``resetState``); a gyro
        bias taken from an earlier first chunk is forgotten too."""
        self.bias = self.calibration.gyro_bias
        self._sensor_state = new_sensor_state()
        self._filter_state = new_filter_state(self.params)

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
        steps = sensor_steps(t, gyro, mag, roll, pitch, self.bias, self.calibration,
                             self.params.tilt, self._sensor_state)
        return filter_steps(steps, self.params, self.variant, self._filter_state)
