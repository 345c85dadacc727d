"""The 6D path (design §6.1) on a noise-free synthetic rotation with pitch sweeps to ±85°,
and the quaternion helpers it rests on."""

import numpy as np
import pytest

from yawtune.attitude import (Q_ENU_TO_NED, Q_NWU_TO_NED, quat_about_z, quat_conj, quat_from_euler, quat_from_matrix,
                              quat_mul, quat_to_matrix, yaw_of)
from yawtune.calibration import Calibration
from yawtune.errors import YawtuneError
from yawtune.filters import run_filter
from yawtune.filters.params import FilterParams
from yawtune.log import log_from_arrays
from yawtune.replay import PreparedLog
from yawtune.tilt import rotation_body_to_ned, wrap

FIELD_NED = np.array([0.20, 0.0, 0.43])  # G, no declination: magnetic north = the truth's north


def synthetic_rotation(rate=200.0, duration=60.0, pitch_amp=85.0, roll_amp=0.0, yaw_amp=150.0):
    """Noise-free body rates, specific force and field of an analytic Euler trajectory.

    Returns t (n,) s, gyro (n, 3) deg/s, acc (n, 3) g, mag (n, 3) G and the true
    yaw, pitch, roll (n,) deg. Body rates from the Euler rates:
    p = Φ̇ − Ψ̇ sinΘ, q = Θ̇ cosΦ + Ψ̇ cosΘ sinΦ, r = −Θ̇ sinΦ + Ψ̇ cosΘ cosΦ.
    """
    t = np.arange(0.0, duration, 1.0 / rate)
    wy, wp, wr = 2 * np.pi / 20, 2 * np.pi / 13, 2 * np.pi / 17
    yaw, dyaw = yaw_amp * np.sin(wy * t), yaw_amp * wy * np.cos(wy * t)
    pitch, dpitch = pitch_amp * np.sin(wp * t), pitch_amp * wp * np.cos(wp * t)
    roll, droll = roll_amp * np.sin(wr * t), roll_amp * wr * np.cos(wr * t)
    ps, th, ph = np.radians(yaw), np.radians(pitch), np.radians(roll)
    dps, dth, dph = np.radians(dyaw), np.radians(dpitch), np.radians(droll)
    rates = np.stack([dph - dps * np.sin(th),
                      dth * np.cos(ph) + dps * np.cos(th) * np.sin(ph),
                      -dth * np.sin(ph) + dps * np.cos(th) * np.cos(ph)], axis=1)
    r_nb = rotation_body_to_ned(ps, th, ph)
    acc = np.einsum("nji,j->ni", r_nb, [0.0, 0.0, -1.0])
    mag = np.einsum("nji,j->ni", r_nb, FIELD_NED)
    return t, np.degrees(rates), acc, mag, yaw, pitch, roll


def synthetic_log(**kw):
    t, gyro, acc, mag, yaw, pitch, roll = synthetic_rotation(**kw)
    cols = {"t": t}
    for j, ax in enumerate("xyz"):
        cols.update({f"gyro_{ax}": gyro[:, j], f"acc_{ax}": acc[:, j], f"mag_{ax}": mag[:, j]})
    return log_from_arrays(**cols, truth_yaw=yaw, truth_pitch=pitch, truth_roll=roll)


@pytest.fixture(scope="module")
def pitched():
    log = synthetic_log()
    return log, PreparedLog(log, Calibration(gyro_bias=[0.0, 0.0, 0.0]))


def test_a_log_without_roll_pitch_takes_the_6d_path(pitched):
    log, p = pitched
    assert p.attitude == "vqf6d" and p.sixd is not None
    assert np.abs(log.array("truth_pitch")).max() > 84.9


def test_gyro_heading_has_no_jump_and_stays_on_the_truth_at_85_deg_pitch(pitched):
    log, p = pitched
    out = run_filter("gyro", p, FilterParams(heading="absolute"))
    yaw = out["heading_6d"]  # the kernel's gimbal-free heading (= the Euler yaw here: the roll stays 0)
    truth = log.array("truth_yaw")
    # measured 0.26°: the kernel's step ψ̇_i·(t_i − t_{i−1}) is a backward rectangle (≈0.24° at
    # 47°/s and 200 Hz), the rest is VQF's 6D tilt
    assert np.abs(wrap(yaw - truth)).max() < 0.5
    # no jump: no step larger than the fastest true turn allows in one sample (47°/s · 5 ms = 0.236°)
    assert np.abs(np.diff(yaw)).max() < 0.3
    # the Euler yaw of the composed orientation: no jump either; at 85° pitch VQF's 6D roll
    # error (≈1.1°) turns into yaw (measured max 0.85°, 0.40° below 80° pitch)
    assert np.abs(np.diff(out["yaw"])).max() < 0.3
    assert np.abs(wrap(out["yaw"] - truth)).max() < 1.0
    assert np.abs(wrap(out["yaw"] - truth)[np.abs(log.array("truth_pitch")) < 80]).max() < 0.5


