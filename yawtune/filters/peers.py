"""Peer orientation filters from their own packages, behind yawtune's filter interface.

Each takes a :class:`yawtune.replay.PreparedLog` (body x forward, y right, z down; gyro
deg/s, accelerometer g as specific force — a level body reads (0, 0, −1) —, field G)
and returns per-sample (n,) arrays: ``yaw`` deg (continuous, clockwise from magnetic
north), ``ready`` and the full orientation body → NED as ``quat_w``, ``quat_x``,
``quat_y``, ``quat_z`` (:func:`orientation_of` stacks them to (n, 4)).

Inputs: the gyro is bias-corrected with the log's calibration (the same bias the
thesis filters subtract), the field is hard- and soft-iron corrected; each peer's own
bias estimation stays on where it has one.

Frame conventions, and how each one is converted (quaternions [w, x, y, z], body → earth):

``vqf``       VQF 2.x (Laidig & Seel 2023), defaults, 9D, online ``updateBatch``. Any
              right-handed sensor frame; the earth frame is ENU (x east, y magnetic north,
              z up). Units rad/s, m/s², the field in any unit (µT given).
              q_NED = q(ENU→NED) ⊗ q_ENU, q(ENU→NED) = [0, √½, √½, 0].
``fusion``    x-io Fusion (imufusion 1.3), ``CONVENTION_NED``: earth north, east, down;
              gyro deg/s, accelerometer g, field any unit; its quaternion is body → NED
              as is. Its NED convention takes the accelerometer as gravity, not specific
              force (a level sensor reads +1 g on z: ``get_gravity()`` is (0, 0, 1) there;
              given yawtune's (0, 0, −1) it converges upside down at any tilt, measured),
              so it is given −acc. Settings: gain 0.5, gyroscope range 2000 deg/s, acceleration
              rejection 10°, magnetic rejection 10°, rejection timeout (the recovery
              trigger period of Fusion < 1.3) 5 s — in seconds in 1.3 (measured: a
              timeout of 1 s ignores a rotated field for 200 samples at 200 Hz).
``madgwick``  ahrs 0.4 ``Madgwick`` MARG updates (gain 0.033: built without a field array,
              ahrs takes its ``gain_imu`` default, not ``gain_marg`` 0.041), run by the
              compiled replica in :mod:`yawtune.filters.madgwick`, started from its own
              accelerometer/magnetometer orientation of the first sample. Its earth
              frame is north, west, up (gravity reference (0, 0, 1), field (b_x, 0, b_z);
              its ``ecompass(frame='NED')`` start is that frame too); gyro rad/s,
              accelerometer and field normalised (any unit).
              q_NED = q(NWU→NED) ⊗ q_NWU, q(NWU→NED) = [0, 1, 0, 0].
"""

from __future__ import annotations

import numpy as np

from ..geometry import (G_STD, Q_ENU_TO_NED, Q_NWU_TO_NED, quat_conj, quat_from_matrix, quat_mul, quat_normalise,
                        sample_time, yaw_of)
from ..errors import YawtuneError

PEERS = ("vqf", "fusion", "madgwick")
QUAT_OUTPUTS = ("quat_w", "quat_x", "quat_y", "quat_z")

FUSION_GAIN = 0.5
FUSION_GYRO_RANGE = 2000.0  # deg/s
FUSION_ACC_REJECTION = 10.0  # deg
FUSION_MAG_REJECTION = 10.0  # deg
FUSION_REJECTION_TIMEOUT = 5.0  # s


def orientation_of(outputs: dict[str, np.ndarray]) -> np.ndarray:
    """(n, 4) body → NED quaternion of a peer's outputs."""
    return np.stack([outputs[k] for k in QUAT_OUTPUTS], axis=1)


def _outputs(q_ned: np.ndarray, ready: np.ndarray | None = None) -> dict[str, np.ndarray]:
    q = quat_normalise(q_ned)
    out = {"yaw": np.unwrap(yaw_of(q), period=360.0),
           "ready": np.ones(len(q), dtype=bool) if ready is None else ready}
    out.update({k: np.ascontiguousarray(q[:, j]) for j, k in enumerate(QUAT_OUTPUTS)})
    return out


