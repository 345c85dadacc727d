"""``dcm``: the Pololu MinIMU-9 AHRS (thesis §2.8.1, design §3) behind the common interface.

The Pololu firmware (github pololu/minimu-9-ahrs-arduino, after Premerlani & Bizard's
DCM) keeps a direction cosine matrix R (body → earth, z down) and per 50 Hz loop:

1. ``Matrix_update``: R ← R·(I + [ω×]·Δt) with ω = gyro − bias + Ω_I + Ω_P (rad/s);
2. ``Normalize``: re-orthogonalise the rows x, y (each takes half of their dot product
   from the other), z = x × y, each row scaled by ½(3 − |row|²);
3. ``Drift_correction``: roll/pitch error e_rp = a × R[2] (a = the gravity direction
   the accelerometer sees, weighted by w = clamp(1 − 2·|1 − |a||, 0, 1) in g);
   yaw error e_c = R00·sin(H) − R10·cos(H) (H = the latest magnetic heading), applied
   about the earth's vertical, e_y = R[2]·e_c;
   Ω_P = Kp_RP·w·e_rp + Kp_Y·e_y, Ω_I += Ki_RP·w·e_rp + Ki_Y·e_y;
4. ``Euler_angles``: yaw = atan2(R10, R00), pitch = −asin(R20), roll = atan2(R21, R22).

The compass is read every 6th loop (``counter > 5``, ≈8.3 Hz): scaled per axis to the
min/max range, tilt compensated with the DCM's *own* roll and pitch,
H = atan2(−Y_h, X_h). Gains: Kp_ROLLPITCH 0.02, Ki_ROLLPITCH 0.00002, Kp_YAW 1.2,
Ki_YAW 0.00002 (rad/s per rad). There is no disturbance detection: with Kp_YAW 1.2 the
heading follows the magnetometer with a time constant of ≈0.8 s, disturbed or not.

How a log is fed to a 50 Hz loop (**Decision**, documented because a log rarely runs
at 50 Hz): the loop instants are τ_k = t_0 + k·20 ms; each loop reads the newest log
sample at or before τ_k (the Arduino also reads whatever the sensor registers hold —
a zero-order hold, no averaging; from a 100 Hz log that is every other sample, so the
gyro noise between them is not integrated, as on the board) and integrates over the
real loop interval Δt = τ_k − τ_{k−1}. Each log sample gets the output of the newest
loop at or before its time (held), so ``yaw`` is (n,) on the log's grid.

Where yawtune departs from the sketch (**Decision**): the gyro bias is the log's
calibration (yawtune's 2000-sample mean, as for every other filter) instead of the
sketch's 32 readings, and the matrix starts converged — roll/pitch from the
accelerometer (or the log's attitude) at the first sample and yaw from the first
magnetic heading (mean of the first 0.5 s) — because with Kp_ROLLPITCH 0.02 the sketch's identity start takes
minutes to level. The min/max scaling is ``(m − centre)/range`` per axis: the centre
is the calibration's hard iron ((max + min)/2, Glg. 14 corrected) and the relative
ranges are the diagonal of its soft-iron matrix (identity after a min/max calibration,
so equal ranges; an overall scale does not change a heading). A calibration with a full
soft-iron matrix (an ellipsoid fit, design §5/§10) is applied whole before the loop
(m = S·(raw − h)), with centre 0 and equal ranges, so its off-diagonal terms count too.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .._aot import compiled
from ..geometry import quat_about_z, quat_from_matrix, quat_mul
from ..log import ACC
from .params import FilterParams
from .peers import QUAT_OUTPUTS

KP_ROLLPITCH = 0.02
KI_ROLLPITCH = 0.00002
KP_YAW = 1.2
KI_YAW = 0.00002
LOOP_DT = 0.02     # s: the sketch's main loop runs at 50 Hz
COMPASS_EVERY = 6  # loops: ``if (counter > 5)`` — the compass is read on every 6th loop

_D2R = math.pi / 180.0
_R2D = 180.0 / math.pi


@njit(cache=True)
def _compass_heading(mx, my, mz, r):
    """Magnetic heading (rad) of the scaled field with the DCM's roll and pitch."""
    pitch = -math.asin(max(-1.0, min(1.0, r[2, 0])))
    roll = math.atan2(r[2, 1], r[2, 2])
    cr = math.cos(roll)
    sr = math.sin(roll)
    cp = math.cos(pitch)
    sp = math.sin(pitch)
    xh = mx * cp + my * sr * sp + mz * cr * sp
    yh = my * cr - mz * sr
    return math.atan2(-yh, xh)


