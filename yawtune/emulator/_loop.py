"""The emulator's control loop compiled: vehicle, firmware and yaw control, period by period.

With yaw control on, the vehicle's next filter period depends on the firmware's estimate at
the end of this one, so the log is emulated in chunks of one filter period (10 samples).
Driven from Python, a chunk cost about 100 µs of argument handling around 17 µs of
compiled work, 80 % of a 300 s quadrocopter log's emulation. Here the same kernels (the
physics step, the attitude filter, the core's sensor and filter kernels: the one filter
implementation that replay runs too) are called from one compiled loop, on the same
numbers in the same order, so the log is bit for bit the one the chunked Python loop made.

Imported on the first emulation (numba is loaded then, not when scenarios are listed).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._aot import compiled
from ..filters.thesis import VARIANTS, log_sample_time, new_filter_state, new_sensor_state, variant_options
from ..filters.thesis._core import _filter_kernel, _filter_kernel_variants
from ..filters.thesis._sensor import _field_kernel, _sensor_kernel
from ..tilt import TILT_CODES
from .firmware import _attitude_kernel
from .vehicle import _compiled_advance

_advance = _compiled_advance()

# which of the firmware's yaws the controller holds (set as the plant's estimate per period)
ESTIMATE_NONE, ESTIMATE_FILTERED, ESTIMATE_UNFILTERED = 0, 1, 2


@njit(cache=True)
def _run(n, chunk, estimate, advance_args, plant_state, out_gyro, out_mag, t, acc, bias, dt, k_att, att_state,
         decimals_scale, hard, soft, tilt_code, sensor_state, with_fields, with_variants, filter_args, db, psi, dpsi,
         norm, vert, roll, pitch, yaw, yaw_gyro, mag_angle, offset, alpha, trust, ready, passed, failed, guard):
    for i0 in range(0, n, chunk):
        i1 = min(n, i0 + chunk)
        m = i1 - i0
        _advance(i0, i1, *advance_args)
        gyro_c = out_gyro[i0:i1]
        _attitude_kernel(gyro_c, acc[i0:i1], bias, dt, k_att, att_state, roll[i0:i1], pitch[i0:i1])
        # np.round(x, decimals) is rint(x·10^d)/10^d: the firmware hands them on rounded
        for i in range(i0, i1):
            roll[i] = np.rint(roll[i] * decimals_scale) / decimals_scale
            pitch[i] = np.rint(pitch[i] * decimals_scale) / decimals_scale
        gyro3 = np.ascontiguousarray(gyro_c.T)
        mag3 = np.ascontiguousarray(out_mag[i0:i1].T)
        _sensor_kernel(t[i0:i1], gyro3, mag3, roll[i0:i1], pitch[i0:i1], bias, hard, soft, tilt_code,
                       sensor_state, db[:m], psi[:m], dpsi[:m])
        nm = norm[:m] if with_fields else norm[:0]
        vm = vert[:m] if with_fields else vert[:0]
        if with_fields:
            _field_kernel(mag3, roll[i0:i1], pitch[i0:i1], hard, soft, tilt_code, nm, vm)
        g = guard[i0:i1] if with_variants else guard[:0]
        if with_variants:
            _filter_kernel_variants(db[:m], psi[:m], dpsi[:m], nm, vm, *filter_args, yaw[i0:i1],
                                    yaw_gyro[i0:i1], mag_angle[i0:i1], offset[i0:i1], alpha[i0:i1],
                                    trust[i0:i1], ready[i0:i1], passed[i0:i1], failed[i0:i1], g)
        else:
            _filter_kernel(db[:m], psi[:m], dpsi[:m], nm, vm, *filter_args, yaw[i0:i1], yaw_gyro[i0:i1],
                           mag_angle[i0:i1], offset[i0:i1], alpha[i0:i1], trust[i0:i1], ready[i0:i1],
                           passed[i0:i1], failed[i0:i1], g)
        if estimate == ESTIMATE_FILTERED:
            plant_state[2] = yaw[i1 - 1]
        elif estimate == ESTIMATE_UNFILTERED:
            plant_state[2] = yaw_gyro[i1 - 1]



def run_loop(plant, firmware, t: np.ndarray, acc: np.ndarray, chunk: int, estimate: int) -> dict[str, np.ndarray]:
    """The firmware on the plant's readings over the whole log, ``chunk`` samples at a time,
    the controller told the firmware's yaw (``estimate``: ESTIMATE_*) after each chunk.

    t (n,) s, acc (n, 3) g; the plant's ``out_gyro``/``out_mag``/``out_psi`` are filled.
    Returns (n,) arrays as :meth:`Firmware.step` does for one chunk: ``roll``, ``pitch``
    deg and the yaw filter's outputs."""
    n = t.shape[0]
    flt = firmware.yaw_filter
    p = flt.params
    p.require_samples()
    cal = flt.calibration
    bias = np.asarray(cal.gyro_bias, dtype=np.float64)
    # the sample time ThesisFilter.update takes: from the first chunk (two samples at least;
    # a first chunk of one sample does not read it)
    dt_log = log_sample_time(t[:max(chunk, 2)])
    options = variant_options(p, dt_log if dt_log is not None else 1.0)
    st, ring = new_filter_state(p)
    with_fields = bool(p.ref_criterion or p.sum_db == "signed")
    with_variants = bool(p.variants_on)
    filter_args = (float(p.th_gyro), float(p.th_norm), float(p.th_diff), int(p.mean_size), int(p.period),
                   float(p.alpha_max), float(p.trust_step), p.heading == "absolute", bool(p.hold),
                   VARIANTS[flt.variant], options, st, ring)
    out = {name: np.empty(n) for name in ("roll", "pitch", "yaw", "yaw_gyro", "mag_angle", "offset", "alpha",
                                          "trust")}
    out["ready"] = np.empty(n, np.bool_)
    out["passed"] = np.empty(n, np.bool_)
    out["failed"] = np.empty(n, np.int8)
    guard = np.empty(n if with_variants else 0, np.int32)
    scratch = max(1, min(chunk, n))
    db, psi, dpsi = np.empty(scratch), np.empty(scratch), np.empty(scratch)
    norm, vert = (np.empty(scratch), np.empty(scratch)) if with_fields else (np.empty(0), np.empty(0))
    # compiled(): its ahead-of-time build when installed (yawtune._aot)
    compiled(_run)(n, chunk, estimate, plant.advance_args(float(bias[2])), plant.state, plant.out_gyro, plant.out_mag,
         np.ascontiguousarray(t, dtype=np.float64), acc, bias, firmware.dt, firmware.k_attitude,
         firmware.attitude_state, 10.0 ** firmware.attitude.decimals, cal.hard_iron, cal.soft_iron,
         TILT_CODES[p.tilt], new_sensor_state(), with_fields, with_variants, filter_args, db, psi, dpsi, norm, vert,
         out["roll"], out["pitch"], out["yaw"], out["yaw_gyro"], out["mag_angle"], out["offset"], out["alpha"],
         out["trust"], out["ready"], out["passed"], out["failed"], guard)
    if p.guard:
        out["guard_trips"] = guard
    return out
