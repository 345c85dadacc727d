"""The Pololu MinIMU-9 DCM (``dcm``, thesis §2.8.1, design §3): true heading on a noise-free
rotation, no rejection of a magnet, the Kp_YAW time constant and the 50 Hz / 6th-loop timing."""

from __future__ import annotations

import functools
import math

import numpy as np

from yawtune.emulator import emulate
from yawtune.filters import FILTERS, run_filter
from yawtune.filters.dcm import KP_YAW, LOOP_DT
from yawtune.filters.params import FilterParams
from yawtune.log import log_from_arrays
from yawtune.replay import PreparedLog, replay

P = FilterParams.preset("tab4")


@functools.cache
def prepared(name: str, seed: int, duration: float, ideal: bool = False) -> PreparedLog:
    return PreparedLog(emulate(name, seed=seed, duration=duration, ideal=ideal))


def err_vs_truth(pr: PreparedLog, yaw: np.ndarray) -> np.ndarray:
    e = np.unwrap(yaw - pr.log.array("truth_yaw"), period=360.0)
    return e - e[0]


def level_log(heading_deg, n: int = 1500, rate: float = 100.0, gyro_z=None):
    """A level sensor at rest in a 0.2 G horizontal, 0.44 G vertical field whose
    direction is ``heading_deg`` (n,) (the body turned by −heading from north)."""
    t = np.arange(n) / rate
    h = np.radians(np.broadcast_to(heading_deg, (n,)))
    return log_from_arrays(t=t, gyro_x=np.zeros(n), gyro_y=np.zeros(n),
                           gyro_z=np.zeros(n) if gyro_z is None else gyro_z,
                           mag_x=0.2 * np.cos(h), mag_y=-0.2 * np.sin(h), mag_z=np.full(n, 0.44),
                           acc_x=np.zeros(n), acc_y=np.zeros(n), acc_z=np.full(n, -1.0), roll=np.zeros(n),
                           pitch=np.zeros(n), meta={"calibration": {"gyro_bias": [0.0, 0.0, 0.0]}})


def test_registered_behind_the_common_interface():
    assert "dcm" in FILTERS and not FILTERS["dcm"].uses_params
    res = replay(level_log(30.0), filters=["gyro", "dcm"])
    out = res.runs[1].outputs
    assert out["yaw"].shape == (1500,) and out["ready"].dtype == bool
    assert res.runs[1].scores["drift"] is not None


def test_noise_free_rotation_returns_the_true_heading():
    pr = prepared("rotations", 1, 80.0, ideal=True)
    out = run_filter("dcm", pr, P)
    e = err_vs_truth(pr, out["yaw"])
    truth = pr.log.array("truth_yaw")
    total_turn = float(np.sum(np.abs(np.diff(truth))))
    assert total_turn > 720.0  # the hand turned it through more than two revolutions
    # at rest after the turns (rate < 0.1 °/s for the last 5 s, ≥ 6 time constants of
    # Kp_YAW, before each sample) it is exact
    rate = np.abs(np.gradient(truth, pr.t))
    settled = np.convolve(rate < 0.1, np.ones(500), "full")[: len(rate)] >= 500
    assert settled.sum() > 500
    assert np.max(np.abs(e[settled])) < 0.05
    assert abs(e[-1]) < 0.01
    # during a turn the compass value is held for 6 loops (120 ms) and pulls with Kp_YAW:
    # the error stays within that lag at the turn rates (≤ 60 °/s)
    assert np.max(np.abs(e)) < 8.0


def test_follows_a_magnet_at_rest_no_rejection():
    pr = prepared("dcm_magnet", 1, 90.0)
    d = pr.log.array("truth_disturbed") > 0.5
    out = run_filter("dcm", pr, P)
    e = err_vs_truth(pr, out["yaw"])
    mag_err = np.unwrap(pr.steps("corrected").mag_heading - pr.log.array("truth_yaw"), period=360.0)
    mag_err -= mag_err[0]
    # it follows the disturbed magnetic heading: large error while the magnet is there ...
    assert np.max(np.abs(e[d])) > 10.0
    assert np.corrcoef(e[d], mag_err[d])[0, 1] > 0.9
    # ... where the thesis filter rejects it
    th = run_filter("thesis", pr, P)
    assert np.max(np.abs(err_vs_truth(pr, th["yaw"])[d])) < 0.3 * np.max(np.abs(e[d]))
    # and recovers after it (no offset is stored): back within 1° 5 s after the last disturbance
    last = np.flatnonzero(d)[-1]
    after = slice(last + 500, None)
    assert np.max(np.abs(e[after])) < 1.0