@njit(cache=True)
def _dcm_kernel(t, loop_t, gyro, acc, mag, bias, centre, scale, r, kp_rp, ki_rp, kp_y, ki_y, every,
                out_yaw, out_ready, out_r):
    """The 50 Hz loop over a log.

    t (n,) s log times; loop_t (m,) s loop instants; gyro (n, 3) deg/s raw; acc (n, 3)
    g specific force; mag (n, 3) G raw; bias, centre (3,) deg/s, G; scale (3,) 1/range;
    r (3, 3) initial DCM (updated in place). Writes out_yaw (n,) rad (wrapped, the
    newest loop's), out_ready (n,) bool (a compass reading has entered) and out_r
    (n, 3, 3) the newest loop's DCM (body → NED)."""
    n = t.shape[0]
    m = loop_t.shape[0]
    omega_i = np.zeros(3)
    omega_p = np.zeros(3)
    tmp = np.zeros((3, 3))
    w = np.zeros(3)
    j = 0          # newest log sample at or before the loop instant
    i_out = 0      # next log sample to receive an output
    counter = 0
    have_heading = False
    heading = math.atan2(r[1, 0], r[0, 0])
    yaw = heading
    prev = loop_t[0] if m > 0 else 0.0
    # samples before the first loop get the initial state
    while i_out < n and (m == 0 or t[i_out] < loop_t[0] - 1e-9):
        out_yaw[i_out] = yaw
        out_ready[i_out] = False
        out_r[i_out] = r
        i_out += 1
    for k in range(m):
        tau = loop_t[k]
        while j + 1 < n and t[j + 1] <= tau + 1e-9:  # a sample at the loop instant is read (float grid)
            j += 1
        dt = tau - prev if k > 0 else 0.0
        prev = tau
        counter += 1
        if counter >= every:
            counter = 0
            mx = (mag[j, 0] - centre[0]) * scale[0]
            my = (mag[j, 1] - centre[1]) * scale[1]
            mz = (mag[j, 2] - centre[2]) * scale[2]
            heading = _compass_heading(mx, my, mz, r)
            have_heading = True
        # Matrix_update
        for a in range(3):
            w[a] = (gyro[j, a] - bias[a]) * _D2R + omega_i[a] + omega_p[a]
        wx = w[0] * dt
        wy = w[1] * dt
        wz = w[2] * dt
        for a in range(3):
            r0 = r[a, 0]
            r1 = r[a, 1]
            r2 = r[a, 2]
            tmp[a, 0] = r0 + (r1 * wz - r2 * wy)
            tmp[a, 1] = r1 + (-r0 * wz + r2 * wx)
            tmp[a, 2] = r2 + (r0 * wy - r1 * wx)
        # Normalize (eq. 19–21 of Premerlani & Bizard)
        err = -0.5 * (tmp[0, 0] * tmp[1, 0] + tmp[0, 1] * tmp[1, 1] + tmp[0, 2] * tmp[1, 2])
        for a in range(3):
            r[0, a] = tmp[0, a] + err * tmp[1, a]
            r[1, a] = tmp[1, a] + err * tmp[0, a]
        r[2, 0] = r[0, 1] * r[1, 2] - r[0, 2] * r[1, 1]
        r[2, 1] = r[0, 2] * r[1, 0] - r[0, 0] * r[1, 2]
        r[2, 2] = r[0, 0] * r[1, 1] - r[0, 1] * r[1, 0]
        for row in range(3):
            s = 0.5 * (3.0 - (r[row, 0] ** 2 + r[row, 1] ** 2 + r[row, 2] ** 2))
            for a in range(3):
                r[row, a] *= s
        # Drift_correction; the accelerometer vector the sketch uses points along gravity
        gx = -acc[j, 0]
        gy = -acc[j, 1]
        gz = -acc[j, 2]
        amag = math.sqrt(gx * gx + gy * gy + gz * gz)
        aw = min(1.0, max(0.0, 1.0 - 2.0 * abs(1.0 - amag)))
        erp0 = gy * r[2, 2] - gz * r[2, 1]
        erp1 = gz * r[2, 0] - gx * r[2, 2]
        erp2 = gx * r[2, 1] - gy * r[2, 0]
        ec = r[0, 0] * math.sin(heading) - r[1, 0] * math.cos(heading) if have_heading else 0.0
        for a in range(3):
            erp = erp0 if a == 0 else (erp1 if a == 1 else erp2)
            ey = r[2, a] * ec
            omega_p[a] = kp_rp * aw * erp + kp_y * ey
            omega_i[a] += ki_rp * aw * erp + ki_y * ey
        yaw = math.atan2(r[1, 0], r[0, 0])
        next_t = loop_t[k + 1] if k + 1 < m else math.inf
        while i_out < n and t[i_out] < next_t - 1e-9:
            out_yaw[i_out] = yaw
            out_ready[i_out] = have_heading
            out_r[i_out] = r
            i_out += 1


