"""Tilt compensation of the magnetometer, the Euler yaw rate, and angle wrapping.

Frames (DIN 9300): body x forward, y right, z down; navigation north, east, down.
Yaw is positive clockwise seen from above. Angles are in degrees.

The scalar functions are compiled with numba and inlined into the filter kernel, so
the kernel and the array helpers below run the same arithmetic (one formula, one
implementation). Their trigonometry is :mod:`yawtune.trig`'s polynomials, so a sample's
numbers never depend on its neighbours, the chunk it came in, or the machine.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .trig import atan2, sincos

TILT_CORRECTED = 0
TILT_THESIS = 1
TILT_OFF = 2
TILT_CODES = {"corrected": TILT_CORRECTED, "thesis": TILT_THESIS, "off": TILT_OFF}

_D2R = math.pi / 180.0
_R2D = 180.0 / math.pi

@njit(cache=True, inline="always", error_model="numpy")
def wrap180(angle):
    """Wrap degrees to [-180, 180)."""
    return angle - 360.0 * math.floor((angle + 180.0) / 360.0)


@njit(cache=True, inline="always", error_model="numpy")
def horizontal_field(mx, my, mz, sphi, cphi, sth, cth, mode):
    """Project a body-frame field onto the horizontal plane; returns (X_h, Y_h).

    Takes the sines and cosines of roll Φ and pitch Θ, so one evaluation serves both
    this and the Euler yaw rate.

    ``mode`` TILT_CORRECTED: X_h = mx·cosΘ + my·sinΦ·sinΘ + mz·cosΦ·sinΘ,
    Y_h = my·cosΦ − mz·sinΦ (correct for the body frame above).
    **Erratum** ``mode`` TILT_THESIS: Glg. 16/17 as printed, X = mx·cosΦ + my·sinΘ·sinΦ − mz·cosΘ·sinΦ,
    Y = my·cosΘ + mz·sinΘ — roll and pitch exchanged (Caruso's symbols), kept to show
    the erratum's effect. ``mode`` TILT_OFF: the vector as is.
    """
    # all three are computed and one is selected: no branch inside a filter loop
    x_c = mx * cth + my * sphi * sth + mz * cphi * sth
    y_c = my * cphi - mz * sphi
    x_t = mx * cphi + my * sth * sphi - mz * cth * sphi
    y_t = my * cth + mz * sth
    xh = x_c if mode == TILT_CORRECTED else (x_t if mode == TILT_THESIS else mx)
    yh = y_c if mode == TILT_CORRECTED else (y_t if mode == TILT_THESIS else my)
    return xh, yh


@njit(cache=True, inline="always", error_model="numpy")
def tilt_terms(roll, pitch):
    """(sinΦ, cosΦ, sinΘ, cosΘ) of roll and pitch in degrees."""
    sphi, cphi = sincos(roll * _D2R)
    sth, cth = sincos(pitch * _D2R)
    return sphi, cphi, sth, cth


@njit(cache=True, inline="always", error_model="numpy")
def heading_from_horizontal(xh, yh):
    """Glg. 15 done with the quadrant-correct atan2: Ψ = atan2(−Y_h, X_h) in degrees."""
    return atan2(-yh, xh) * _R2D


@njit(cache=True, inline="always", error_model="numpy")
def yaw_rate_from_terms(q, r, sphi, cphi, cth):
    """Euler yaw rate (q·sinΦ + r·cosΦ)/cosΘ from body rates q (y), r (z)."""
    return (q * sphi + r * cphi) / cth


@njit(cache=True, error_model="numpy")
def _heading_array(mag, roll, pitch, mode):
    out = np.empty(mag.shape[0])
    for i in range(mag.shape[0]):
        sphi, cphi, sth, cth = tilt_terms(roll[i], pitch[i])
        xh, yh = horizontal_field(mag[i, 0], mag[i, 1], mag[i, 2], sphi, cphi, sth, cth, mode)
        out[i] = heading_from_horizontal(xh, yh)
    return out


@njit(cache=True, error_model="numpy")
def _yaw_rate_array(q, r, roll, pitch):
    out = np.empty(q.shape[0])
    for i in range(q.shape[0]):
        sphi, cphi, _, cth = tilt_terms(roll[i], pitch[i])
        out[i] = yaw_rate_from_terms(q[i], r[i], sphi, cphi, cth)
    return out


def _series(a, n):
    return np.ascontiguousarray(np.broadcast_to(np.asarray(a, dtype=np.float64), (n,)))


def tilt_compensated_heading(mag, roll, pitch, mode: str = "corrected") -> np.ndarray:
    """Heading (n,) deg of body-frame field ``mag`` (n, 3) G at ``roll``, ``pitch`` (n,) deg."""
    mag = np.ascontiguousarray(mag, dtype=np.float64).reshape(-1, 3)
    n = mag.shape[0]
    return _heading_array(mag, _series(roll, n), _series(pitch, n), TILT_CODES[mode])


def euler_yaw_rate(q, r, roll, pitch) -> np.ndarray:
    """dΨ/dt (n,) = (q·sinΦ + r·cosΦ)/cosΘ for body rates q (y), r (z); angles in deg."""
    q = np.atleast_1d(np.asarray(q, dtype=np.float64))
    n = q.shape[0]
    return _yaw_rate_array(np.ascontiguousarray(q), _series(r, n), _series(roll, n), _series(pitch, n))


def wrap(angle):
    """Wrap degrees to [-180, 180) (arrays or scalars)."""
    a = np.asarray(angle, dtype=np.float64)
    return a - 360.0 * np.floor((a + 180.0) / 360.0)


def unwrap(angle) -> np.ndarray:
    """Remove 360° jumps from a heading series (deg)."""
    return np.unwrap(np.asarray(angle, dtype=np.float64), period=360.0)


def tilt_from_accelerometer(acc) -> tuple[np.ndarray, np.ndarray]:
    """Static roll and pitch (deg) from specific force ``acc`` (n, 3) in g.

    At rest a level sensor reads (0, 0, −1 g) in the z-down body frame, so
    roll = atan2(−a_y, −a_z) and pitch = atan2(a_x, √(a_y² + a_z²)).
    """
    acc = np.asarray(acc, dtype=np.float64).reshape(-1, 3)
    roll = np.degrees(np.arctan2(-acc[:, 1], -acc[:, 2]))
    pitch = np.degrees(np.arctan2(acc[:, 0], np.hypot(acc[:, 1], acc[:, 2])))
    return roll, pitch


def body_field(yaw, pitch, roll, field_ned) -> np.ndarray:
    """Field seen in the body frame for Euler angles (deg, DIN 9300 order Ψ→Θ→Φ).

    ``field_ned`` (3,) or (n, 3) north, east, down; returns (n, 3). This is the
    forward model that the tilt compensation inverts; the emulator uses it too.
    """
    yaw, pitch, roll = (np.radians(np.atleast_1d(np.asarray(a, dtype=np.float64))) for a in (yaw, pitch, roll))
    f = np.broadcast_to(np.asarray(field_ned, dtype=np.float64), (max(yaw.size, pitch.size, roll.size), 3))
    r_nb = rotation_body_to_ned(yaw, pitch, roll)
    return np.einsum("nji,nj->ni", r_nb, f)


def rotation_body_to_ned(yaw, pitch, roll) -> np.ndarray:
    """Rotation matrices (n, 3, 3) from body to NED for Euler angles in radians."""
    yaw, pitch, roll = np.broadcast_arrays(np.atleast_1d(yaw), np.atleast_1d(pitch), np.atleast_1d(roll))
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    r = np.empty(yaw.shape + (3, 3))
    r[..., 0, 0] = cy * cp
    r[..., 0, 1] = cy * sp * sr - sy * cr
    r[..., 0, 2] = cy * sp * cr + sy * sr
    r[..., 1, 0] = sy * cp
    r[..., 1, 1] = sy * sp * sr + cy * cr
    r[..., 1, 2] = sy * sp * cr - cy * sr
    r[..., 2, 0] = -sp
    r[..., 2, 1] = cp * sr
    r[..., 2, 2] = cp * cr
    return r
