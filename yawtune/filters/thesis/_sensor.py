"""Stage 1 of the thesis filter, compiled: per sample the calibrated field, its magnitude,
the tilt-compensated heading and the gyro's yaw rate, then sample to sample |ΔB|, the
unwrapped heading and ψ̇·dt (see :func:`yawtune.filters.thesis.sensor_steps`)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ...tilt import TILT_OFF, heading_from_horizontal, horizontal_field, tilt_terms, wrap180, yaw_rate_from_terms
from ._layout import _S1_B, _S1_PSI_RAW, _S1_PSI_UNWRAPPED, _S1_STARTED, _S1_T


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
    """Per sample, what only the variants read (design §10): |B| G of the calibrated field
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
