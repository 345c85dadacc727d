import numpy as np
import pytest

from yawtune.tilt import body_field, euler_yaw_rate, tilt_compensated_heading, tilt_from_accelerometer, wrap

FIELD = (0.202, 0.0, 0.442)  # Würzburg, G: north, east, down


def random_attitudes(n=5000, seed=3, limit=60.0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-180, 180, n), rng.uniform(-limit, limit, n), rng.uniform(-limit, limit, n)


def test_corrected_tilt_compensation_returns_true_heading():
    yaw, pitch, roll = random_attitudes()
    mag = body_field(yaw, pitch, roll, FIELD)
    heading = tilt_compensated_heading(mag, roll, pitch, "corrected")
    assert np.max(np.abs(wrap(heading - yaw))) < 1e-9


def test_thesis_formula_is_wrong_when_roll_differs_from_pitch():
    yaw, pitch, roll = random_attitudes()
    mag = body_field(yaw, pitch, roll, FIELD)
    err = np.abs(wrap(tilt_compensated_heading(mag, roll, pitch, "thesis") - yaw))
    # Glg. 16/17 as printed: errors of tens of degrees within ±60° tilt
    assert np.max(err) > 60.0
    assert np.median(err) > 5.0
    # at 20° roll and 0° pitch the printed formula is already far off
    e20 = abs(wrap(tilt_compensated_heading(body_field(30.0, 0.0, 20.0, FIELD), 20.0, 0.0, "thesis")[0] - 30.0))
    assert e20 > 10.0
    # level: both agree exactly with the true heading
    lvl = body_field(yaw, 0.0, 0.0, FIELD)
    assert np.max(np.abs(wrap(tilt_compensated_heading(lvl, 0.0, 0.0, "thesis") - yaw))) < 1e-9


def test_uncompensated_heading_errs_under_tilt():
    mag = body_field(0.0, 20.0, 0.0, FIELD)
    assert abs(tilt_compensated_heading(mag, 20.0, 0.0, "off")[0]) < 1e-9  # pitch alone keeps Y_h = 0
    mag = body_field(0.0, 0.0, 20.0, FIELD)
    assert abs(tilt_compensated_heading(mag, 20.0, 0.0, "off")[0]) > 30.0


def test_euler_yaw_rate():
    # level: the body z rate is the yaw rate
    assert euler_yaw_rate(0.0, 10.0, 0.0, 0.0)[0] == pytest.approx(10.0)
    # rolled 90°: the body y axis points down, so q turns the heading
    assert euler_yaw_rate(10.0, 0.0, 90.0, 0.0)[0] == pytest.approx(10.0)
    # pitched 60°: r/cos60 = 2r
    assert euler_yaw_rate(0.0, 10.0, 0.0, 60.0)[0] == pytest.approx(20.0)


def test_tilt_from_accelerometer():
    yaw, pitch, roll = random_attitudes(1000, limit=80)
    g_body = body_field(yaw, pitch, roll, (0.0, 0.0, 1.0))
    roll_est, pitch_est = tilt_from_accelerometer(-g_body)  # specific force = −gravity
    assert np.max(np.abs(roll_est - roll)) < 1e-9
    assert np.max(np.abs(pitch_est - pitch)) < 1e-9


def test_wrap():
    assert list(wrap(np.array([179.0, 181.0, -181.0, 540.0, -180.0]))) == [179.0, -179.0, 179.0, -180.0, -180.0]