def _initial_dcm(roll_deg: float, pitch_deg: float, yaw_deg: float) -> np.ndarray:
    from ..tilt import rotation_body_to_ned

    return np.ascontiguousarray(rotation_body_to_ned(math.radians(yaw_deg), math.radians(pitch_deg),
                                                     math.radians(roll_deg))[0])


def dcm_filter(prepared, params: FilterParams) -> dict[str, np.ndarray]:
    """Run the DCM over a :class:`yawtune.replay.PreparedLog`.

    Returns ``yaw`` (n,) deg, continuous (relative to the start unless
    ``params.heading == 'absolute'``), ``ready`` (n,) bool (from the first compass
    reading), ``mag_angle`` (n,) deg, the tilt-compensated heading it is pulled to
    (the log's own roll/pitch; for plots), and the DCM's own attitude: ``roll``,
    ``pitch`` (n,) deg (its Euler angles) and ``quat_w``…``quat_z`` (n,) the matrix as
    a quaternion body → NED (turned about the vertical like ``yaw`` when relative), as
    the peers give theirs — so the benchmark scores the DCM's tilt, not the 6D one.
    Only ``params.heading`` is used: the DCM has no thresholds."""
    log = prepared.log
    t = np.ascontiguousarray(prepared.t, dtype=np.float64)
    n = t.shape[0]
    gyro = np.ascontiguousarray(prepared.gyro, dtype=np.float64)
    mag = np.ascontiguousarray(prepared.mag, dtype=np.float64)
    if log.has(*ACC):
        acc = np.ascontiguousarray(log.vector(ACC), dtype=np.float64)
    else:
        # no accelerometer: the gravity the logged attitude implies (level if none)
        r, p = np.radians(prepared.roll), np.radians(prepared.pitch)
        acc = np.ascontiguousarray(np.column_stack([np.sin(p), -np.cos(p) * np.sin(r), -np.cos(p) * np.cos(r)]))
    cal = prepared.calibration
    soft = np.asarray(cal.soft_iron, dtype=np.float64)
    if np.count_nonzero(soft - np.diag(np.diag(soft))):
        # an ellipsoid's soft iron couples the axes: apply it whole, no per-axis scaling left
        mag = np.ascontiguousarray((mag - cal.hard_iron) @ soft.T)
        centre = np.zeros(3)
        scale = np.ones(3)
    else:
        centre = np.ascontiguousarray(cal.hard_iron, dtype=np.float64)
        diag = np.abs(np.diag(soft))
        scale = np.ascontiguousarray(np.where(diag > 0, diag, 1.0), dtype=np.float64)
    bias = np.ascontiguousarray(prepared.bias, dtype=np.float64)
    steps = prepared.steps("corrected")
    # the start heading: the mean magnetic heading of the first 0.5 s (one raw sample has ≈1° noise)
    h0 = float(np.mean(steps.mag_heading[: max(1, int(np.searchsorted(t, t[0] + 0.5)))])) if n else 0.0
    r0 = _initial_dcm(float(prepared.roll[0]) if n else 0.0, float(prepared.pitch[0]) if n else 0.0, h0)
    loop_t = t[0] + LOOP_DT * np.arange(int(np.floor((t[-1] - t[0]) / LOOP_DT + 1e-9)) + 1) if n else np.zeros(0)
    yaw = np.empty(n)
    ready = np.empty(n, dtype=np.bool_)
    dcm = np.empty((n, 3, 3))
    compiled(_dcm_kernel)(t, loop_t, gyro, acc, mag, bias, centre, scale, r0, KP_ROLLPITCH, KI_ROLLPITCH, KP_YAW,
                KI_YAW, COMPASS_EVERY, yaw, ready, dcm)
    yaw_deg = np.unwrap(yaw, period=2 * math.pi) * _R2D
    out = {"yaw": yaw_deg, "ready": ready, "mag_angle": steps.mag_heading.copy()}
    # the DCM's own attitude: its Euler roll/pitch (the sketch's Euler_angles) and the
    # matrix itself as a quaternion, which the benchmark scores without the Euler detour
    out["pitch"] = np.degrees(-np.arcsin(np.clip(dcm[:, 2, 0], -1.0, 1.0)))
    out["roll"] = np.degrees(np.arctan2(dcm[:, 2, 1], dcm[:, 2, 2]))
    q = quat_from_matrix(dcm) if n else np.zeros((0, 4))
    if params.heading != "absolute" and n:
        # a relative heading turns the whole orientation about the vertical, so that the
        # quaternion and ``yaw`` tell the same story
        q = quat_mul(quat_about_z(np.full(n, -yaw_deg[0])), q)
        out["yaw"] = yaw_deg - yaw_deg[0]
    out.update({k: np.ascontiguousarray(q[:, j]) for j, k in enumerate(QUAT_OUTPUTS)})
    return out
