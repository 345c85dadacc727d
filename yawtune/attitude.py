"""Orientation for logs without roll/pitch: the 6D path (design §6.1), and quaternion helpers.

Quaternions are [w, x, y, z] (Hamilton), shape (n, 4), and map body to earth
coordinates: v_earth = q ⊗ v_body ⊗ q*. yawtune's frames (design §1): body x forward,
y right, z down; earth north, east, down; heading clockwise seen from above.

The 6D path
-----------
A log without roll/pitch columns (a BROAD trial, a bare IMU recording) gets its
orientation from VQF's 6D estimate (gyro + accelerometer, no magnetometer; Laidig &
Seel 2023). **Decision:** the *online* ``VQF.updateBatch`` (causal, what a flight
computer could run, and what the BROAD benchmark's anchor figures use), not ``offlineVQF``
(which would let the tilt at a sample depend on later samples). VQF's 6D earth frame is
z up with an arbitrary, gyro-defined heading; it is turned into z down by a 180°
rotation about x. Call that orientation R_i (body → 6D earth frame, z down), ω_i the
bias-corrected body rate (deg/s) and m_i = S·(m_raw,i − h) the calibrated field (G).
The thesis kernel then gets these gimbal-free inputs (a :class:`SensorSteps`):

* gyro step            ΔG_i = (R_i·ω_i)_z · (t_i − t_{i−1})        deg, 0 for i = 0
  (the vertical component of the angular rate; unlike the Euler rate
  (q·sinΦ + r·cosΦ)/cosΘ it has no 1/cosΘ, so nothing breaks near ±90° pitch);
  the gyro heading is G_i = Σ_{k≤i} ΔG_k.
* magnetic heading     Ψ_mag,i = G_i + δ_i,   δ_i = c − η_i (unwrapped)
  with η_i = atan2((R_i·m_i)_y, (R_i·m_i)_x), the azimuth of magnetic north in the 6D
  frame, and c = the 6D heading of the body at the first sample (Euler yaw of R_0),
  the constant that aligns G with the 6D heading at the start. A drift of the 6D
  frame's heading moves G and η alike, so it cancels in Ψ_mag.
* field change         |B_i − B_{i−1}| with B_i = |m_i|, exactly as the thesis path.

The filter's heading Ψ (any of the yaw-only filters) is composed with the 6D
orientation into a full orientation, body → NED:

    q_i = q_z(Ψ_i − G_i − c) ⊗ R_i,      q_z(a) = [cos(a/2), 0, 0, sin(a/2)]

(the rotation about the vertical that takes the 6D frame to north: for a perfect
heading Ψ_i − G_i − c = −η_i). Full-orientation metrics (the BROAD benchmark) apply to it.

The ``tilt`` parameter (corrected / thesis formula / off) belongs to the Euler path; the
6D path has no tilt formula and ignores it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .calibration import Calibration
from .filters.thesis import SensorSteps, log_sample_time
from .geometry import (G_STD, Q_ENU_TO_NED, Q_NWU_TO_NED, Q_ZUP_TO_ZDOWN, euler_from_matrix,  # noqa: F401
                       euler_of, heading_of_rotation, quat_about_z, quat_conj, quat_from_matrix, quat_mul,
                       quat_normalise, quat_to_matrix, sample_time, yaw_of)

ATTITUDE_CHOICES = ("auto", "onboard", "vqf6d")


def quat_from_euler(yaw, pitch, roll) -> np.ndarray:
    """(n, 4) body → NED for Euler angles (n,) deg in the DIN 9300 order Ψ → Θ → Φ."""
    from .tilt import rotation_body_to_ned

    return quat_from_matrix(rotation_body_to_ned(np.radians(yaw), np.radians(pitch), np.radians(roll)))


# -- the 6D path -----------------------------------------------------------------------
def vqf6d(t, gyro, acc) -> np.ndarray:
    """VQF's online 6D orientation (defaults), body → 6D earth frame with z **down**.

    t (n,) s; gyro (n, 3) deg/s body (bias-corrected or not: VQF estimates its own bias
    too); acc (n, 3) g specific force (a level body reads (0, 0, −1)). Returns (n, 4).
    """
    from vqf import VQF

    gyr = np.ascontiguousarray(np.radians(np.asarray(gyro, dtype=np.float64).reshape(-1, 3)))
    accm = np.ascontiguousarray(np.asarray(acc, dtype=np.float64).reshape(-1, 3) * G_STD)
    out = VQF(sample_time(t)).updateBatch(gyr, accm)
    return quat_mul(Q_ZUP_TO_ZDOWN, out["quat6D"])


@dataclass
class SixD:
    """The 6D orientation of a log and what the yaw filters need of it.

    quat          (n, 4)  body → 6D earth frame (z down), [w, x, y, z]
    gyro_heading  (n,) deg  G, the running sum of the gyro steps (0 at the first sample)
    heading0      deg     c, the 6D heading of the body at the first sample
    steps         the kernel's inputs (gyro step, magnetic heading G + δ, |ΔB|)
    """

    quat: np.ndarray
    gyro_heading: np.ndarray
    heading0: float
    steps: SensorSteps

    def roll_pitch(self) -> tuple[np.ndarray, np.ndarray]:
        """Roll and pitch (n,) deg of the 6D orientation (Euler, for display only)."""
        _, pitch, roll = euler_of(self.quat)
        return roll, pitch

    def euler_offset(self) -> np.ndarray:
        """(n,) deg: the Euler yaw of the 6D orientation minus G + c. The Euler yaw of the
        composition q_z(Ψ − G − c) ⊗ R is exactly Ψ + this offset (a turn about the
        vertical adds to the Euler yaw), so a reference given as an Euler yaw is turned into
        the kernel's gimbal-free heading by subtracting it."""
        return yaw_of(self.quat) - self.gyro_heading - self.heading0

    def heading_reference(self, q_true: np.ndarray) -> np.ndarray:
        """The reference R (n,) deg of the kernel's heading Ψ for a full-orientation truth
        ``q_true`` (n, 4) body → NED (NaN rows stay NaN): the benchmark's heading error of
        the composition, heading(q_z(Ψ − G − c) ⊗ R₆ ⊗ q_true⁻¹), is exactly wrap(Ψ − R)
        with R = G + c − heading(R₆ ⊗ q_true⁻¹) (:func:`~yawtune.geometry.heading_of_rotation`:
        a turn about the vertical adds to the heading)."""
        finite = np.all(np.isfinite(q_true), axis=1)
        q_err = quat_mul(self.quat, quat_conj(np.where(finite[:, None], q_true, 1.0)))
        ref = self.gyro_heading + self.heading0 - heading_of_rotation(q_err)
        ref[~finite] = np.nan
        return ref

    def compose(self, heading) -> np.ndarray:
        """Full orientation (n, 4) body → NED from a filter's heading ``heading`` (n,) deg:
        q_z(Ψ − G − c) ⊗ R."""
        turn = np.asarray(heading, dtype=np.float64) - self.gyro_heading - self.heading0
        return quat_normalise(quat_mul(quat_about_z(turn), self.quat))


