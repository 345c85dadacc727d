"""Quaternions, rotation matrices, Euler angles and the frame constants (design §1).

Quaternions are [w, x, y, z] (Hamilton), shape (n, 4) or (4,), and map body to earth
coordinates: v_earth = q ⊗ v_body ⊗ q*. yawtune's frames: body x forward, y right,
z down; earth north, east, down; heading clockwise seen from above. This module imports
nothing of yawtune but its error type, so every layer (importers, filters, scoring) can use it.
"""

from __future__ import annotations

import numpy as np

G_STD = 9.80665  # m/s² per g (standard gravity)

# frame changes, as rotation quaternions (v_to = q ⊗ v_from ⊗ q*)
Q_ZUP_TO_ZDOWN = np.array([0.0, 1.0, 0.0, 0.0])  # 180° about x: (x, y, z) → (x, −y, −z); also NWU → NED
Q_NWU_TO_NED = Q_ZUP_TO_ZDOWN
Q_ENU_TO_NED = np.array([0.0, np.sqrt(0.5), np.sqrt(0.5), 0.0])  # 180° about (1, 1, 0)/√2: (E, N, U) → (N, E, D)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b of (n, 4) or (4,) quaternions [w, x, y, z] (broadcast)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                     w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], axis=-1)


def quat_conj(q: np.ndarray) -> np.ndarray:
    """Conjugate (= inverse of a unit quaternion), (n, 4) or (4,)."""
    return np.asarray(q, dtype=np.float64) * np.array([1.0, -1.0, -1.0, -1.0])


def quat_normalise(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_about_z(angle_deg) -> np.ndarray:
    """(n, 4) rotations about the earth z axis by ``angle_deg`` (n,) deg."""
    half = np.radians(np.asarray(angle_deg, dtype=np.float64)) / 2.0
    z = np.zeros_like(half)
    return np.stack([np.cos(half), z, z, np.sin(half)], axis=-1)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(n, 4) [w, x, y, z] → (n, 3, 3) rotation matrices (normalised first)."""
    q = np.atleast_2d(np.asarray(q, dtype=np.float64))
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    r = np.empty((len(q), 3, 3))
    r[:, 0, 0] = 1 - 2 * (y * y + z * z)
    r[:, 0, 1] = 2 * (x * y - w * z)
    r[:, 0, 2] = 2 * (x * z + w * y)
    r[:, 1, 0] = 2 * (x * y + w * z)
    r[:, 1, 1] = 1 - 2 * (x * x + z * z)
    r[:, 1, 2] = 2 * (y * z - w * x)
    r[:, 2, 0] = 2 * (x * z - w * y)
    r[:, 2, 1] = 2 * (y * z + w * x)
    r[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def euler_from_matrix(r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(yaw, pitch, roll) deg, DIN 9300 order, of body → NED matrices (n, 3, 3)."""
    yaw = np.degrees(np.arctan2(r[:, 1, 0], r[:, 0, 0]))
    pitch = np.degrees(-np.arcsin(np.clip(r[:, 2, 0], -1.0, 1.0)))
    roll = np.degrees(np.arctan2(r[:, 2, 1], r[:, 2, 2]))
    return yaw, pitch, roll


def heading_of_rotation(q: np.ndarray) -> np.ndarray:
    """The heading (n,) deg in [−180, 180) of rotations ``q`` (n, 4) about the vertical:
    2·atan2(z, w), wrapped. For an orientation error q_est ⊗ q_true⁻¹ this is the signed
    earth-frame heading error of the BROAD benchmark (its magnitude 2·atan(|z/w|)), which no
    tilt leaks into; a turn R_z(a) applied to it adds exactly ``a``."""
    q = np.asarray(q, dtype=np.float64)
    h = np.degrees(2.0 * np.arctan2(q[..., 3], q[..., 0]))
    return h - 360.0 * np.floor((h + 180.0) / 360.0)


def quat_from_matrix(r: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotation matrices → (n, 4) unit quaternions with w ≥ 0 (Shepperd's method)."""
    r = np.asarray(r, dtype=np.float64).reshape(-1, 3, 3)
    tr = np.trace(r, axis1=1, axis2=2)
    cand = np.stack([tr, r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]], axis=1)
    k = np.argmax(cand, axis=1)
    q = np.empty((len(r), 4))
    for case in range(4):
        s = k == case
        if not s.any():
            continue
        m = r[s]
        if case == 0:
            t = np.sqrt(1.0 + tr[s]) * 2
            q[s] = np.stack([t / 4, (m[:, 2, 1] - m[:, 1, 2]) / t, (m[:, 0, 2] - m[:, 2, 0]) / t,
                             (m[:, 1, 0] - m[:, 0, 1]) / t], axis=1)
        elif case == 1:
            t = np.sqrt(1.0 + m[:, 0, 0] - m[:, 1, 1] - m[:, 2, 2]) * 2
            q[s] = np.stack([(m[:, 2, 1] - m[:, 1, 2]) / t, t / 4, (m[:, 0, 1] + m[:, 1, 0]) / t,
                             (m[:, 0, 2] + m[:, 2, 0]) / t], axis=1)
        elif case == 2:
            t = np.sqrt(1.0 + m[:, 1, 1] - m[:, 0, 0] - m[:, 2, 2]) * 2
            q[s] = np.stack([(m[:, 0, 2] - m[:, 2, 0]) / t, (m[:, 0, 1] + m[:, 1, 0]) / t, t / 4,
                             (m[:, 1, 2] + m[:, 2, 1]) / t], axis=1)
        else:
            t = np.sqrt(1.0 + m[:, 2, 2] - m[:, 0, 0] - m[:, 1, 1]) * 2
            q[s] = np.stack([(m[:, 1, 0] - m[:, 0, 1]) / t, (m[:, 0, 2] + m[:, 2, 0]) / t,
                             (m[:, 1, 2] + m[:, 2, 1]) / t, t / 4], axis=1)
    return q * np.where(q[:, :1] < 0, -1.0, 1.0)


def yaw_of(q: np.ndarray) -> np.ndarray:
    """Euler yaw (n,) deg in (−180, 180] of body → z-down-earth quaternions (n, 4)."""
    w, x, y, z = np.moveaxis(np.atleast_2d(q), -1, 0)
    return np.degrees(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def euler_of(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(yaw, pitch, roll) (n,) deg, DIN 9300 order, of body → z-down-earth quaternions (n, 4)."""
    return euler_from_matrix(quat_to_matrix(q))


def sample_time(t: np.ndarray) -> float:
    """VQF needs one sample time: the median step of ``t`` (n,) s."""
    t = np.asarray(t, dtype=np.float64)
    if t.size < 2:
        from .errors import YawtuneError

        raise YawtuneError("the 6D attitude needs at least two samples")
    return float(np.median(np.diff(t)))


def sample_rate(t: np.ndarray) -> float:
    """Hz: 1 / :func:`sample_time` of ``t`` (n,) s, to 9 significant digits — the rate the
    timestamps mean. A 100 Hz log's median step, 0.009999999999999787 s as its float
    timestamps subtract, is 100 Hz, not 100.00000000000213 Hz; a rate given to more
    digits than that no clock of a log holds. A set in seconds is converted at this rate
    (:meth:`yawtune.filters.params.FilterParams.for_times`), so at 100 Hz exactly as given."""
    dt = sample_time(t)
    if not dt > 0:
        from .errors import YawtuneError

        raise YawtuneError(f"the log's median sample step is {dt:g} s: its times do not increase, so it has no "
                           "sample rate")
    return float(f"{1.0 / dt:.9g}")
