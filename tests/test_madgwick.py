"""The compiled Madgwick loop equals ahrs 0.4's own per-sample updates."""

import numpy as np
import pytest
from ahrs.filters import Madgwick
from test_attitude import synthetic_log

from yawtune.attitude import G_STD, Q_NWU_TO_NED, quat_conj, quat_mul, sample_time
from yawtune.calibration import Calibration
from yawtune.emulator import emulate
from yawtune.filters.madgwick import madgwick_marg
from yawtune.filters.peers import _inputs, quat_from_acc_mag, run_madgwick
from yawtune.log import log_from_arrays
from yawtune.replay import PreparedLog

# ahrs's norms and Jᵀf go through BLAS (dot, gemv) whose order/FMA use depends on the CPU
# kernel, so bit identity is not guaranteed; measured max difference on this machine 2.1e-15
TOL = 1e-12


def _ahrs_inputs(prepared, n):
    gyro, acc, mag = _inputs(prepared)
    gyr, accm, magu = np.radians(gyro[:n]), acc[:n] * G_STD, mag[:n] * 100.0
    q0 = quat_mul(quat_conj(Q_NWU_TO_NED), quat_from_acc_mag(acc[0], mag[0]))
    return q0, gyr, accm, magu, Madgwick(frequency=1.0 / sample_time(prepared.t))


def _ahrs_loop(f, q0, gyr, acc, mag):
    q = np.empty((len(gyr), 4))
    q[0] = q0
    for i in range(1, len(gyr)):
        q[i] = f.updateMARG(q[i - 1], gyr[i], acc[i], mag[i])
    return q


def _compare(prepared, n, edit=None):
    q0, gyr, acc, mag, f = _ahrs_inputs(prepared, n)
    if edit is not None:
        edit(gyr, acc, mag)
    want = _ahrs_loop(f, q0, gyr, acc, mag)
    got = madgwick_marg(q0, gyr, acc, mag, f.gain, f.Dt)
    return np.abs(got - want).max(), got, want


def _zero_samples(gyr, acc, mag):
    mag[500] = 0.0           # updateMARG falls back to updateIMU
    mag[501:520] = 0.0       # … for a stretch, so the IMU update's own arithmetic counts
    gyr[700] = 0.0           # gyro norm 0: the (renormalised) state is returned unchanged
    acc[900] = 0.0           # accelerometer norm 0: gyro integration only
    acc[910] = 0.0
    mag[910] = 0.0           # … in the IMU fallback too
    gyr[911] = 0.0
    mag[911] = 0.0


@pytest.fixture(scope="module")
def emulated():
    """An emulated quad log with motion (tool turns), 100 Hz, 4000 of its samples compared."""
    log = emulate("quad_tools", seed=5, duration=45)
    return PreparedLog(log)


@pytest.fixture(scope="module")
def tumble():
    """The ±80° tumble of test_peers with sensor noise added (gyro 0.1 deg/s, acc 0.005 g,
    field 0.002 G, σ). Noise-free, the objective f is zero to rounding, so ahrs's normalised
    gradient — and with it its output — is set by rounding alone: measured, the compiled
    loop and ahrs part by 2.5e-4 there within 130 samples, as two BLAS kernels would."""
    log = synthetic_log(pitch_amp=80.0, roll_amp=80.0)
    rng = np.random.default_rng(7)
    cols = {c: log.array(c) for c in log.columns}
    for axis in "xyz":
        cols[f"gyro_{axis}"] = cols[f"gyro_{axis}"] + rng.normal(0.0, 0.1, len(cols["t"]))
        cols[f"acc_{axis}"] = cols[f"acc_{axis}"] + rng.normal(0.0, 0.005, len(cols["t"]))
        cols[f"mag_{axis}"] = cols[f"mag_{axis}"] + rng.normal(0.0, 0.002, len(cols["t"]))
    return PreparedLog(log_from_arrays(**cols), Calibration(gyro_bias=[0.0, 0.0, 0.0]))


def test_gain_and_period_are_ahrs_defaults(emulated):
    f = _ahrs_inputs(emulated, 10)[-1]
    # built without a field array ahrs takes gain_imu (0.033), in updateMARG too
    assert f.gain == 0.033
    assert f.Dt == pytest.approx(sample_time(emulated.t), rel=1e-12)


def test_emulated_log_equals_ahrs(emulated):
    assert len(emulated.t) >= 4000
    diff, got, _ = _compare(emulated, 4000)
    assert np.ptp(np.unwrap(2 * np.arctan2(got[:, 3], got[:, 0]))) > 0.5  # it does turn
    assert diff <= TOL


def test_tumble_equals_ahrs(tumble):
    diff, _, _ = _compare(tumble, 4000)
    assert diff <= TOL


@pytest.mark.parametrize("which", ["emulated", "tumble"])
def test_zero_inputs_follow_ahrs(request, which):
    diff, got, want = _compare(request.getfixturevalue(which), 1200, _zero_samples)
    assert diff <= TOL
    # the zero-gyro sample returns the previous state (renormalised only)
    np.testing.assert_allclose(got[700], got[699], rtol=0, atol=1e-15)
    # the fallback matters: with the field kept, sample 500 would come out elsewhere
    q0, gyr, acc, mag, f = _ahrs_inputs(request.getfixturevalue(which), 501)
    marg = f.updateMARG(got[499], gyr[500], acc[500], mag[500])
    assert np.abs(marg - got[500]).max() > 1e-6


def test_run_madgwick_is_the_compiled_loop(emulated):
    q0, gyr, acc, mag, f = _ahrs_inputs(emulated, len(emulated.t))
    out = run_madgwick(emulated)
    q_ned = quat_mul(Q_NWU_TO_NED, madgwick_marg(q0, gyr, acc, mag, f.gain, f.Dt))
    q_ned /= np.linalg.norm(q_ned, axis=1)[:, None]
    np.testing.assert_array_equal(np.stack([out[k] for k in ("quat_w", "quat_x", "quat_y", "quat_z")], 1), q_ned)