def test_kp_yaw_time_constant_on_a_step_of_the_field():
    """The field turns by 20° at 5 s (the body at rest, gyro silent): the heading follows
    like a first-order lag of time constant 1/Kp_YAW (sin(e) ≈ e for small errors)."""
    n = 2000
    h = np.where(np.arange(n) < 500, 0.0, 20.0)
    out = run_filter("dcm", PreparedLog(level_log(h, n)), P)
    t = np.arange(n) / 100.0
    # the compass reads every 6th loop, so the step is seen within 120 ms of 5 s
    k = np.flatnonzero(np.abs(out["yaw"]) > 1e-9)[0]
    assert 5.0 <= t[k] <= 5.0 + 6 * LOOP_DT + 1e-9
    t_seen = t[k] - LOOP_DT
    for dt_after in (0.5, 1.0, 2.0):
        i = int(round((t_seen + dt_after) * 100))
        expect = 20.0 * (1.0 - math.exp(-KP_YAW * dt_after))
        assert abs(out["yaw"][i] - expect) < 0.6, (dt_after, out["yaw"][i], expect)
    assert abs(out["yaw"][-1] - 20.0) < 0.05  # the Ki_YAW integrator overshoots by ≈0.01°


def test_relative_start_and_absolute_heading():
    rel = run_filter("dcm", PreparedLog(level_log(40.0)), P)
    ab = run_filter("dcm", PreparedLog(level_log(40.0)), P.replace(heading="absolute"))
    assert abs(rel["yaw"][0]) < 1e-12 and abs(rel["yaw"][-1]) < 1e-6
    assert abs(ab["yaw"][-1] - 40.0) < 1e-6


def test_output_held_on_the_log_grid_at_50_hz():
    """A 100 Hz log feeds a 50 Hz loop: the output changes at most every other sample."""
    n = 1000
    gz = np.full(n, 10.0)  # turning at 10 °/s with the field fixed: the DCM lags the gyro briefly
    out = run_filter("dcm", PreparedLog(level_log(0.0, n, gyro_z=gz)), P)
    changes = np.flatnonzero(np.diff(out["yaw"]) != 0.0) + 1
    assert len(changes) > 100
    assert np.all(np.diff(changes) % 2 == 0)


