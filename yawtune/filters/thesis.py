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
from dataclasses import dataclass, field
from typing import TypedDict

import numpy as np
from numba import njit

from ..calibration import Calibration
from ..errors import YawtuneError
from ..tilt import (TILT_CODES, TILT_OFF, heading_from_horizontal, horizontal_field, tilt_terms, wrap180,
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
FAILED_REF = 4   # reference criterion (variant): |B| or dip off its learned reference

# Stage-1 state slots
_S1_STARTED, _S1_T, _S1_B, _S1_PSI_RAW, _S1_PSI_UNWRAPPED = range(5)
_S1_SIZE = 5
# Stage-2 state slots
(_COUNTDOWN, _ENTERED, _POS, _COUNT, _SUM, _PSI, _SUM_DPSI, _SUM_DB, _PSI_MAG_PREV, _OFFSET,
 _TRUST, _ALPHA, _FIRST_DONE, _PASSED, _FAILED, _YAW_GYRO, _STARTED,
 # the variants of SPEC §10 (all stay 0 with every variant off)
 _GYRO_SUM, _BIAS, _NORM_PREV, _SUM_NORM, _SUM_VERT, _REF_SET, _REF_NORM, _REF_DIP, _REF_FAILS,
 _GUARD_TRIPS) = range(27)
_S2_SIZE = 27

# Options of the variants (SPEC §10), one float64 array per parameter set: see
# :func:`variant_options`. Switches are 0/1.
(OPT_BIAS, OPT_BIAS_GAIN, OPT_BIAS_MAX, OPT_LAG, OPT_GUARD, OPT_GUARD_RATE, OPT_REF, OPT_TH_REF_NORM,
 OPT_TH_REF_DIP, OPT_REF_GAIN, OPT_REF_TIMEOUT, OPT_MEAN_RESET, OPT_TRUST_MAG, OPT_SUM_SIGNED) = range(14)
N_OPTS = 14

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
def _field_kernel(mag3, roll, pitch, hard, soft, tilt_mode, out_norm, out_vert):
    """Per sample, what only the variants read (SPEC §10): |B| G of the calibrated field
    and its down component G in the level frame (−mx·sinΘ + my·sinΦ·cosΘ + mz·cosΦ·cosΘ;
    mz with tilt off), which with |B| gives the dip angle of the reference criterion.
    ``mag3`` (3, n) raw field. Computed on demand (:meth:`SensorSteps.fields`), so the
    plain filter's sensor stage does not pay for it."""
    h0, h1, h2 = hard[0], hard[1], hard[2]
    mag_x, mag_y, mag_z = mag3[0], mag3[1], mag3[2]
    for i in range(roll.shape[0]):
        rx = mag_x[i] - h0
        ry = mag_y[i] - h1
        rz = mag_z[i] - h2
        mx = soft[0, 0] * rx + soft[0, 1] * ry + soft[0, 2] * rz
        my = soft[1, 0] * rx + soft[1, 1] * ry + soft[1, 2] * rz
        mz = soft[2, 0] * rx + soft[2, 1] * ry + soft[2, 2] * rz
        out_norm[i] = math.sqrt(mx * mx + my * my + mz * mz)
        sphi, cphi, sth, cth = tilt_terms(roll[i], pitch[i])
        v = cth * (my * sphi + mz * cphi) - mx * sth
        out_vert[i] = mz if tilt_mode == TILT_OFF else v


@njit(cache=True, error_model="numpy")
def _filter_kernel(db, psi_raw, dpsi, norm, vert, th_gyro, th_norm, th_diff, mean_size, period, alpha_max,
                   trust_step, absolute, hold, variant, opts, st, ring,
                   o_yaw, o_yaw_gyro, o_mag, o_offset, o_alpha, o_trust, o_ready, o_passed, o_failed, o_guard):
    """Stage 2 over (n,) sensor steps into the ten (n,) outputs (see :func:`filter_steps`),
    the plain filter of SPEC §3: ``opts`` is not read (every variant off)."""
    _filter_core(db, psi_raw, dpsi, norm, vert, th_gyro, th_norm, th_diff, mean_size, period, alpha_max,
                 trust_step, absolute, hold, variant, opts, st, ring, o_yaw, o_yaw_gyro, o_mag, o_offset, o_alpha,
                 o_trust, o_ready, o_passed, o_failed, o_guard, True, False)


@njit(cache=True, error_model="numpy")
def _filter_kernel_variants(db, psi_raw, dpsi, norm, vert, th_gyro, th_norm, th_diff, mean_size, period,
                            alpha_max, trust_step, absolute, hold, variant, opts, st, ring, o_yaw, o_yaw_gyro,
                            o_mag, o_offset, o_alpha, o_trust, o_ready, o_passed, o_failed, o_guard):
    """:func:`_filter_kernel` with the variants of ``opts`` (SPEC §10): the same core."""
    _filter_core(db, psi_raw, dpsi, norm, vert, th_gyro, th_norm, th_diff, mean_size, period, alpha_max,
                 trust_step, absolute, hold, variant, opts, st, ring, o_yaw, o_yaw_gyro, o_mag, o_offset, o_alpha,
                 o_trust, o_ready, o_passed, o_failed, o_guard, True, True)


@njit(cache=True, error_model="numpy")
def _filter_kernel_yaw(db, psi_raw, dpsi, norm, vert, th_gyro, th_norm, th_diff, mean_size, period, alpha_max,
                       trust_step, absolute, hold, variant, opts, st, ring, o_yaw, o_ready):
    """:func:`_filter_kernel` storing only ``yaw`` and ``ready`` (what a score needs): the
    same core, with the other eight stores compiled out. ``opts`` with a switch on runs
    the variants' build of the core (one branch per call, outside the loop)."""
    none_f = np.empty(0)
    none_b = np.empty(0, dtype=np.bool_)
    none_i8 = np.empty(0, dtype=np.int8)
    none_i32 = np.empty(0, dtype=np.int32)
    if any_variant_on(opts):
        _filter_core(db, psi_raw, dpsi, norm, vert, th_gyro, th_norm, th_diff, mean_size, period, alpha_max,
                     trust_step, absolute, hold, variant, opts, st, ring, o_yaw, none_f, none_f, none_f, none_f,
                     none_f, o_ready, none_b, none_i8, none_i32, False, True)
    else:
        _filter_core(db, psi_raw, dpsi, norm, vert, th_gyro, th_norm, th_diff, mean_size, period, alpha_max,
                     trust_step, absolute, hold, variant, opts, st, ring, o_yaw, none_f, none_f, none_f, none_f,
                     none_f, o_ready, none_b, none_i8, none_i32, False, False)


@njit(cache=True, inline="always")
def any_variant_on(opts):
    """A switch of ``opts`` (:func:`variant_options`) is on."""
    return (opts[OPT_BIAS] != 0.0 or opts[OPT_LAG] != 0.0 or opts[OPT_GUARD] != 0.0 or opts[OPT_REF] != 0.0
            or opts[OPT_MEAN_RESET] != 0.0 or opts[OPT_TRUST_MAG] != 0.0 or opts[OPT_SUM_SIGNED] != 0.0)


@njit(cache=True, inline="always", error_model="numpy")
def _filter_core(db, psi_raw, dpsi, norm, vert, th_gyro, th_norm, th_diff, mean_size, period, alpha_max,
                 trust_step, absolute, hold, variant, opts, st, ring,
                 o_yaw, o_yaw_gyro, o_mag, o_offset, o_alpha, o_trust, o_ready, o_passed, o_failed, o_guard,
                 store_all, variants):
    """The filter stage, once for every kernel. Inlined into each caller with
    ``store_all`` and ``variants`` constants there, so the branches on them are compiled
    out: with ``variants`` False every variant's code is gone and the loop is the plain
    filter's (its speed included), and ``opts`` is not read.

    ``opts`` (:data:`N_OPTS`,) switches the variants of SPEC §10 on (see
    :func:`variant_options`); with every one off, each expression the plain filter
    computes is computed unchanged (the variants only add terms that are then exactly
    0, or branches that are not taken), so the outputs are bit for bit the plain ones.
    ``norm``/``vert`` (n,) G (|B|, vertical field) are read only by the reference
    criterion and the signed ΣΔB; ``ring`` holds 2·mean_size slots (the second half:
    the gyro heading's mean filter of the lag alignment)."""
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
    # the variants' state and options
    gyro_sum = st[_GYRO_SUM]
    bias = st[_BIAS] if variants else 0.0
    norm_prev = st[_NORM_PREV]
    sum_norm = st[_SUM_NORM]
    sum_vert = st[_SUM_VERT]
    ref_set = st[_REF_SET] != 0.0
    ref_norm = st[_REF_NORM]
    ref_dip = st[_REF_DIP]
    ref_fails = int(st[_REF_FAILS])
    guard_trips = int(st[_GUARD_TRIPS])
    use_bias = variants and opts[OPT_BIAS] != 0.0
    bias_gain = opts[OPT_BIAS_GAIN] if variants else 0.0
    bias_max = opts[OPT_BIAS_MAX] if variants else 0.0
    use_lag = variants and opts[OPT_LAG] != 0.0
    use_guard = variants and opts[OPT_GUARD] != 0.0
    guard_rate = opts[OPT_GUARD_RATE] if variants else 0.0
    use_ref = variants and opts[OPT_REF] != 0.0
    th_ref_norm = opts[OPT_TH_REF_NORM] if variants else 0.0
    th_ref_dip = opts[OPT_TH_REF_DIP] if variants else 0.0
    ref_gain = opts[OPT_REF_GAIN] if variants else 0.0
    ref_timeout = int(opts[OPT_REF_TIMEOUT]) if variants else 0
    mean_reset = variants and opts[OPT_MEAN_RESET] != 0.0
    trust_mag = variants and opts[OPT_TRUST_MAG] != 0.0
    sum_signed = variants and opts[OPT_SUM_SIGNED] != 0.0
    for k in range(db.shape[0]):
        # --- calculate_mag_angle: mean filter over the last mean_size raw headings
        x = psi_raw[k]
        slot = pos
        filling = count < mean_size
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
            if sum_signed:
                norm_prev = norm[k]
        sum_dpsi += dpsi[k]
        sum_db += db[k]
        yaw_gyro += dpsi[k]
        if use_lag:
            # the gyro heading through the same mean filter (same slots, same count)
            if filling:
                gyro_sum += yaw_gyro
            else:
                gyro_sum += yaw_gyro - ring[mean_size + slot]
            ring[mean_size + slot] = yaw_gyro
        if use_ref:
            sum_norm += norm[k]
            sum_vert += vert[k]
        # --- correct_yaw after samples period−1, 2·period−1, …
        countdown -= 1
        if countdown == 0:
            countdown = period
            # lag alignment: the magnetic heading plus the mean filter's lag of the gyro
            # heading (G − mean(G)), i.e. ΔΨ_mag is compared with the mean-filtered gyro
            # change, and the offset is taken against the aligned heading
            pm = psi_mag + (yaw_gyro - gyro_sum / count) if use_lag else psi_mag
            if not first_done:
                # First period: Ψ_mag_prev = Ψ_mag and offset = Ψ − Ψ_mag, so the first
                # update is gyro-only whichever branch runs.
                target = pm if absolute else psi + sum_dpsi
                offset = target - pm
                psi = target - sum_dpsi
                psi_mag_prev = pm
                first_done = True
            d_mag = wrap180(pm - psi_mag_prev)
            d_gm = d_mag - sum_dpsi
            alpha = alpha_max if d_gm == 0.0 else min(abs(1.0 / d_gm), alpha_max)
            if trust_mag:
                # §4.2.2's reading: the magnetometer's weight (1 − α) is scaled by the trust
                alpha = 1.0 - (1.0 - alpha) * trust
            else:
                alpha *= trust
            failed = FAILED_NONE
            b_now = 0.0
            dip_now = 0.0
            if use_ref:
                b_now = sum_norm / period
                dip_now = math.degrees(math.asin(max(-1.0, min(1.0, sum_vert / period / b_now)))) \
                    if b_now > 0.0 else 0.0
            if variant == VARIANT_CONCEPT1:
                ok = ready and abs(d_mag) <= abs(sum_dpsi)
                if ready and not ok:
                    failed = FAILED_DIFF
                alpha = 0.0
            elif ready:
                field_change = abs(norm[k] - norm_prev) if sum_signed else sum_db
                if not abs(sum_dpsi) < th_gyro:
                    failed = FAILED_GYRO
                elif not field_change < th_norm:
                    failed = FAILED_NORM
                elif not abs(d_gm) < th_diff:
                    failed = FAILED_DIFF
                elif use_ref and ref_set and not (abs(b_now - ref_norm) < th_ref_norm
                                                  and abs(dip_now - ref_dip) < th_ref_dip):
                    failed = FAILED_REF
                ok = failed == FAILED_NONE
            else:
                ok = False
            # the gyro's prediction; bias is 0.0 with bias estimation off (x − 0.0 == x)
            predicted = psi + (sum_dpsi - bias)
            if ok:
                psi = pm + offset if variant == VARIANT_CONCEPT1 else alpha * predicted + (1.0 - alpha) * (pm + offset)
                if use_guard:
                    # the worst-case guard: the magnetometer may move the heading away
                    # from the (de-drifted) gyro heading by at most guard_rate per period
                    correction = psi - predicted
                    if correction > guard_rate:
                        psi = predicted + guard_rate
                        guard_trips += 1
                    elif correction < -guard_rate:
                        psi = predicted - guard_rate
                        guard_trips += 1
                if use_bias:
                    # trusted: the gyro's excess over the magnetic change is its drift
                    bias += bias_gain * (-d_gm - bias)
                    bias = max(-bias_max, min(bias_max, bias))
                trust = min(1.0, trust + trust_step)
            else:
                psi += sum_dpsi - bias
                if variant != VARIANT_REJECT:
                    offset = psi - pm
                trust = 0.0
                if failed != FAILED_NONE:
                    # a failed test makes the status not ready until the mean filter has
                    # taken mean_size new samples; a not-ready period does not restart it
                    entered = 0
                    if mean_reset:
                        # §5.3.1's reading: the mean filter restarts empty
                        count = 0
                        pos = 0
                        ring_sum = 0.0
                        gyro_sum = 0.0
            if use_ref:
                if failed == FAILED_REF:
                    ref_fails += 1
                    if ref_timeout > 0 and ref_fails >= ref_timeout:
                        # a field that stays: take it as the new reference (VQF does too)
                        ref_norm = b_now
                        ref_dip = dip_now
                        ref_fails = 0
                elif ok:
                    if ref_set:
                        ref_norm += ref_gain * (b_now - ref_norm)
                        ref_dip += ref_gain * (dip_now - ref_dip)
                    else:
                        ref_norm = b_now
                        ref_dip = dip_now
                        ref_set = True
                    ref_fails = 0
                sum_norm = 0.0
                sum_vert = 0.0
            if sum_signed:
                norm_prev = norm[k]
            passed = ok
            psi_mag_prev = pm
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
            if variants:  # the plain filter has no guard (and writes no guard column)
                o_guard[k] = guard_trips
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
    st[_GYRO_SUM] = gyro_sum
    if variants:
        st[_BIAS] = bias
    st[_NORM_PREV] = norm_prev
    st[_SUM_NORM] = sum_norm
    st[_SUM_VERT] = sum_vert
    st[_REF_SET] = 1.0 if ref_set else 0.0
    st[_REF_NORM] = ref_norm
    st[_REF_DIP] = ref_dip
    st[_REF_FAILS] = ref_fails
    st[_GUARD_TRIPS] = guard_trips


@dataclass
class SensorSteps:
    """Per-sample inputs of the filter stage, all (n,) float64.

    d_norm      G    |B_i − B_{i−1}| of the calibrated field (0 for the first sample)
    mag_heading deg  raw tilt-compensated magnetic heading, unwrapped
    d_yaw_gyro  deg  ψ̇_i·(t_i − t_{i−1}), the Euler yaw increment of the gyro
    norm        G    |B_i| of the calibrated field (the signed ΣΔB and the reference criterion)
    vertical    G    its down component in the level frame (the dip of the reference criterion)

    ``norm`` and ``vertical`` are computed on first use by :meth:`fields` where the steps
    come from :func:`sensor_steps` (the plain filter never reads them); None in hand-made
    steps without them.
    """

    d_norm: np.ndarray
    mag_heading: np.ndarray
    d_yaw_gyro: np.ndarray
    norm: np.ndarray | None = None
    vertical: np.ndarray | None = None
    source: tuple | None = field(default=None, repr=False, compare=False)

    def fields(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        """(norm, vertical), computed from the sensor inputs on first use."""
        if self.norm is None and self.source is not None:
            mag3, roll, pitch, calibration, tilt = self.source
            n = roll.shape[0]
            self.norm, self.vertical = np.empty(n), np.empty(n)
            _field_kernel(mag3, roll, pitch, calibration.hard_iron, calibration.soft_iron, TILT_CODES[tilt],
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


def variant_options(params: FilterParams) -> np.ndarray:
    """(:data:`N_OPTS`,) float64: the variants' switches (0/1) and parameters of
    ``params`` in the kernel's slots (``OPT_*``). All zero switches = the plain filter."""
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
    return o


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
    _sensor_kernel(t, _rows(gyro, n), mag3, roll, pitch, _f64(bias),
                   calibration.hard_iron, calibration.soft_iron, TILT_CODES[tilt], state,
                   out.d_norm, out.mag_heading, out.d_yaw_gyro)
    out.source = (mag3, roll, pitch, calibration, tilt)
    return out


def filter_steps(steps: SensorSteps, params: FilterParams, variant: str = "thesis",
                 state: tuple[np.ndarray, np.ndarray] | None = None, *,
                 workspace: Workspace | None = None) -> FilterOutputs:
    """Stage 2: mean filter, status and correct_yaw over ``steps``.

    Returns a dict of (n,) arrays: ``yaw`` deg (continuous, not wrapped), ``yaw_gyro``
    deg (gyro integration only), ``mag_angle`` deg (Ψ_mag, mean-filtered), ``offset``
    deg, ``alpha`` –, ``trust`` 0..1, ``ready`` bool (status when the sample arrived),
    ``passed`` bool and ``failed`` int8 (criterion 1/2/3, 4 = the reference criterion,
    0 = none) of the latest test; with ``params.guard`` also ``guard_trips`` int32, the
    worst-case guard's trips so far. ``state`` (from :func:`new_filter_state`) is
    updated in place for chunked use. With a ``workspace`` the outputs are views of its
    buffers (see :class:`Workspace`): the same values, without fresh pages.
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
    opts = variant_options(params)
    kernel = _filter_kernel_variants if params.variants_on else _filter_kernel
    kernel(steps.d_norm, steps.mag_heading, steps.d_yaw_gyro, norm, vertical,
                   float(params.th_gyro), float(params.th_norm), float(params.th_diff),
                   int(params.mean_size), int(params.period), float(params.alpha_max),
                   float(params.trust_step), params.heading == "absolute", bool(params.hold),
                   VARIANTS[variant], opts, st, ring,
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

    Variants (SPEC §10; 0 while off):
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
    none, the bias is taken from the first chunk (its first 2000 samples).
    """

    def __init__(self, params: FilterParams, calibration: Calibration | None = None,
                 variant: str = "thesis") -> None:
        if variant not in VARIANTS:
            raise ValueError(f"unknown variant {variant!r}")
        params.require_samples()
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