def test_thesis_heading_equals_the_truth_on_the_6d_path(pitched):
    log, p = pitched
    truth = log.array("truth_yaw")
    # mean_size 1: the mean filter's lag (≈ half its length times the turn rate) would
    # otherwise be a property of the thesis filter, not of the 6D inputs
    out = run_filter("thesis", p, FilterParams(mean_size=1, heading="absolute"))
    assert np.abs(wrap(out["heading_6d"] - truth)).max() < 0.5  # measured 0.22°
    assert np.abs(wrap(out["yaw"] - truth)).max() < 1.0  # Euler yaw of the composed orientation, 0.88°
    assert out["passed"].any()  # the magnetometer was used, not only the gyro
    # the magnetic heading itself follows the truth at every pitch (measured 0.45° max)
    assert np.abs(wrap(p.steps("corrected").mag_heading - truth)).max() < 0.6


def test_composed_orientation_is_the_true_orientation(pitched):
    log, p = pitched
    out = run_filter("thesis", p, FilterParams(mean_size=1, heading="absolute"))
    q = p.orientation(out["heading_6d"])
    np.testing.assert_allclose(np.stack([out[f"quat_{c}"] for c in "wxyz"], axis=1), q)
    q_true = quat_from_euler(log.array("truth_yaw"), log.array("truth_pitch"), log.array("truth_roll"))
    err = quat_mul(q, quat_conj(q_true))
    total = np.degrees(2 * np.arccos(np.clip(np.abs(err[:, 0]), 0, 1)))
    assert total.max() < 1.5  # heading and VQF's 6D tilt (≈1° roll at 85° pitch) together


def test_logs_with_roll_pitch_keep_the_thesis_path():
    t, gyro, acc, mag, yaw, pitch, roll = synthetic_rotation(duration=5.0, pitch_amp=20.0, roll_amp=10.0)
    cols = {"t": t, "roll": roll, "pitch": pitch}
    for j, ax in enumerate("xyz"):
        cols.update({f"gyro_{ax}": gyro[:, j], f"acc_{ax}": acc[:, j], f"mag_{ax}": mag[:, j]})
    log = log_from_arrays(**cols)
    p = PreparedLog(log)
    assert p.attitude == "onboard" and p.sixd is None
    np.testing.assert_array_equal(p.roll, roll)
    forced = PreparedLog(log, attitude="vqf6d")
    assert forced.attitude == "vqf6d"


def test_attitude_choice_errors():
    log = log_from_arrays(t=[0.0, 0.01], gyro_z=[0.0, 0.0], mag_x=[0.2, 0.2], mag_y=[0.0, 0.0], mag_z=[0.4, 0.4])
    with pytest.raises(YawtuneError, match="needs accelerometer columns"):
        PreparedLog(log, attitude="vqf6d")
    with pytest.raises(YawtuneError, match="choose one of auto, onboard, vqf6d"):
        PreparedLog(log, attitude="6d")
    assert PreparedLog(log).attitude == "onboard"  # no accelerometer: level, as before
    one = log_from_arrays(t=[0.0], gyro_z=[0.0], mag_x=[0.2], mag_y=[0.0], mag_z=[0.4], acc_x=[0.0], acc_y=[0.0],
                          acc_z=[-1.0])
    assert PreparedLog(one).attitude == "onboard"  # one sample: no sample time for VQF
    with pytest.raises(YawtuneError, match="at least two samples"):
        PreparedLog(one, attitude="vqf6d")


def test_hard_iron_applies_on_the_6d_path(pitched):
    log, _ = pitched
    shift = np.array([0.05, -0.03, 0.02])
    data = log.data.copy()
    for j, ax in enumerate("xyz"):
        data[f"mag_{ax}"] += shift[j]
    from yawtune.log import Log

    shifted = Log(data, source="shifted")
    cal = Calibration(gyro_bias=[0.0, 0.0, 0.0], hard_iron=shift)
    a = PreparedLog(shifted, cal).steps("corrected").mag_heading
    b = PreparedLog(log, Calibration(gyro_bias=[0.0, 0.0, 0.0])).steps("corrected").mag_heading
    np.testing.assert_allclose(a, b, atol=1e-9)


def test_quaternion_frames():
    # ENU → NED: east (1, 0, 0) becomes (0, 1, 0), up becomes down
    r = quat_to_matrix(Q_ENU_TO_NED)[0]
    np.testing.assert_allclose(r, [[0, 1, 0], [1, 0, 0], [0, 0, -1]], atol=1e-15)
    np.testing.assert_allclose(quat_to_matrix(Q_NWU_TO_NED)[0], np.diag([1, -1, -1]), atol=1e-15)
    # Euler → quaternion → matrix is the DIN 9300 matrix; yaw comes back
    yaw, pitch, roll = np.array([30.0, -170.0]), np.array([20.0, 80.0]), np.array([-40.0, 5.0])
    q = quat_from_euler(yaw, pitch, roll)
    np.testing.assert_allclose(quat_to_matrix(q), rotation_body_to_ned(*np.radians([yaw, pitch, roll])), atol=1e-12)
    np.testing.assert_allclose(yaw_of(q), yaw, atol=1e-9)
    np.testing.assert_allclose(yaw_of(quat_about_z([90.0])), [90.0])
    np.testing.assert_allclose(quat_from_matrix(quat_to_matrix(q)), q, atol=1e-12)
