"""Hand-worked sequences through calculate_mag_angle / correct_yaw (design §3).

Most cases drive the filter stage directly with hand-made sensor steps
(|ΔB|, raw magnetic heading, gyro yaw increment) so every number can be worked out
on paper; the thresholds are those of tab4 (th_gyro 0.5°, th_norm 0.1 G,
th_diff 0.2°), α_max 0.1, trust step 0.2.
"""

import itertools

import numpy as np
import pytest

from yawtune.calibration import Calibration
from yawtune.filters.params import FilterParams
from yawtune.filters.thesis import (
    FAILED_DIFF,
    FAILED_GYRO,
    FAILED_NONE,
    FAILED_NORM,
    SensorSteps,
    ThesisFilter,
    filter_steps,
    sensor_steps,
)
from yawtune.tilt import body_field

TAB4 = FilterParams.preset("tab4")


def steps(psi, dpsi=None, db=None):
    psi = np.asarray(psi, dtype=float)
    n = len(psi)
    return SensorSteps(
        np.zeros(n) if db is None else np.asarray(db, float),
        psi,
        np.zeros(n) if dpsi is None else np.asarray(dpsi, float),
    )


def run(psi, dpsi=None, db=None, **kw):
    params = TAB4.replace(**{"mean_size": 1, "period": 1, **kw})
    return filter_steps(steps(psi, dpsi, db), params)


def test_pass_branch_exponential_filter():
    # sample 0: first period, offset = 0 − 10; the test passes with α = 0.1·trust(0) = 0
    # sample 1: ΔΨ_mag = 0.05, ΣΔΨ_gyro = 0.1, ΔΨ_gm = −0.05 → α = min(20, 0.1)·0.2 = 0.02
    #           Ψ = 0.02·(0 + 0.1) + 0.98·(10.05 − 10) = 0.051
    o = run([10.0, 10.05], dpsi=[0.0, 0.1], db=[0.0, 0.01])
    assert o["offset"][0] == pytest.approx(-10.0)
    assert o["yaw"][0] == pytest.approx(0.0)
    assert list(o["passed"]) == [True, True]
    assert o["alpha"][1] == pytest.approx(0.02)
    assert o["yaw"][1] == pytest.approx(0.051, abs=1e-12)
    assert o["trust"][1] == pytest.approx(0.4)


@pytest.mark.parametrize(
    "psi1, dpsi1, db1, code",
    [
        (10.6, 0.6, 0.0, FAILED_GYRO),  # a fast turn: |ΣΔΨ_gyro| = 0.6 ≥ 0.5
        (10.0, 0.0, 0.2, FAILED_NORM),  # a strong field: Σ|ΔB| = 0.2 ≥ 0.1
        (11.0, 0.0, 0.0, FAILED_DIFF),  # a ferromagnetic body: |ΔΨ_gm| = 1.0 ≥ 0.2
    ],
)
def test_each_criterion_failing_alone(psi1, dpsi1, db1, code):
    o = run([10.0, psi1, psi1], dpsi=[0.0, dpsi1, 0.0], db=[0.0, db1, 0.0], mean_size=2)
    # mean_size 2: ready from sample 1; sample 1 fails only the named criterion
    assert o["failed"][1] == code
    assert not o["passed"][1]
    # gyro only, offset re-set so that Ψ_mag + offset equals the new heading
    assert o["yaw"][1] == pytest.approx(0.0 + dpsi1)
    assert o["offset"][1] == pytest.approx(o["yaw"][1] - o["mag_angle"][1])
    assert o["trust"][1] == 0.0
    # the failed test makes the status not ready until 2 new samples entered
    assert not o["ready"][2]
    assert o["failed"][2] == FAILED_NONE


def test_not_ready_until_mean_filter_full_and_after_a_failure():
    n = 12
    psi = np.full(n, 30.0)
    psi[5:] = 31.0  # a step at sample 5 fails criterion 3
    o = run(psi, mean_size=3)
    assert list(o["ready"][:4]) == [False, False, True, True]  # ready from i = N−1 = 2
    assert o["failed"][5] == FAILED_DIFF  # ΔΨ_mag = 1/3 ≥ 0.2
    # after the failure at 5: samples 6, 7, 8 enter; ready again at 8
    assert list(o["ready"][5:10]) == [True, False, False, True, True]
    # a not-ready period is gyro only and does not restart the wait
    assert not o["passed"][6] and o["failed"][6] == FAILED_NONE


