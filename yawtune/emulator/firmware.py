"""The emulated AQopter firmware: calibration, its own roll/pitch filter, and the yaw
filter of the thesis — the core's :class:`~yawtune.filters.thesis.ThesisFilter`, the
one implementation that replay also runs.

Per 10 ms sample (``SAMPLE_TIME 10``) the firmware reads gyro, accelerometer and
magnetometer, updates its attitude (roll/pitch) and runs ``calculate_mag_angle``; every
filter period it runs ``correct_yaw``. :meth:`Firmware.step` does exactly that for a
chunk of samples; the yaw filter's state carries over between chunks (the kernel is
chunk-invariant), so the emulator can interleave it with the vehicle's control loop.

The roll/pitch the yaw filter receives are those the log records (rounded to the
firmware's resolution *before* use), so a replay of the log sees bit-identical inputs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..calibration import BIAS_SAMPLES, Calibration, gyro_bias, hard_iron_minmax
from ..filters.params import FilterParams
from ..filters.thesis import ThesisFilter
from ..log import MODE_FAILED, MODE_NOT_READY, MODE_PASSED
from ._params import P

_D2R = math.pi / 180.0
_R2D = 180.0 / math.pi

# Resolution of the onboard outputs in the telemetry (yaw_unfiltered, yaw_filtered,
# winkel_z_mag): 1e-7 deg, far below any physical effect and below the 1e-6 deg replay
# tolerance; keeps the CSV short.
OUTPUT_DECIMALS = 7


@dataclass(frozen=True)
class AttitudeFilter:
    """The firmware's roll/pitch estimate: a complementary filter of the gyro's Euler
    rates and the accelerometer's static tilt (the thesis does not describe it; it says
    the roll/pitch drift and feed the tilt compensation, §5.4.2, §6.2)."""

    tau: float = P(2.0, "s", "assumption: time constant of the accelerometer correction")
    decimals: int = P(6, "deg decimals", "assumption: roll/pitch are handed on rounded to 1e-6 deg, about "
                                         "the float32 resolution of the AVR32 firmware")


@njit(cache=True)
def _attitude_kernel(gyro, acc, bias, dt, k, state, out_roll, out_pitch):
    phi = state[0]
    th = state[1]
    for i in range(gyro.shape[0]):
        p = gyro[i, 0] - bias[0]
        q = gyro[i, 1] - bias[1]
        r = gyro[i, 2] - bias[2]
        sp = math.sin(phi * _D2R)
        cp = math.cos(phi * _D2R)
        tt = math.tan(th * _D2R)
        dphi = p + (q * sp + r * cp) * tt
        dth = q * cp - r * sp
        phi += dphi * dt
        th += dth * dt
        ax = acc[i, 0]
        ay = acc[i, 1]
        az = acc[i, 2]
        phi_a = math.atan2(-ay, -az) * _R2D
        th_a = math.atan2(ax, math.sqrt(ay * ay + az * az)) * _R2D
        d = phi_a - phi
        d -= 360.0 * math.floor((d + 180.0) / 360.0)
        phi += k * d
        th += k * (th_a - th)
        out_roll[i] = phi
        out_pitch[i] = th
    state[0] = phi
    state[1] = th


def acc_tilt(acc) -> tuple[float, float]:
    """Static (roll, pitch) deg of a mean specific force ``acc`` (3,) g."""
    ax, ay, az = (float(v) for v in acc)
    return math.degrees(math.atan2(-ay, -az)), math.degrees(math.atan2(ax, math.hypot(ay, az)))


def calibrate(gyro_at_rest: np.ndarray, mag_tumble: np.ndarray) -> Calibration:
    """The firmware's calibration: gyro bias = mean of the first 2000 samples at rest
    (``BIAS_SAMPLES``, §2.5.2), hard iron = (max + min)/2 per axis over a calibration
    rotation (§2.5.1 with the erratum of Glg. 14 corrected); no soft-iron correction.

    gyro_at_rest (≥2000, 3) dps readings; mag_tumble (m, 3) G readings."""
    return Calibration(gyro_bias=gyro_bias(gyro_at_rest, BIAS_SAMPLES), hard_iron=hard_iron_minmax(mag_tumble),
                       soft_iron=np.eye(3))


def filter_mode(passed, failed) -> np.ndarray:
    """The "Modi" trace (n,): 2 latest test passed, 1 latest test failed, 0 not ready."""
    passed = np.asarray(passed, dtype=bool)
    failed = np.asarray(failed)
    return np.where(passed, float(MODE_PASSED), np.where(failed > 0, float(MODE_FAILED), float(MODE_NOT_READY)))


class Firmware:
    """Attitude filter plus the thesis yaw filter, run chunk by chunk.

    params       the yaw filter's parameters (a thesis preset)
    calibration  the firmware's calibration (gyro bias known before the log starts)
    attitude     the roll/pitch filter
    acc_start    (3,) g mean accelerometer reading during the calibration (initial tilt)
    dt           s, the sample time
    """

    def __init__(self, params: FilterParams, calibration: Calibration, attitude: AttitudeFilter,
                 acc_start, dt: float) -> None:
        if calibration.gyro_bias is None:
            raise ValueError("the firmware calibrates its gyro bias before the log starts")
        self.params = params
        self.calibration = calibration
        self.attitude = attitude
        self.dt = dt
        # the firmware runs samples; a set in seconds is converted at its sample rate 1/dt
        self.yaw_filter = ThesisFilter(params.at_rate(1.0 / dt), calibration)
        self._bias = np.asarray(calibration.gyro_bias, dtype=np.float64)
        self.k_attitude = dt / attitude.tau  # the accelerometer's weight per sample
        self.attitude_state = np.array(acc_tilt(acc_start), dtype=np.float64)  # (roll, pitch) deg

    def step(self, t, gyro, mag, acc) -> dict[str, np.ndarray]:
        """One chunk: t (n,) s, gyro (n, 3) dps, mag (n, 3) G, acc (n, 3) g readings.

        Returns (n,) arrays: ``roll``, ``pitch`` deg (the firmware's, as handed to the yaw
        filter and logged) and the yaw filter's outputs (``yaw``, ``yaw_gyro``,
        ``mag_angle``, ``trust``, ``passed``, ``failed``, …, see ThesisFilter.update)."""
        n = len(t)
        roll = np.empty(n)
        pitch = np.empty(n)
        _attitude_kernel(gyro, acc, self._bias, self.dt, self.k_attitude, self.attitude_state, roll, pitch)
        roll = np.round(roll, self.attitude.decimals)
        pitch = np.round(pitch, self.attitude.decimals)
        out = self.yaw_filter.update(t, gyro, mag, roll, pitch)
        out["roll"] = roll
        out["pitch"] = pitch
        return out