def _inputs(prepared) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(gyro deg/s, acc g, field G), each (n, 3) C-contiguous, calibrated."""
    if prepared.acc is None:
        raise YawtuneError(f"{prepared.log.source}: the peer filters need accelerometer columns acc_x, acc_y, acc_z")
    cal = prepared.calibration
    gyro = np.ascontiguousarray(prepared.gyro - prepared.bias)
    mag = np.ascontiguousarray((prepared.mag - cal.hard_iron) @ cal.soft_iron.T)
    return gyro, np.ascontiguousarray(prepared.acc, dtype=np.float64), mag


def run_vqf(prepared) -> dict[str, np.ndarray]:
    from vqf import VQF

    gyro, acc, mag = _inputs(prepared)
    out = VQF(sample_time(prepared.t)).updateBatch(np.ascontiguousarray(np.radians(gyro)),
                                                    np.ascontiguousarray(acc * G_STD),
                                                    np.ascontiguousarray(mag * 100.0))
    return _outputs(quat_mul(Q_ENU_TO_NED, out["quat9D"]))


def run_fusion(prepared) -> dict[str, np.ndarray]:
    import imufusion

    gyro, acc, mag = _inputs(prepared)
    ahrs = imufusion.Ahrs()
    ahrs.set_settings(imufusion.AhrsSettings(
        sample_rate=1.0 / sample_time(prepared.t), convention=imufusion.CONVENTION_NED, gain=FUSION_GAIN,
        gyroscope_range=FUSION_GYRO_RANGE, acceleration_rejection=FUSION_ACC_REJECTION,
        magnetic_rejection=FUSION_MAG_REJECTION, rejection_timeout=FUSION_REJECTION_TIMEOUT))
    gravity = np.ascontiguousarray(-acc)
    n = len(gyro)
    q = np.empty((n, 4))
    startup = np.empty(n, dtype=bool)
    for i in range(n):
        ahrs.update(gyro[i], gravity[i], mag[i])
        q[i] = ahrs.get_quaternion()
        startup[i] = ahrs.get_flags().startup
    return _outputs(q, ready=~startup)


def quat_from_acc_mag(acc: np.ndarray, mag: np.ndarray) -> np.ndarray:
    """Orientation body → NED (4,) of one sample from specific force ``acc`` (3,) and
    field ``mag`` (3,) in the body frame (TRIAD: down = −a, east = down × m, north = east × down)."""
    down = -np.asarray(acc, dtype=np.float64) / np.linalg.norm(acc)
    east = np.cross(down, mag)
    east /= np.linalg.norm(east)
    north = np.cross(east, down)
    return quat_from_matrix(np.stack([north, east, down])[None])[0]


def run_madgwick(prepared) -> dict[str, np.ndarray]:
    from ahrs.filters import Madgwick

    from .._aot import compiled  # the ahead-of-time build when installed
    from .madgwick import madgwick_marg

    gyro, acc, mag = _inputs(prepared)
    gyr, accm, magu = np.radians(gyro), acc * G_STD, mag * 100.0
    # the ahrs object only supplies its gain and sample period; the per-sample updates run
    # in the compiled replica of its updateMARG (a Python call per sample took 3.7 s per
    # 30 000 samples)
    f = Madgwick(frequency=1.0 / sample_time(prepared.t))
    # Madgwick(gyr=…, mag=…) would start from ahrs's ecompass, whose matrix → quaternion
    # step returns the identity for 180° rotations — exactly a level body x-fwd/z-down in
    # its north-west-up frame; so the same loop is run from a TRIAD start
    q0 = quat_mul(quat_conj(Q_NWU_TO_NED), quat_from_acc_mag(acc[0], mag[0]))
    q = compiled(madgwick_marg)(np.ascontiguousarray(q0, dtype=np.float64), gyr, accm, magu, float(f.gain), float(f.Dt))
    return _outputs(quat_mul(Q_NWU_TO_NED, q))


RUNNERS = {"vqf": run_vqf, "fusion": run_fusion, "madgwick": run_madgwick}


def run_peer(name: str, prepared) -> dict[str, np.ndarray]:
    return RUNNERS[name](prepared)
