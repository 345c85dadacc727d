import numpy as np

from yawtune.calibration import Calibration, gyro_bias, half_range_minmax, hard_iron_minmax
from yawtune.tilt import body_field


def rotated_field(n=40000, seed=5, hard=(0.12, -0.07, 0.031)):
    rng = np.random.default_rng(seed)
    yaw = rng.uniform(-180, 180, n)
    pitch = np.degrees(np.arcsin(rng.uniform(-1, 1, n)))
    roll = rng.uniform(-180, 180, n)
    return body_field(yaw, pitch, roll, (0.202, 0.0, 0.442)) + np.asarray(hard)


def test_minmax_recovers_hard_iron():
    hard = np.array([0.12, -0.07, 0.031])
    mag = rotated_field(hard=hard)
    est = hard_iron_minmax(mag)
    assert np.max(np.abs(est - hard)) < 2e-4  # G; limited by how close random attitudes reach ±|B|


def test_thesis_glg14_gives_half_range_not_offset():
    hard = np.array([0.12, -0.07, 0.031])
    mag = rotated_field(hard=hard)
    half = half_range_minmax(mag)
    b = np.hypot(0.202, 0.442)
    # (Max − Min)/2 is |B| on every axis whatever the offset: a scale, not the bias
    assert np.allclose(half, b, atol=1e-3)
    assert np.max(np.abs(half - hard)) > 0.3


def test_gyro_bias_from_first_2000_samples():
    rng = np.random.default_rng(1)
    g = rng.normal(0, 0.2, (5000, 3)) + [0.5, -1.0, 2.0]
    g[2000:] += 10.0  # motion after the calibration phase must not enter
    assert np.allclose(gyro_bias(g), [0.5, -1.0, 2.0], atol=0.02)
    assert np.allclose(gyro_bias(g[:100]), g[:100].mean(axis=0))  # a short log: all samples


def test_calibration_toml_round_trip(tmp_path):
    cal = Calibration(gyro_bias=[0.1, 0.2, 0.3], hard_iron=[0.01, -0.02, 0.03], soft_iron=np.diag([1.1, 0.9, 1.0]))
    p = tmp_path / "cal.toml"
    p.write_text(cal.to_toml())
    back = Calibration.from_toml(p)
    assert np.array_equal(back.gyro_bias, cal.gyro_bias)
    assert np.array_equal(back.hard_iron, cal.hard_iron)
    assert np.array_equal(back.soft_iron, cal.soft_iron)


def test_ellipsoid_fit_recovers_hard_and_soft_iron():
    from yawtune.calibration import calibrate, fit_ellipsoid

    rng = np.random.default_rng(7)
    hard = np.array([0.05, -0.11, 0.02])
    distortion = np.array([[1.15, 0.05, 0.0], [0.05, 0.9, 0.03], [0.0, 0.03, 1.05]])
    true = rotated_field(20000, hard=(0, 0, 0))
    mag = true @ distortion.T + hard + rng.normal(0, 0.001, true.shape)
    centre, soft, radius = fit_ellipsoid(mag)
    assert np.max(np.abs(centre - hard)) < 1e-3
    corrected = (mag - centre) @ soft.T
    # the corrected field lies on a sphere: its magnitude is as constant as the noise allows
    assert np.std(np.linalg.norm(corrected, axis=1)) < 0.002
    res = calibrate(mag)
    assert res["spread_ellipsoid"] < res["spread_minmax"] / 5


def test_ellipsoid_fit_refuses_a_log_without_rotation():
    from yawtune.calibration import calibrate

    mag = np.tile([0.2, 0.0, 0.44], (500, 1)) + np.random.default_rng(0).normal(0, 0.001, (500, 3))
    res = calibrate(mag)
    assert res["ellipsoid"] is None and "rotate" in res["ellipsoid_error"]