def sixd_inputs(t, gyro, acc, mag, bias, calibration: Calibration, quat: np.ndarray | None = None) -> SixD:
    """The 6D path's inputs of the thesis kernel (see the module docstring).

    t (n,) s; gyro (n, 3) deg/s raw; acc (n, 3) g; mag (n, 3) G raw; bias (3,) deg/s;
    ``calibration`` gives hard and soft iron. ``quat`` (n, 4) body → z-down earth, when
    an orientation is already known (else VQF 6D on the bias-corrected gyro).
    """
    t = np.asarray(t, dtype=np.float64)
    n = t.shape[0]
    rate = np.asarray(gyro, dtype=np.float64).reshape(n, 3) - np.asarray(bias, dtype=np.float64)
    m = (np.asarray(mag, dtype=np.float64).reshape(n, 3) - calibration.hard_iron) @ calibration.soft_iron.T
    q = vqf6d(t, rate, acc) if quat is None else quat_normalise(np.asarray(quat, dtype=np.float64).reshape(n, 4))
    r = quat_to_matrix(q)
    vertical_rate = np.einsum("nj,nj->n", r[:, 2, :], rate)  # (R·ω)_z, deg/s
    d_yaw = np.zeros(n)
    d_yaw[1:] = vertical_rate[1:] * np.diff(t)
    g = np.cumsum(d_yaw)
    m_earth = np.einsum("nij,nj->ni", r, m)
    north = np.unwrap(np.degrees(np.arctan2(m_earth[:, 1], m_earth[:, 0])), period=360.0)  # η
    c = float(yaw_of(q[:1])[0])
    # start the magnetic heading in [−180, 180), as the Euler path's does
    north += (c - north[0]) - (((c - north[0]) + 180.0) % 360.0 - 180.0)
    b = np.linalg.norm(m, axis=1)
    d_norm = np.zeros(n)
    d_norm[1:] = np.abs(np.diff(b))
    steps = SensorSteps(np.ascontiguousarray(d_norm), np.ascontiguousarray(g + (c - north)),
                        np.ascontiguousarray(d_yaw), np.ascontiguousarray(b),
                        np.ascontiguousarray(m_earth[:, 2]),  # |B| and (R·m)_z: the reference criterion
                        sample_time=log_sample_time(t))  # dt of the time-constant blend
    return SixD(q, g, c, steps)


def truth_orientation(log) -> np.ndarray | None:
    """The log's ground-truth orientation (n, 4) body → NED, NaN rows kept: the truth
    quaternion (``truth_qw`` … ``truth_qz``: a BROAD trial's optical truth, or a PX4 ULog's
    onboard estimate, a reference rather than truth), else the Euler truth
    ``truth_yaw``, ``truth_pitch``, ``truth_roll``; None when the truth is a yaw alone (or
    there is none)."""
    if log.has("truth_qw", "truth_qx", "truth_qy", "truth_qz"):
        # BROAD's sensor (z up) → ENU turned into body → NED there; any other log's (a CSV
        # mapping, a PX4 ULog's vehicle_attitude) canonical already, checked and normalised
        from .io.broad import truth_quaternion

        return truth_quaternion(log)
    if log.has("truth_yaw", "truth_pitch", "truth_roll"):
        yaw, pitch, roll = (log.array(c) for c in ("truth_yaw", "truth_pitch", "truth_roll"))
        finite = np.isfinite(yaw) & np.isfinite(pitch) & np.isfinite(roll)
        q = np.full((len(yaw), 4), np.nan)
        if finite.any():
            q[finite] = quat_from_euler(yaw[finite], pitch[finite], roll[finite])
        return q
    return None
