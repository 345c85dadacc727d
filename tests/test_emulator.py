"""The hardware emulator (design §8): its physical checks, each with
real numbers over several seeds, plus the sidecar contract and replay fidelity.

Thresholds follow the issue: static unfiltered drift 3–8° in 300 s (thesis ≈5°),
flight_static 0.5–2° (thesis 1.1°), the vehicle under unfiltered control turns 50–130°
(thesis ≈90°), heading noise 0.5–2° RMS, mean filter ≥5× quieter, motors +20–30 %.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from yawtune.calibration import Calibration
from yawtune.errors import YawtuneError
from yawtune.filters.params import FilterParams
from yawtune.filters.thesis import ThesisFilter
from yawtune.io.i8quatplay import read_i8quatplay, sidecar_path
from yawtune.log import COLUMNS, MODE_FAILED, MODE_NOT_READY, MODE_PASSED
from yawtune.tilt import tilt_compensated_heading, wrap
from yawtune.emulator import SCENARIOS, emulate, list_scenarios, write_log
from yawtune.emulator import builders as SB
from yawtune.emulator.fields import MU0, PLIERS, WUERZBURG_2014, dipole_field, external_field
from yawtune.emulator.sensors import LSM303DLHC_MAG, mag_reading
from yawtune.emulator.vehicle import QUAD_TEST

SEEDS = (0, 1, 2, 3, 4)


@functools.cache
def emu(name: str, seed: int = 0, duration: float | None = None, ideal: bool = False):
    return emulate(name, seed=seed, duration=duration, ideal=ideal)


def end_value(log, col: str) -> float:
    x = log.array(col)
    return float(x[-1] - x[0])


# ---- gyro drift: the raw measurements the physics is set from -------------------------
@pytest.mark.parametrize("seed", SEEDS)
def test_static_unfiltered_drift_3_to_8_deg_in_300s(seed):
    log = emu("static", seed)
    assert log.duration == pytest.approx(299.99)
    drift = end_value(log, "yaw_unfiltered")
    assert 3.0 <= abs(drift) <= 8.0, drift
    # the bench does not move: the drift is the gyro's, the truth stays put
    assert np.ptp(log.array("truth_yaw")) == 0.0


def test_static_drift_distribution_over_seeds():
    """Run to run the drift varies (§5.2.2: "wie unterschiedlich der Drift ist"): the
    2000-sample calibration alone leaves ≈1.5° (1σ) per 300 s at 0.03 dps/√Hz."""
    d = np.array([abs(end_value(emulate("static", seed=s), "yaw_unfiltered")) for s in range(10, 40)])
    assert 4.0 <= np.median(d) <= 6.5, np.median(d)
    assert np.mean((d >= 3.0) & (d <= 8.0)) >= 0.7, d
    assert d.std() > 0.5  # the runs really differ


@pytest.mark.parametrize("seed", SEEDS)
def test_flight_static_drift_half_to_two_deg(seed):
    log = emu("flight_static", seed)
    drift = end_value(log, "yaw_unfiltered")
    assert 0.5 <= abs(drift) <= 2.0, drift


@pytest.mark.parametrize("seed", (0, 1, 2))
def test_quad_unfiltered_control_vehicle_turns_50_to_130_deg(seed):
    log = emu("quad_unfiltered_control", seed)
    assert log.meta["firmware"]["control_yaw"] == "unfiltered"
    turn = end_value(log, "truth_yaw")
    assert 50.0 <= abs(turn) <= 130.0, turn
    # the controller holds the unfiltered yaw: it stays near 0 while the vehicle turns
    assert abs(log.array("yaw_unfiltered")[-1]) < 3.0
    # so the true yaw follows the estimate's error
    err = log.array("yaw_unfiltered")[-1] - turn
    assert err == pytest.approx(-turn, abs=3.0)


@pytest.mark.parametrize("seed", (0, 1))
def test_filtered_control_holds_the_filtered_yaw(seed):
    log = emu("quad_static", seed)
    assert log.meta["firmware"]["control_yaw"] == "filtered"
    assert abs(log.array("yaw_filtered")[-1]) < 3.0
    # the gyro drifts as in §5.3.1 (motors on), but the vehicle is held by the filter
    assert abs(end_value(log, "yaw_unfiltered") - end_value(log, "truth_yaw")) > 50.0
    assert abs(end_value(log, "truth_yaw")) < abs(end_value(log, "yaw_unfiltered") - end_value(log, "truth_yaw"))


def test_strong_drift_comes_from_the_calibration():
    for seed in (0, 1, 2):
        strong = abs(end_value(emu("static_strong_drift", seed), "yaw_unfiltered"))
        normal = abs(end_value(emu("static", seed), "yaw_unfiltered"))
        assert strong > 2 * normal and strong > 10.0, (strong, normal)
        assert emu("static_strong_drift", seed).meta["emulator"]["run"]["calibration_rotation_deg"] != 0.0


def test_residual_bias_is_physical_not_the_log_mean():
    """The firmware's bias is the mean of 2000 samples *before* the log: it is not the
    mean of the logged samples (which a replay without a sidecar would take)."""
    log = emu("static", 0)
    bias = np.asarray(log.meta["calibration"]["gyro_bias"])
    start = log.gyro()[:2000].mean(axis=0)
    assert np.all(np.abs(bias - start) > 0.0)
    assert abs(bias[2] - start[2]) < 0.05  # close: the sensor is the same, only time differs


# ---- magnetometer noise and motors ----------------------------------------------------
def raw_heading(log) -> np.ndarray:
    cal = log.calibration()
    h = tilt_compensated_heading(log.mag() - cal.hard_iron, log.array("roll"), log.array("pitch"))
    return np.unwrap(h, period=360.0)


@pytest.mark.parametrize("seed", (0, 1, 2))
def test_heading_noise_at_rest_and_the_mean_filter(seed):
    h = raw_heading(emu("noise_mean_filter", seed))
    rms = h.std()
    assert 0.5 <= rms <= 2.0, rms
    mean100 = np.convolve(h, np.ones(100) / 100, mode="valid")
    assert rms / mean100.std() >= 5.0, (rms, mean100.std())


@pytest.mark.parametrize("seed", (0, 1, 2, 3))
def test_motors_raise_field_noise_20_to_30_percent(seed):
    log = emu("motor_noise", seed)
    t, m = log.t, log.mag()
    off = m[(t > 1.0) & (t < 39.0)]
    on = m[t > 42.0]
    increase = on.std(axis=0) / off.std(axis=0) - 1.0
    assert 0.20 <= increase.mean() <= 0.30, increase
    assert np.all((increase > 0.12) & (increase < 0.38)), increase
    # and the static field of the motor current shifts the mean a little (mG, not G)
    shift = np.abs(on.mean(axis=0) - off.mean(axis=0))
    assert 5e-4 < shift.max() < 0.02, shift


def test_motor_noise_grows_with_throttle():
    spec = QUAD_TEST.motors
    assert spec.current(0.6) > spec.current(0.45) > spec.current(0.3) > 0.0
    assert spec.current(0.0) == 0.0


# ---- fields -----------------------------------------------------------------------------
def test_dipole_field_equals_the_analytic_formula():
    m, r = 0.04, 0.05
    k = MU0 / (4 * math.pi) * 1e4  # gauss per (A·m²/m³)
    axial = dipole_field([0, 0, m], [0, 0, r])[0]
    assert axial == pytest.approx([0, 0, 2 * k * m / r**3], rel=1e-12, abs=1e-15)
    equatorial = dipole_field([0, 0, m], [r, 0, 0])[0]
    assert equatorial == pytest.approx([0, 0, -k * m / r**3], rel=1e-12, abs=1e-15)
    assert 2 * k * m / r**3 == pytest.approx(0.64)  # 0.64 G at 5 cm on the axis
    rng = np.random.default_rng(7)
    mm = rng.normal(size=(50, 3))
    rr = rng.normal(size=(50, 3)) * 0.1
    for mi, ri, b in zip(mm, rr, dipole_field(mm, rr), strict=True):
        d = np.linalg.norm(ri)
        expect = 1e-7 * (3 * np.dot(mi, ri) * ri / d**5 - mi / d**3) * 1e4
        assert b == pytest.approx(expect, rel=1e-10, abs=1e-14)
    # the field falls off with r³
    assert np.linalg.norm(dipole_field([0, 0, m], [0, 0, 2 * r])) == pytest.approx(0.08)


def test_earth_field_wuerzburg_2014():
    e = WUERZBURG_2014
    assert np.linalg.norm(e.ned) == pytest.approx(0.486, abs=5e-4)
    assert e.inclination == pytest.approx(65.5, abs=0.2)
    assert e.declination == 2.3


def test_saturation_reads_minus_4096():
    b = np.array([[5.0, 0.1, -6.0], [4.6, -4.69, 4.69], [-10.0, 0.2, 0.3]])
    r = mag_reading(b, LSM303DLHC_MAG)
    assert r[0, 0] * 400 == -4096 and r[0, 2] * 355 == pytest.approx(-4096)
    assert r[0, 1] == 0.1
    assert r[1, 0] == 4.6 and r[1, 1] == pytest.approx(-4.69, abs=1.3e-3)  # inside ±4.7 G: no overflow
    assert r[2, 0] * 400 == -4096  # either sign overflows to −4096
    # a magnet at 1.5 cm saturates the sensor through the whole chain fields → reading
    b_mag = external_field(
        np.zeros(1),
        np.zeros((1, 3)),
        WUERZBURG_2014,
        magnets=[SB.Magnet(moment=(0.04, 0.0, 0.0), path=lambda t: np.tile([-0.015, 0, 0], (len(t), 1)))],
    )
    reading = mag_reading(WUERZBURG_2014.ned + b_mag, LSM303DLHC_MAG)
    assert reading[0, 0] == -4096 / 400


def tool_and_magnet(seed):
    rng = np.random.default_rng(seed)
    tool = SB._tool_visit(rng, PLIERS, 16.0, 17.2, distance=0.06)  # as quad_tools places the pliers
    magnet = SB._magnet_visit(rng, 21.0, 22.3)  # and the magnet at 5 cm
    p = np.zeros((1, 3))
    bt = external_field(np.array([16.6]), p, WUERZBURG_2014, tools=[tool])[0]
    bm = external_field(np.array([21.6]), p, WUERZBURG_2014, magnets=[magnet])[0]
    return bt, bm


def effect(b):
    e = WUERZBURG_2014.ned
    total = e + b
    angle = math.acos(np.dot(e, total) / np.linalg.norm(e) / np.linalg.norm(total))
    rel = abs(np.linalg.norm(total) - np.linalg.norm(e)) / np.linalg.norm(e)
    heading = math.atan2(total[1], total[0]) - math.atan2(e[1], e[0])
    return angle, rel, abs(heading)


@pytest.mark.parametrize("seed", SEEDS)
def test_magnet_changes_the_field_far_more_than_a_tool_and_a_tool_bends_it(seed):
    bt, bm = tool_and_magnet(seed)
    assert np.linalg.norm(bm) > 8 * np.linalg.norm(bt), (bm, bt)
    assert np.linalg.norm(bm) > 0.3  # a magnet at 5 cm: comparable to the Earth field
    angle, rel, heading = effect(bt)
    assert angle > rel, (angle, rel)  # direction (rad) changes more than |B| (relative)
    assert heading > 2 * rel, (heading, rel)  # the heading most of all
    assert math.degrees(heading) > 2.0  # and visibly


def test_tool_field_is_induced_by_the_earth_field():
    tool = SB.Tool(volume=PLIERS["volume"], chi_axial=30.0, chi_transverse=2.0, axis=(1, 0, 0), path=None)
    assert np.allclose(tool.moment(2 * WUERZBURG_2014.ned), 2 * tool.moment(WUERZBURG_2014.ned))
    assert np.allclose(tool.moment(np.zeros(3)), 0.0)
    m = tool.moment(WUERZBURG_2014.ned)
    assert m[0] / (30.0 * WUERZBURG_2014.horizontal) == pytest.approx(m[2] / (2.0 * WUERZBURG_2014.down))


def test_static_magnet_disturbance_is_labelled():
    log = emu("static_magnet", 0)
    d = log.array("truth_disturbed")
    t = log.t
    assert d[(t > 245) & (t < 255)].all()  # held at 5 cm from 240 s for 20 s
    assert not d[t < 20].any() and not d[t > 265].any()
    assert 0.05 < d.mean() < 0.3
    assert (log.array("filter_mode") == MODE_FAILED).any()


def test_quad_tools_timeline():
    log = emu("quad_tools", 0)
    d, t = log.array("truth_disturbed"), log.t
    for t0, t1 in ((16.2, 17.0), (21.2, 22.2), (50.2, 51.2)):
        assert d[(t > t0) & (t < t1)].all(), (t0, t1)
    assert not d[(t > 25) & (t < 45)].any()
    assert not d[t < 14].any()


# ---- tilt: the geometry of the forward model ---------------------------------------------
@pytest.mark.parametrize("name,seed", [("quad_external_turns", 0), ("quad_external_turns", 1), ("flight", 0)])
def test_corrected_tilt_compensation_returns_the_true_heading(name, seed):
    log = emu(name, seed, ideal=True)
    roll, pitch = log.array("truth_roll"), log.array("truth_pitch")
    assert max(np.abs(roll).max(), np.abs(pitch).max()) > 5.0  # really tilted
    h = tilt_compensated_heading(log.mag(), roll, pitch, "corrected")
    assert np.abs(wrap(h - log.array("truth_yaw"))).max() < 1e-3
    wrong = tilt_compensated_heading(log.mag(), roll, pitch, "thesis")
    assert np.abs(wrap(wrong - log.array("truth_yaw"))).max() > 5.0


def test_external_turns_tilt_within_the_ball_joint():
    for seed in (0, 1, 2):
        log = emu("quad_external_turns", seed)
        tilt = np.maximum(np.abs(log.array("truth_roll")), np.abs(log.array("truth_pitch")))
        assert 5.0 < tilt.max() <= 30.0


def test_firmware_attitude_is_its_own_estimate():
    log = emu("flight", 0)
    err = log.array("roll") - log.array("truth_roll")
    airborne = (log.t > 15) & (log.t < 220)
    assert 0.05 < np.sqrt(np.mean(err[airborne] ** 2)) < 5.0
    assert not np.array_equal(log.array("roll"), log.array("truth_roll"))


# ---- replay: fidelity and the filter against truth --------------------------------------
def replay_logged(path):
    log = read_i8quatplay(path)
    params = FilterParams.from_dict(log.meta["firmware_params"])
    cal = Calibration.from_dict(log.meta["calibration"])
    out = ThesisFilter(params, cal).update(log.t, log.gyro(), log.mag(), log.array("roll"), log.array("pitch"))
    return log, out


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_replay_fidelity(name, tmp_path):
    sc = SCENARIOS[name]
    dialect = "de" if len(name) % 2 else "en"
    log = emu(name, 3, min(sc.duration, 60.0))
    path = write_log(log, tmp_path / f"{name}.csv", dialect=dialect)
    back, out = replay_logged(path)
    assert len(back) == len(log)
    err = np.abs(out["yaw"] - back.array("yaw_filtered"))
    assert err.max() <= 1e-6, err.max()
    assert np.abs(out["yaw_gyro"] - back.array("yaw_unfiltered")).max() <= 1e-6
    assert np.abs(out["mag_angle"] - back.array("mag_angle")).max() <= 1e-6
    # inputs came back bit for bit
    for col in ("gyro_x", "gyro_y", "gyro_z", "mag_x", "mag_y", "mag_z", "roll", "pitch"):
        assert np.array_equal(back.array(col), log.array(col)), col


@pytest.mark.parametrize("name", ["static_magnet", "flight", "quad_unfiltered_control"])
def test_replay_fidelity_full_length(name, tmp_path):
    path = write_log(emu(name, 0), tmp_path / f"{name}.csv")
    back, out = replay_logged(path)
    assert np.abs(out["yaw"] - back.array("yaw_filtered")).max() <= 1e-6
    modes = back.array("filter_mode")
    expect = np.where(out["passed"], MODE_PASSED, np.where(out["failed"] > 0, MODE_FAILED, MODE_NOT_READY))
    assert np.array_equal(modes, expect)


@pytest.mark.parametrize("seed", (0, 1, 2))
def test_thesis_filter_beats_gyro_on_static_magnet(seed, tmp_path):
    path = write_log(emu("static_magnet", seed), tmp_path / "static_magnet.csv")
    log, out = replay_logged(path)
    truth = log.array("truth_yaw") - log.array("truth_yaw")[0]
    gyro_err = abs(out["yaw_gyro"][-1] - truth[-1])
    thesis_err = abs(out["yaw"][-1] - truth[-1])
    assert thesis_err < gyro_err, (thesis_err, gyro_err)
    assert gyro_err > 2.0


def test_calibration_old_versus_current():
    """§5.3.5: the §5.2 calibration leaves the frame's hard iron (> 50° errors), the
    current one not; replaying the same data with either shows it (Abb. 41/42)."""
    log = emu("quad_calibration", 0)
    cals = log.meta["calibrations"]
    assert log.meta["calibration"] == cals["old"] and cals["firmware"] == "old"
    params = FilterParams.from_dict(log.meta["firmware_params"])
    dev = {}
    for which in ("old", "current"):
        out = ThesisFilter(params, Calibration.from_dict(cals[which])).update(
            log.t, log.gyro(), log.mag(), log.array("roll"), log.array("pitch")
        )
        dev[which] = np.abs(wrap(out["mag_angle"] - out["mag_angle"][0] - out["yaw_gyro"])).max()
    assert dev["old"] > 50.0 and dev["current"] < 0.6 * dev["old"], dev
    true_hard = np.asarray(QUAD_TEST.iron.hard)
    assert np.allclose(cals["current"]["hard_iron"], true_hard, atol=0.01)


# ---- determinism, API, sidecar ----------------------------------------------------------
def test_same_seed_same_file_other_seed_other_noise(tmp_path):
    a = write_log(emulate("quad_tools", seed=5, duration=20), tmp_path / "a.csv")
    b = write_log(emulate("quad_tools", seed=5, duration=20), tmp_path / "b.csv")
    assert a.read_bytes() == b.read_bytes()
    assert sidecar_path(a).read_bytes() == sidecar_path(b).read_bytes()
    c = emulate("quad_tools", seed=6, duration=20)
    la = read_i8quatplay(a)
    for col in ("gyro_z", "mag_x", "acc_z"):
        x, y = la.array(col), c.array(col)
        assert np.mean(x != y) > 0.5, col
    # the noise differs, not just an offset: sample-to-sample changes differ
    assert not np.allclose(np.diff(la.array("gyro_z")), np.diff(c.array("gyro_z")))


def test_shorter_duration_is_a_prefix_of_the_run():
    short, full = emulate("static_magnet", seed=2, duration=60), emu("static_magnet", 2)
    for col in ("truth_yaw", "truth_disturbed"):
        assert np.array_equal(short.array(col), full.array(col)[: len(short)])


def test_catalogue():
    names = [s.name for s in list_scenarios()]
    assert set(names) == {
        "noise_mean_filter",
        "static",
        "static_strong_drift",
        "static_magnet",
        "rotations",
        "rotations_magnet",
        "quad_unfiltered_control",
        "quad_static",
        "quad_tools",
        "quad_external_turns",
        "quad_calibration",
        "flight_static",
        "flight",
        "gyro_drift",
        "motor_noise",
        "dcm_static",
        "dcm_magnet",
    }
    for s in list_scenarios():
        assert s.figure.startswith("Abb.") and s.section.startswith("§") and s.description and s.thesis
        preset = {"§5.2": "tab4", "§5.3": "tab5", "§5.4": "tab6"}.get(s.section[:4])
        if preset:
            assert s.preset == preset, s.name
        assert 1.0 <= s.short_duration <= s.duration
    assert SCENARIOS["static"].thesis == {"unfiltered_drift_deg_300s": 5.0, "filtered_drift_deg_300s": 0.5}
    assert SCENARIOS["flight"].thesis["filtered_error_deg"] == 2.5
    assert SCENARIOS["flight"].thesis["unfiltered_error_deg"] == 2.0
    assert SCENARIOS["quad_unfiltered_control"].thesis["vehicle_turn_deg_300s"] == 90.0


def test_sidecar_contract():
    log = emu("quad_tools", 0)
    m = log.meta
    assert set(m) >= {"calibration", "firmware_params", "firmware", "scenario", "seed", "emulator", "declination"}
    assert FilterParams.from_dict(m["firmware_params"]) == FilterParams.preset("tab5")
    Calibration.from_dict(m["calibration"])
    assert m["firmware"]["control_yaw"] == "filtered"
    assert m["scenario"]["name"] == "quad_tools" and m["scenario"]["figure"] == "Abb. 39"
    assert m["declination"] == 2.3 and m["seed"] == 0
    src = m["emulator"]["sources"]
    assert all(" — " in v and v.split(" — ", 1)[1] for v in src.values())
    for key in (
        "vehicle.gyro.noise_density",
        "vehicle.mag.gain_xy",
        "vehicle.mag.noise",
        "vehicle.gyro.temp_coeff",
        "vehicle.gyro.vibration_bias",
        "vehicle.motors.ac_noise_increase",
        "earth.total",
        "layout.magnet_moment",
    ):
        assert key in src, key
    assert "thesis §5.3.1" in src["vehicle.gyro.vibration_bias"]
    assert set(log.columns) <= set(COLUMNS)
    assert {"truth_yaw", "truth_pitch", "truth_roll", "truth_disturbed", "yaw_filtered", "filter_mode"} <= set(
        log.columns
    )


def test_readings_are_sensor_digits():
    log = emu("static", 1, 30.0)
    gz = log.array("gyro_z") * 1000 / 70
    assert np.abs(gz - np.rint(gz)).max() < 1e-6
    mx = log.array("mag_x") * 400
    assert np.abs(mx - np.rint(mx)).max() < 1e-6
    mz = log.array("mag_z") * 355
    assert np.abs(mz - np.rint(mz)).max() < 1e-4
    assert np.all(np.diff(log.t) == pytest.approx(0.01))


@pytest.mark.parametrize("bad", [0, -5, float("nan"), float("inf"), 1e6, "long"])
def test_bad_duration_is_one_clear_error(bad):
    with pytest.raises(YawtuneError, match="duration"):
        emulate("static", duration=bad)


def test_unknown_scenario_and_bad_seed():
    with pytest.raises(YawtuneError, match="unknown scenario 'statik'.*static"):
        emulate("statik")
    for bad in (-1, 1.5, "x"):
        with pytest.raises(YawtuneError, match="seed"):
            emulate("static", seed=bad, duration=2)


# ---- CLI --------------------------------------------------------------------------------
def test_cli_scenarios(run):
    import json

    code, out, err = run("scenarios", "--json")
    assert code == 0 and err == ""
    items = json.loads(out)
    assert [i["name"] for i in items] == list(SCENARIOS)
    assert items[[i["name"] for i in items].index("static")]["thesis"]["filtered_drift_deg_300s"] == 0.5
    code, out, err = run("scenarios")
    assert code == 0
    for name in SCENARIOS:
        assert name in out
    assert "Abb. 39" in out and "§5.3.3" in out


def test_cli_emulate_writes_a_readable_log(run, tmp_path):
    out_path = tmp_path / "sub" / "flight.csv"
    code, out, err = run("emulate", "flight", "--seed", "4", "--duration", "12", "--out", out_path, "--dialect", "en")
    assert code == 0, err
    assert "wrote" in out and "Abb. 45/46" in out
    log = read_i8quatplay(out_path)
    assert len(log) == 1200 and log.meta["seed"] == 4 and log.meta["scenario"]["name"] == "flight"
    assert out_path.read_text().splitlines()[0].startswith("Zeit [s],")
    ref = emulate("flight", seed=4, duration=12)
    assert np.array_equal(log.array("yaw_filtered"), ref.array("yaw_filtered"))


@pytest.mark.parametrize(
    "args,match",
    [
        (("emulate", "nonsense"), "unknown scenario 'nonsense'"),
        (("emulate", "static", "--duration", "0"), "--duration"),
        (("emulate", "static", "--dialect", "fr"), "--dialect 'fr'"),
        (("emulate",), "give a scenario NAME"),
        (("emulate", "static", "--all", "x"), "--all DIR"),
        (("emulate", "static", "--seed", "-2"), "seed"),
    ],
)
def test_cli_emulate_bad_input(run, tmp_path, monkeypatch, args, match):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(*args)
    assert code == 2 and out == "" and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and match in err, err
    assert list(tmp_path.iterdir()) == []


# ---- scenario fidelity -------------------------------------------------------------------
def test_static_strong_drift_is_strong_in_every_seed():
    """Abb. 32: the board creeps 1.5–2.5° during the bias measurement, either way, so the
    unfiltered drift is several times Abb. 31's ≈5° in every seed (measured seeds 1–10:
    |drift| 16–44°, mean 29°)."""
    drifts = [end_value(emulate("static_strong_drift", seed=s), "yaw_unfiltered") for s in range(1, 11)]
    assert min(abs(d) for d in drifts) > 12.0
    assert any(d > 0 for d in drifts) and any(d < 0 for d in drifts)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_quad_unfiltered_control_one_detection_near_180_s_and_the_gap(seed):
    """Abb. 37: one failed test near 180 s (the field change of the bench magnet) and a
    gap of the magnetic minus the filtered angle afterwards (thesis 10–15°; measured
    seeds 1–5: 14.2–17.5°)."""
    log = emu("quad_unfiltered_control", seed)
    t, mode = log.t, log.array("filter_mode")
    ends = np.arange(9, len(t), 10)
    fails = t[ends][mode[ends] == MODE_FAILED]
    assert len(fails) == 1 and 170.0 < fails[0] < 190.0
    gap = log.array("mag_angle") - log.array("yaw_filtered")
    before = gap[int(fails[0] * 100) - 500]
    assert 12.0 < abs(gap[-1] - before) < 20.0


@pytest.mark.parametrize("seed", [1, 2])
def test_dcm_magnet_intervals_in_the_truth(seed):
    log = emu("dcm_magnet", seed)
    t, d = log.t, log.array("truth_disturbed") > 0.5
    labels = [e["label"] for e in log.meta["scenario"]["events"]]
    assert labels == ["magnet at ≈10 cm", "steel screwdriver"]
    assert d[(t > 17) & (t < 33)].all() and d[(t > 52) & (t < 68)].all()
    assert not d[(t < 12) | ((t > 38) & (t < 47)) | (t > 73)].any()


def test_control_yaw_counterfactual_same_physics():
    """The flight controlled by the unfiltered yaw instead: the same seed and physics
    (identical until the controller acts), a different vehicle yaw afterwards."""
    a = emulate("flight", seed=1, duration=20.0)
    b = emulate("flight", seed=1, duration=20.0, control_yaw="unfiltered")
    assert b.meta["firmware"]["control_yaw"] == "unfiltered"
    t = a.t
    before = t < 9.0  # the yaw control acts from take-off (10 s)
    np.testing.assert_array_equal(a.array("truth_yaw")[before], b.array("truth_yaw")[before])
    assert np.max(np.abs(a.array("truth_yaw") - b.array("truth_yaw"))) > 0.01
    with pytest.raises(YawtuneError, match="control_yaw"):
        emulate("static", seed=1, duration=5.0, control_yaw="unfiltered")
    with pytest.raises(YawtuneError, match="control_yaw"):
        emulate("flight", seed=1, duration=5.0, control_yaw="truth")


def _chunked_python_loop(plant, firmware, t, acc, chunk, estimate):
    """The control loop as Python drove it before it was compiled: Plant.advance and
    Firmware.step (the core's ThesisFilter.update) per chunk, the estimate set after each."""
    from yawtune.emulator import _loop

    key = {_loop.ESTIMATE_FILTERED: "yaw", _loop.ESTIMATE_UNFILTERED: "yaw_gyro"}.get(estimate)
    bias_z = float(firmware.calibration.gyro_bias[2])
    parts = []
    for i0 in range(0, t.shape[0], chunk):
        i1 = min(t.shape[0], i0 + chunk)
        plant.advance(i0, i1, bias_z)
        parts.append(firmware.step(t[i0:i1], plant.out_gyro[i0:i1], plant.out_mag[i0:i1], acc[i0:i1]))
        if key:
            plant.set_estimate(float(parts[-1][key][-1]))
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


@pytest.mark.parametrize("variants", [{}, {"ref_criterion": True, "guard": True}, {"sum_db": "signed", "period": 1},
                                      {"blend": "time_constant", "bias_estimation": True, "lag_align": True}])
@pytest.mark.parametrize("name, control_yaw", [("quad_static", "scenario"), ("flight", "unfiltered"),
                                               ("quad_external_turns", "scenario"), ("static_magnet", "scenario")])
def test_the_compiled_control_loop_is_the_chunked_python_loop_bit_for_bit(name, control_yaw, variants, monkeypatch):
    import dataclasses

    from yawtune.emulator import _loop

    params = dataclasses.replace(FilterParams.preset("tab6"), **variants)
    compiled = emulate(name, seed=4, duration=40.0, params=params, control_yaw=control_yaw).data
    monkeypatch.setattr(_loop, "run_loop", _chunked_python_loop)
    python = emulate(name, seed=4, duration=40.0, params=params, control_yaw=control_yaw).data
    assert list(compiled.columns) == list(python.columns)
    assert compiled.to_numpy().tobytes() == python.to_numpy().tobytes()
    if name != "static_magnet":  # with yaw control the estimate feeds back: the vehicle turned
        assert np.ptp(python["truth_yaw"].to_numpy()) > 0.1