def test_trust_ramp():
    o = run(np.full(8, 5.0))
    assert list(np.round(o["trust"], 12)) == [0.2, 0.4, 0.6, 0.8, 1.0, 1.0, 1.0, 1.0]
    # α uses the trust before this period's increment: 0.1·0, 0.1·0.2, …
    assert list(np.round(o["alpha"], 12)) == [0.0, 0.02, 0.04, 0.06, 0.08, 0.1, 0.1, 0.1]


def test_offset_compensates_a_step_in_the_magnetic_angle():
    # a permanent 40° step (a magnet placed and left): the test fails once, the offset
    # absorbs the step, and the heading stays where the gyro says it is
    psi = np.r_[np.full(20, 0.0), np.full(40, 40.0)]
    o = run(psi, mean_size=5)
    assert o["failed"][20] == FAILED_DIFF  # Ψ_mag jumps to 8 (1 of 5 samples at 40)
    assert o["offset"][20] == pytest.approx(-8.0)
    # not ready while the mean filter fills (16, 24, 32, 40): the offset follows it
    assert list(np.round(o["offset"][20:26], 9)) == [-8.0, -16.0, -24.0, -32.0, -40.0, -40.0]
    assert np.max(np.abs(o["yaw"])) < 1e-12
    assert o["passed"][-10:].all()


def test_alpha_limited_to_alpha_max():
    # ΔΨ_gm = 0.001 → 1/0.001 = 1000, limited to α_max = 0.1 (times trust 1 after the ramp)
    psi = 7.0 + 0.001 * np.arange(10)
    o = run(psi)
    assert o["alpha"][-1] == pytest.approx(0.1)
    o = run(psi, alpha_max=0.05)
    assert o["alpha"][-1] == pytest.approx(0.05)


def test_correct_yaw_runs_every_period_and_heading_is_propagated_between():
    n = 40
    dpsi = np.full(n, 0.01)
    o = filter_steps(steps(np.zeros(n), dpsi), TAB4.replace(mean_size=5, period=10))
    # the test state changes only right after samples 9, 19, 29, 39
    changes = np.flatnonzero(np.diff(o["trust"]) != 0) + 1
    assert set(changes) <= {9, 19, 29, 39}
    # between periods the heading moves with the gyro (0.01° per sample)
    assert o["yaw"][3] - o["yaw"][2] == pytest.approx(0.01)
    held = filter_steps(steps(np.zeros(n), dpsi), TAB4.replace(mean_size=5, period=10, hold=True))
    assert held["yaw"][3] == held["yaw"][2]
    # at a period end both agree
    assert held["yaw"][19] == pytest.approx(o["yaw"][19])


def test_absolute_heading_starts_at_the_magnetic_heading():
    o = run(np.full(5, 123.0), heading="absolute")
    assert o["yaw"][0] == pytest.approx(123.0)
    assert o["offset"][0] == 0.0
    r = run(np.full(5, 123.0))
    assert r["yaw"][0] == 0.0 and r["offset"][0] == pytest.approx(-123.0)


def level_rotation(yaw_deg, rate_hz=100.0, field=(0.202, 0.0, 0.442)):
    n = len(yaw_deg)
    t = np.arange(n) / rate_hz
    mag = body_field(yaw_deg, 0.0, 0.0, field)
    gyro = np.zeros((n, 3))
    gyro[:, 2] = np.gradient(np.unwrap(np.radians(yaw_deg)), t) * 180 / np.pi
    return t, gyro, mag


def test_heading_crossing_180_without_a_jump():
    yaw = np.r_[np.linspace(170, 190, 2000), np.full(500, 190.0)]
    t, gyro, mag = level_rotation(yaw)
    s = sensor_steps(t, gyro, mag, np.zeros(len(t)), np.zeros(len(t)), np.zeros(3), Calibration(), "corrected")
    # the raw magnetic heading is unwrapped: it goes on past 180 instead of to −180
    assert np.max(np.abs(np.diff(s.mag_heading))) < 0.1
    assert s.mag_heading[-1] == pytest.approx(190.0 if s.mag_heading[0] > 0 else -170.0, abs=1e-6)
    out = filter_steps(s, TAB4.replace(heading="absolute"))
    assert np.max(np.abs(np.diff(out["yaw"]))) < 0.2
    assert out["yaw"][-1] == pytest.approx(190.0, abs=0.5)


def test_reject_never_changes_the_offset_and_concept1_trusts_small_changes():
    psi = np.r_[np.full(20, 0.0), np.full(40, 40.0)]
    p = TAB4.replace(mean_size=5, period=1)
    rej = filter_steps(steps(psi), p, "reject")
    # the offset set at the first period stays; once the test passes again the heading
    # follows the disturbed magnetometer (what compensation prevents)
    assert np.all(rej["offset"] == rej["offset"][0])
    assert rej["yaw"][-1] > 20.0
    c1 = filter_steps(steps(psi, dpsi=np.full(60, 0.0)), p, "concept1")
    assert c1["failed"][20] == FAILED_DIFF
    assert np.max(np.abs(c1["yaw"])) < 1e-12


