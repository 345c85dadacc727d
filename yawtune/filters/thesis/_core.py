"""Stage 2 of the thesis filter, compiled: :func:`_filter_core` (mean filter, status,
correct_yaw, and the variants of design §10) and the three kernels it is inlined into. The
inlined functions are defined before the kernels that use them."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ...tilt import wrap180
from ._layout import (FAILED_DIFF, FAILED_GYRO, FAILED_NONE, FAILED_NORM, FAILED_REF, OPT_BIAS, OPT_BIAS_GAIN,
                      OPT_BIAS_MAX, OPT_BLEND_TC, OPT_DT_TAU, OPT_GATE, OPT_GUARD, OPT_GUARD_RATE, OPT_LAG,
                      OPT_MEAN_RESET, OPT_REF, OPT_REF_GAIN, OPT_REF_TIMEOUT, OPT_SUM_SIGNED, OPT_TH_REF_DIP,
                      OPT_TH_REF_NORM, OPT_TRUST_MAG, VARIANT_CONCEPT1, VARIANT_REJECT, _ALPHA, _BIAS, _COUNT,
                      _COUNTDOWN, _ENTERED, _FAILED, _FIRST_DONE, _GUARD_HIT, _GUARD_TRIPS, _GYRO_SUM, _NORM_PREV,
                      _OFFSET, _PASSED, _POS, _PSI, _PSI_HELD, _PSI_MAG_PREV, _REF_DIP, _REF_FAILS, _REF_NORM,
                      _REF_SET, _STARTED, _SUM, _SUM_DB, _SUM_DPSI, _SUM_NORM, _SUM_VERT, _TRUST, _YAW_GYRO)


@njit(cache=True, inline="always")
def any_variant_on(opts):
    """A switch of ``opts`` (:func:`variant_options`) is on."""
    return (opts[OPT_BIAS] != 0.0 or opts[OPT_LAG] != 0.0 or opts[OPT_GUARD] != 0.0 or opts[OPT_REF] != 0.0
            or opts[OPT_MEAN_RESET] != 0.0 or opts[OPT_TRUST_MAG] != 0.0 or opts[OPT_SUM_SIGNED] != 0.0
            or opts[OPT_BLEND_TC] != 0.0)


@njit(cache=True, inline="always", error_model="numpy")
def _filter_core(db, psi_raw, dpsi, norm, vert, th_gyro, th_norm, th_diff, mean_size, period, alpha_max,
                 trust_step, absolute, hold, variant, opts, st, ring,
                 o_yaw, o_yaw_gyro, o_mag, o_offset, o_alpha, o_trust, o_ready, o_passed, o_failed, o_guard,
                 store_all, variants):
    """The filter stage, once for every kernel. Inlined into each caller with
    ``store_all`` and ``variants`` constants there, so the branches on them are compiled
    out: with ``variants`` False every variant's code is gone and the loop is the plain
    filter's (its speed included), and ``opts`` is not read.

    ``opts`` (:data:`N_OPTS`,) switches the variants of design §10 on (see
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
    # the time-constant blend: Ψ moves every sample, Glg. 18 is not applied
    use_tc = variants and opts[OPT_BLEND_TC] != 0.0
    dt_tau = opts[OPT_DT_TAU] if variants else 0.0
    use_gate = variants and opts[OPT_GATE] != 0.0
    psi_held = st[_PSI_HELD] if variants else 0.0
    guard_hit = variants and st[_GUARD_HIT] != 0.0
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
            if use_tc:
                psi_held = psi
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
        if use_tc:
            # Ψ ← Ψ + Δψ_gyro − b/period + w·(dt/τ)·wrap180(Ψ_mag_raw + offset − Ψ): the pull
            # towards the raw heading (the blend is its own low-pass), taken on the previous Ψ;
            # from the first correction on (the offset is set there), and with the gate only
            # while the latest test passed (w = 1, else 0)
            pull = 0.0
            if first_done and (passed or not use_gate):
                pull = dt_tau * wrap180(x + offset - psi)
                if use_guard:
                    # the guard's bound per period, spread over its samples
                    bound = guard_rate / period
                    if pull > bound:
                        pull = bound
                        guard_hit = True
                    elif pull < -bound:
                        pull = -bound
                        guard_hit = True
            psi += (dpsi[k] - bias / period) + pull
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
                if use_tc:
                    # Ψ has taken the period's gyro steps already; the offset stays from now on
                    if absolute:
                        psi = pm
                    offset = psi - pm
                else:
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
            if use_tc:
                # the blend corrected every sample; the test only gates it (and trains b)
                if guard_hit:
                    guard_trips += 1
                    guard_hit = False
                psi_held = psi
            if ok:
                if not use_tc:
                    psi = pm + offset if variant == VARIANT_CONCEPT1 else \
                        alpha * predicted + (1.0 - alpha) * (pm + offset)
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
                if not use_tc:
                    # (the blend keeps its offset: it pulls towards the start's magnetic frame)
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
        if use_tc:
            # the blend's Ψ has every sample's step; hold: Ψ at the last correction, as the thesis's
            o_yaw[k] = psi_held if hold else psi
        else:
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
    if variants:
        st[_PSI_HELD] = psi_held
        st[_GUARD_HIT] = 1.0 if guard_hit else 0.0


@njit(cache=True, error_model="numpy")
def _filter_kernel(db, psi_raw, dpsi, norm, vert, th_gyro, th_norm, th_diff, mean_size, period, alpha_max,
                   trust_step, absolute, hold, variant, opts, st, ring,
                   o_yaw, o_yaw_gyro, o_mag, o_offset, o_alpha, o_trust, o_ready, o_passed, o_failed, o_guard):
    """Stage 2 over (n,) sensor steps into the ten (n,) outputs (see :func:`filter_steps`),
    the plain filter of design §3: ``opts`` is not read (every variant off)."""
    _filter_core(db, psi_raw, dpsi, norm, vert, th_gyro, th_norm, th_diff, mean_size, period, alpha_max,
                 trust_step, absolute, hold, variant, opts, st, ring, o_yaw, o_yaw_gyro, o_mag, o_offset, o_alpha,
                 o_trust, o_ready, o_passed, o_failed, o_guard, True, False)


@njit(cache=True, error_model="numpy")
def _filter_kernel_variants(db, psi_raw, dpsi, norm, vert, th_gyro, th_norm, th_diff, mean_size, period,
                            alpha_max, trust_step, absolute, hold, variant, opts, st, ring, o_yaw, o_yaw_gyro,
                            o_mag, o_offset, o_alpha, o_trust, o_ready, o_passed, o_failed, o_guard):
    """:func:`_filter_kernel` with the variants of ``opts`` (design §10): the same core."""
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