def tumble_log(duration: float = 60.0, rate: float = 100.0, speed: float = 1.0):
    """A noise-free tumble from rest: yaw turning through ±150°, pitch to ±70°, roll to
    ±75° (slow sines faded in over the first 4 s, rates ≤ 60·speed °/s), in a 0.2 G north,
    0.44 G down field, gravity only. The gyro is the exact body rate (the log of R_iᵀ·R_i+1
    over each step, deg/s). Returns the log, the true orientation (n, 4) body → NED and
    the true (yaw, pitch, roll) (n,) deg."""
    from yawtune.attitude import quat_from_euler
    from yawtune.tilt import body_field, rotation_body_to_ned

    n = int(duration * rate)
    t = np.arange(n + 1) / rate
    s = np.minimum(t / 4.0, 1.0)
    fade = s * s * (3.0 - 2.0 * s)  # smoothstep: at rest and level at t = 0
    u = speed * t
    yaw = fade * (150.0 * np.sin(2 * np.pi * u / 41.0) + 20.0 * np.sin(2 * np.pi * u / 7.0))
    pitch = fade * 70.0 * np.sin(2 * np.pi * u / 23.0) * np.sin(2 * np.pi * u / 60.0 + 0.4)
    roll = fade * 75.0 * np.sin(2 * np.pi * u / 17.0 + 1.0)
    r = rotation_body_to_ned(np.radians(yaw), np.radians(pitch), np.radians(roll))
    step = np.einsum("nji,njk->nik", r[:-1], r[1:])  # R_iᵀ·R_i+1, the body's turn over one step
    angle = np.arccos(np.clip((np.trace(step, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0))
    axis = np.stack([step[:, 2, 1] - step[:, 1, 2], step[:, 0, 2] - step[:, 2, 0], step[:, 1, 0] - step[:, 0, 1]], 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        k = np.where(angle > 1e-12, angle / (2 * np.sin(angle)), 0.5)
    gyro = np.degrees(axis * k[:, None]) * rate  # deg/s over [t_i, t_i+1]
    # the DCM applies the sample read at a loop instant over the interval before it: the
    # rate over [t_i−1, t_i] is the sample at t_i
    gyro = np.vstack([gyro[:1], gyro])[:n]
    yaw, pitch, roll, t = yaw[:n], pitch[:n], roll[:n], t[:n]
    mag = body_field(yaw, pitch, roll, np.array([0.2, 0.0, 0.44]))
    acc = np.einsum("nji,j->ni", r[:n], np.array([0.0, 0.0, -1.0]))  # specific force: −gravity in the body
    log = log_from_arrays(t=t, gyro_x=gyro[:, 0], gyro_y=gyro[:, 1], gyro_z=gyro[:, 2], mag_x=mag[:, 0],
                          mag_y=mag[:, 1], mag_z=mag[:, 2], acc_x=acc[:, 0], acc_y=acc[:, 1], acc_z=acc[:, 2],
                          meta={"calibration": {"gyro_bias": [0.0, 0.0, 0.0]}})
    return log, quat_from_euler(yaw, pitch, roll), (yaw, pitch, roll)


def test_own_orientation_on_a_noise_free_tumble():
    """The DCM returns its own attitude (quaternion body → NED and Euler roll/pitch): on a
    tumble to ±70° pitch and ±75° roll it matches the truth, heading and tilt, within the
    lag of its 50 Hz loop and 120 ms compass hold — which shrinks with the turn rate, so
    it is dynamics, not a frame or conversion error (those would not scale with speed)."""
    from yawtune.benchmark import orientation_errors, orientation_of_run, run_row
    from yawtune.filters.peers import orientation_of

    measured = {}
    for speed, duration in ((1.0, 60.0), (0.25, 240.0)):
        log, q_true, (yaw, pitch, roll) = tumble_log(duration, speed=speed)
        assert np.max(np.abs(pitch)) > 65.0 and np.max(np.abs(roll)) > 70.0
        pr = PreparedLog(log)
        out = run_filter("dcm", pr, P.replace(heading="absolute"))
        heading, inclination, total = orientation_errors(orientation_of(out), q_true)
        measured[speed] = (float(np.max(total)), float(np.max(inclination)), float(np.sqrt(np.mean(heading ** 2))))
        # the quaternion, the Euler outputs and ``yaw`` are one orientation
        roll_err = np.abs((out["roll"] - roll + 180.0) % 360.0 - 180.0)
        euler_err = max(np.max(np.abs(out["pitch"] - pitch)), np.max(roll_err))
        assert euler_err <= 1.2 * measured[speed][1] + 0.05
        assert np.max(np.abs((out["yaw"] - yaw + 180.0) % 360.0 - 180.0)) <= 1.2 * measured[speed][0]
        # the benchmark scores that orientation, not the Euler yaw on another tilt
        np.testing.assert_array_equal(orientation_of_run(run_row("dcm", pr), pr), orientation_of(out))
    # measured: (max total, max inclination, heading RMSE) = (3.5°, 0.75°, 1.33°) at ≤ 60 °/s,
    # (1.54°, 0.16°, 0.34°) at a quarter of the rates
    assert measured[1.0][0] < 4.5 and measured[1.0][1] < 1.0 and measured[1.0][2] < 1.6
    assert measured[0.25][0] < 2.0 and measured[0.25][1] < 0.25 and measured[0.25][2] < 0.45
    assert measured[0.25][1] < 0.3 * measured[1.0][1] and measured[0.25][2] < 0.3 * measured[1.0][2]


def test_relative_heading_turns_the_quaternion_too():
    log, _, _ = tumble_log(10.0)
    from yawtune.attitude import yaw_of
    from yawtune.filters.peers import orientation_of

    out = run_filter("dcm", PreparedLog(log), P)
    assert abs(out["yaw"][0]) < 1e-9
    q_yaw = np.unwrap(yaw_of(orientation_of(out)), period=360.0)
    np.testing.assert_allclose(q_yaw - q_yaw[0], out["yaw"] - out["yaw"][0], atol=1e-6)


def test_a_full_soft_iron_matrix_is_applied_whole():
    # an ellipsoid calibration (coupled axes) on raw data = identity calibration on the
    # data calibrated beforehand: the off-diagonal terms count, not only the diagonal
    from yawtune.calibration import Calibration

    pr = prepared("rotations", 1, 20.0)
    soft = np.array([[1.1, 0.05, 0.0], [0.05, 0.9, 0.02], [0.0, 0.02, 1.0]])
    hard = np.array([0.03, -0.01, 0.02])
    raw = pr.mag @ np.linalg.inv(soft).T + hard  # what a sensor with that iron would read
    data = pr.log.data.copy()
    data[["mag_x", "mag_y", "mag_z"]] = raw
    bias = pr.bias
    from yawtune.log import Log

    distorted = Log(data, source="distorted", meta=dict(pr.log.meta))
    fitted = PreparedLog(distorted, Calibration(gyro_bias=bias, hard_iron=hard, soft_iron=soft))
    clean = PreparedLog(pr.log, Calibration(gyro_bias=bias))
    a = run_filter("dcm", fitted, P)["yaw"]
    b = run_filter("dcm", clean, P)["yaw"]
    assert np.max(np.abs(a - b)) < 1e-6
    # the diagonal alone would not do: the heading differs by more than a degree somewhere
    diag = PreparedLog(distorted, Calibration(gyro_bias=bias, hard_iron=hard, soft_iron=np.diag(np.diag(soft))))
    assert np.max(np.abs(run_filter("dcm", diag, P)["yaw"] - b)) > 1.0