# -- chunked processing: every flag combination ----------------------------------------
def random_log(n=3000, seed=0):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.009, 0.011, n))
    yaw = np.cumsum(rng.normal(0, 0.5, n))
    roll = 10 * np.sin(t)
    pitch = 8 * np.cos(0.7 * t)
    mag = body_field(yaw, pitch, roll, (0.202, 0.0, 0.442)) + rng.normal(0, 0.004, (n, 3))
    mag[1200:1300] += 0.3  # a magnet
    gyro = rng.normal(0, 0.3, (n, 3)) + [0.1, -0.2, 0.3]
    gyro[:, 2] += np.gradient(yaw, t)
    return t, gyro, mag, roll, pitch


@pytest.mark.parametrize(
    "variant, tilt, heading, hold",
    list(
        itertools.product(
            ["thesis", "reject", "concept1"], ["corrected", "thesis", "off"], ["relative", "absolute"], [False, True]
        )
    ),
)
def test_chunked_equals_one_pass(variant, tilt, heading, hold):
    t, gyro, mag, roll, pitch = random_log()
    params = FilterParams(mean_size=37, period=7, tilt=tilt, heading=heading, hold=hold, th_diff=0.5)
    cal = Calibration(gyro_bias=[0.1, -0.2, 0.3], hard_iron=[0.01, -0.02, 0.005])
    one = ThesisFilter(params, cal, variant).update(t, gyro, mag, roll, pitch)
    f = ThesisFilter(params, cal, variant)
    cuts = [0, 1, 5, 6, 100, 777, 778, 1500, 2999, 3000]
    parts = [
        f.update(t[a:b], gyro[a:b], mag[a:b], roll[a:b], pitch[a:b]) for a, b in zip(cuts[:-1], cuts[1:], strict=True)
    ]
    for name, v in one.items():
        assert np.array_equal(np.concatenate([p[name] for p in parts]), v), name
    # the magnet at 1200–1300 is caught (criterion 2 or 3) by the thesis variants
    if variant != "concept1":
        assert (one["failed"][1200:1400] > 0).any()


# -- the readable state and reset() -----------------------------------------------------------
def test_state_names_the_kernel_slots_and_reset_starts_over():
    t, gyro, mag, roll, pitch = random_log(n=800, seed=3)
    params = FilterParams(mean_size=20, period=10, th_diff=0.5)
    f = ThesisFilter(params, Calibration(gyro_bias=[0.1, -0.2, 0.3]))
    fresh = f.state
    assert not fresh.started and not fresh.sensor_started and fresh.entered == 0 and fresh.trust == 0.0
    out = f.update(t[:795], gyro[:795], mag[:795], roll[:795], pitch[:795])
    s = f.state
    # the view reports what the last output sample shows
    assert s.sensor_started and s.started and s.first_done
    assert s.t == t[794]
    assert s.yaw_gyro == out["yaw_gyro"][-1]
    assert s.offset == out["offset"][-1] and s.trust == out["trust"][-1] and s.alpha == out["alpha"][-1]
    assert s.passed == bool(out["passed"][-1]) and s.failed == int(out["failed"][-1])
    # 795 samples at period 10: the last correction ran after sample 790, five more since
    assert s.countdown == 5
    # yaw of the last correction plus the gyro steps since = the output (hold=False)
    assert s.yaw + s.period_gyro_sum == pytest.approx(out["yaw"][-1], abs=1e-9)
    assert s.mean_count == 20 and s.mean_pos == 795 % 20
    assert s.mean_sum / s.mean_count == pytest.approx(out["mag_angle"][-1], abs=1e-9)
    # the view is a copy: running on does not change it
    f.update(t[795:], gyro[795:], mag[795:], roll[795:], pitch[795:])
    assert f.state.t == t[-1] and s.t == t[794]
    f.reset()
    assert f.state == fresh
    again = f.update(t[:795], gyro[:795], mag[:795], roll[:795], pitch[:795])
    for name, v in out.items():
        assert np.array_equal(again[name], v), name


def test_reset_forgets_a_bias_taken_from_the_first_chunk():
    t, gyro, mag, roll, pitch = random_log(n=600, seed=4)
    f = ThesisFilter(FilterParams(), Calibration())
    f.update(t, gyro, mag, roll, pitch)
    assert f.bias is not None
    f.reset()
    assert f.bias is None
