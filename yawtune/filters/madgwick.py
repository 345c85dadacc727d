"""Compiled replica of ahrs 0.4 ``Madgwick.updateMARG`` / ``updateIMU`` over a whole log.

ahrs is the reference (and stays the dependency): this loop performs its arithmetic in
its order, including the renormalisations its ``Quaternion`` constructor adds — the
state on entry to every update (twice when ``updateMARG`` falls back to ``updateIMU``),
the field as a pure quaternion before h = q ⊗ m ⊗ q*, and ``q + q̇·dt`` before the
explicit normalisation —, its zero-norm rules (gyro norm 0 → the normalised state is
returned unchanged; field norm 0 → ``updateIMU``; accelerometer norm 0 or objective
norm 0 → gyro integration only) and its gain (``self.gain``, used by both updates).

Not bit-identical: ahrs's norms go through numpy's BLAS ``dot`` and its gradient Jᵀf
through BLAS ``gemv``, whose summation order and FMA use depend on the CPU kernel
OpenBLAS picks (on the development machine ``dot`` is a chain of FMAs; the ``gemv``
order was not reproduced); this loop uses plain left-to-right sums. Measured max
difference to ahrs's own per-sample updates per quaternion component: 2.1e-15 on an
emulated quad_tools log, 6.7e-16 on a noisy ±80° tumble (tests/test_madgwick.py asserts
≤ 1e-12). On noise-free input the objective is zero to rounding and ahrs's normalised
gradient is rounding noise, so there any two implementations part (2.5e-4, measured).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _norm4(a, b, c, d):
    return math.sqrt(a * a + b * b + c * c + d * d)


@njit(cache=True, inline="always")
def _norm3(a, b, c):
    return math.sqrt(a * a + b * b + c * c)


@njit(cache=True, inline="always")
def _product(pw, px, py, pz, qw, qx, qy, qz):
    """ahrs ``Quaternion.product``: p ⊗ q, its terms in its order."""
    return (pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw)


@njit(cache=True)
def _update_imu(qw, qx, qy, qz, gx, gy, gz, ax, ay, az, gain, dt):
    n = _norm4(qw, qx, qy, qz)  # Quaternion(q): renormalised on entry
    qw, qx, qy, qz = qw / n, qx / n, qy / n, qz / n
    if _norm3(gx, gy, gz) == 0.0:
        return qw, qx, qy, qz
    dw, dx, dy, dz = _product(qw, qx, qy, qz, 0.0, gx, gy, gz)
    dw, dx, dy, dz = 0.5 * dw, 0.5 * dx, 0.5 * dy, 0.5 * dz
    a_norm = _norm3(ax, ay, az)
    if a_norm > 0.0:
        ax, ay, az = ax / a_norm, ay / a_norm, az / a_norm
        n = _norm4(qw, qx, qy, qz)
        w, x, y, z = qw / n, qx / n, qy / n, qz / n
        f0 = 2.0 * (x * z - w * y) - ax
        f1 = 2.0 * (w * x + y * z) - ay
        f2 = 2.0 * (0.5 - x * x - y * y) - az
        if _norm3(f0, f1, f2) > 0.0:
            # Jᵀf with J = [[-2y, 2z, -2w, 2x], [2x, 2w, 2z, 2y], [0, -4x, -4y, 0]]
            g0 = -2.0 * y * f0 + 2.0 * x * f1 + 0.0 * f2
            g1 = 2.0 * z * f0 + 2.0 * w * f1 + -4.0 * x * f2
            g2 = -2.0 * w * f0 + 2.0 * z * f1 + -4.0 * y * f2
            g3 = 2.0 * x * f0 + 2.0 * y * f1 + 0.0 * f2
            gn = _norm4(g0, g1, g2, g3)
            dw -= gain * (g0 / gn)
            dx -= gain * (g1 / gn)
            dy -= gain * (g2 / gn)
            dz -= gain * (g3 / gn)
    return _step(qw, qx, qy, qz, dw, dx, dy, dz, dt)


@njit(cache=True, inline="always")
def _step(qw, qx, qy, qz, dw, dx, dy, dz, dt):
    """q + q̇·dt through ahrs's ``Quaternion.__add__`` (normalises), then ``/= norm`` again."""
    w, x, y, z = qw + dw * dt, qx + dx * dt, qy + dy * dt, qz + dz * dt
    n = _norm4(w, x, y, z)
    w, x, y, z = w / n, x / n, y / n, z / n
    n = _norm4(w, x, y, z)
    return w / n, x / n, y / n, z / n


@njit(cache=True)
def _update_marg(qw, qx, qy, qz, gx, gy, gz, ax, ay, az, mx, my, mz, gain, dt):
    if _norm3(mx, my, mz) == 0.0:
        # ahrs normalises q once here and once more inside updateIMU
        n = _norm4(qw, qx, qy, qz)
        if _norm3(gx, gy, gz) == 0.0:
            return qw / n, qx / n, qy / n, qz / n
        return _update_imu(qw / n, qx / n, qy / n, qz / n, gx, gy, gz, ax, ay, az, gain, dt)
    n = _norm4(qw, qx, qy, qz)
    qw, qx, qy, qz = qw / n, qx / n, qy / n, qz / n
    if _norm3(gx, gy, gz) == 0.0:
        return qw, qx, qy, qz
    dw, dx, dy, dz = _product(qw, qx, qy, qz, 0.0, gx, gy, gz)
    dw, dx, dy, dz = 0.5 * dw, 0.5 * dx, 0.5 * dy, 0.5 * dz
    a_norm = _norm3(ax, ay, az)
    if a_norm > 0.0:
        ax, ay, az = ax / a_norm, ay / a_norm, az / a_norm
        m_norm = _norm3(mx, my, mz)
        mx, my, mz = mx / m_norm, my / m_norm, mz / m_norm
        # Quaternion([0, *m]) renormalises the field once more
        n = _norm4(0.0, mx, my, mz)
        pw, px, py, pz = 0.0 / n, mx / n, my / n, mz / n
        pw, px, py, pz = _product(pw, px, py, pz, qw, -qx, -qy, -qz)
        _, hx, hy, hz = _product(qw, qx, qy, qz, pw, px, py, pz)
        bx = math.sqrt(hx * hx + hy * hy)
        bz = hz
        n = _norm4(qw, qx, qy, qz)
        w, x, y, z = qw / n, qx / n, qy / n, qz / n
        f0 = 2.0 * (x * z - w * y) - ax
        f1 = 2.0 * (w * x + y * z) - ay
        f2 = 2.0 * (0.5 - x * x - y * y) - az
        f3 = 2.0 * bx * (0.5 - y * y - z * z) + 2.0 * bz * (x * z - w * y) - mx
        f4 = 2.0 * bx * (x * y - w * z) + 2.0 * bz * (w * x + y * z) - my
        f5 = 2.0 * bx * (w * y + x * z) + 2.0 * bz * (0.5 - x * x - y * y) - mz
        if math.sqrt(f0 * f0 + f1 * f1 + f2 * f2 + f3 * f3 + f4 * f4 + f5 * f5) > 0.0:
            # Jᵀf, J as in ahrs (6 × 4)
            g0 = (-2.0 * y * f0 + 2.0 * x * f1 + 0.0 * f2 + -2.0 * bz * y * f3
                  + (-2.0 * bx * z + 2.0 * bz * x) * f4 + 2.0 * bx * y * f5)
            g1 = (2.0 * z * f0 + 2.0 * w * f1 + -4.0 * x * f2 + 2.0 * bz * z * f3
                  + (2.0 * bx * y + 2.0 * bz * w) * f4 + (2.0 * bx * z - 4.0 * bz * x) * f5)
            g2 = (-2.0 * w * f0 + 2.0 * z * f1 + -4.0 * y * f2 + (-4.0 * bx * y - 2.0 * bz * w) * f3
                  + (2.0 * bx * x + 2.0 * bz * z) * f4 + (2.0 * bx * w - 4.0 * bz * y) * f5)
            g3 = (2.0 * x * f0 + 2.0 * y * f1 + 0.0 * f2 + (-4.0 * bx * z + 2.0 * bz * x) * f3
                  + (-2.0 * bx * w + 2.0 * bz * y) * f4 + 2.0 * bx * x * f5)
            gn = _norm4(g0, g1, g2, g3)
            dw -= gain * (g0 / gn)
            dx -= gain * (g1 / gn)
            dy -= gain * (g2 / gn)
            dz -= gain * (g3 / gn)
    return _step(qw, qx, qy, qz, dw, dx, dy, dz, dt)


@njit(cache=True)
def madgwick_marg(q0, gyr, acc, mag, gain, dt):
    """Run ahrs 0.4 ``Madgwick.updateMARG`` from ``q0`` over a log.

    q0 (4,) start orientation [w, x, y, z] (ahrs's earth frame), gyr (n, 3) rad/s,
    acc (n, 3) and mag (n, 3) any unit (normalised per sample), gain (ahrs ``self.gain``),
    dt s. Returns (n, 4): row 0 is ``q0`` as given, row i the update of row i − 1 with
    sample i — the loop of ahrs's ``Madgwick._compute_all``.
    """
    n = gyr.shape[0]
    q = np.empty((n, 4))
    q[0] = q0
    for i in range(1, n):
        q[i, 0], q[i, 1], q[i, 2], q[i, 3] = _update_marg(
            q[i - 1, 0], q[i - 1, 1], q[i - 1, 2], q[i - 1, 3], gyr[i, 0], gyr[i, 1], gyr[i, 2],
            acc[i, 0], acc[i, 1], acc[i, 2], mag[i, 0], mag[i, 1], mag[i, 2], gain, dt)
    return q
