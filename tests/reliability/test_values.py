"""Values: absurd sensor cells, non-finite scales, options a command would drop, gyro bias,
``mean_size`` longer than the log, numbers beyond their type and seeds beyond 32 bits.

Each case runs ``python -m yawtune`` as a real process (helpers in reliability_helpers.py) and
checks the exit status, that stderr is ONE line, that there is no traceback, and that every
input file's checksum is unchanged.
"""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import numpy as np
import pytest

from reliability_helpers import (DATA, LOGS, checksums, one_line, one_message, yawtune)


# -- 3. non-finite or absurd sensor values --------------------------------------------------------------
def _csv_with(tmp_path: Path, column: str, value: str, row: int = 40) -> Path:
    text = (LOGS / "static.csv").read_text(encoding="utf-8").splitlines()
    header = text[0].split(";")
    j = next(i for i, h in enumerate(header) if h.startswith(column))
    cells = text[row].split(";")
    cells[j] = value
    text[row] = ";".join(cells)
    p = tmp_path / "absurd.csv"
    p.write_text("\n".join(text) + "\n", encoding="utf-8")
    return p


@pytest.mark.parametrize("column, value, bound, command", [
    ("gyro_z", "1e308", "±200000 deg/s", ["replay", "-f", "thesis"]),
    ("gyro_z", "1e308", "±200000 deg/s", ["replay", "--json"]),  # was a traceback: no valid JSON for 1e308²
    ("gyro_z", "-1e308", "±200000 deg/s", ["optimise", "-n", "2"]),  # was '# train rmse = inf'
    ("mag_x", "5e307", "±800 G", ["calibrate", "--method", "minmax"]),  # was hard_iron = [5e+307, …]
    ("mag_x", "-900", "±800 G", ["replay", "--json"]),
    ("acc_z", "1700", "±1600 g", ["replay", "-f", "thesis"]),
])
def test_3_absurd_sensor_cells_are_a_one_line_error_naming_line_and_column(tmp_path, column, value, bound,
                                                                           command):
    p = _csv_with(tmp_path, column, value, row=40)
    before = checksums(tmp_path)
    code, out, err = yawtune(command[0], p, *command[1:], "--out", tmp_path / ("o.toml" if command[0] != "replay"
                                                                                else "o.csv"))
    one_line(code, err, 2, contains=(f"{p}: line 41, column '{column}", "beyond the physical bound", bound))
    assert out == "" and checksums(tmp_path) == before


@pytest.mark.parametrize("scale", ["inf", "nan", "0"])
def test_3_a_mapping_scale_that_is_not_finite_is_refused(tmp_path, scale):
    log = tmp_path / "raw.csv"
    log.write_text("t,counts\n0,1\n0.01,2\n", encoding="utf-8")
    mapping = tmp_path / "map.toml"
    mapping.write_text(f'[columns]\ncounts = {{ name = "gyro_z", scale = {scale} }}\n', encoding="utf-8")
    before = checksums(tmp_path)
    for command in ("columns", "replay"):
        code, out, err = yawtune(command, log, "--mapping", mapping, "--json")
        one_line(code, err, 2, contains=(str(mapping), "column 'counts': scale must be a finite number other than 0"))
        assert out == ""
    assert checksums(tmp_path) == before


def test_3_broad_trial_beyond_the_bound_is_refused(tmp_path):
    h5py = pytest.importorskip("h5py")
    p = tmp_path / "trial.hdf5"
    n = 500
    with h5py.File(p, "w") as h:
        h.attrs["sampling_rate"] = 100.0
        gyr = np.zeros((n, 3))
        gyr[7, 2] = 4000.0  # rad/s: 229 183 deg/s
        h["imu_gyr"] = gyr
        h["imu_acc"] = np.tile([0.0, 0.0, 9.81], (n, 1))
        h["imu_mag"] = np.tile([20.0, 0.0, -40.0], (n, 1))
    before = checksums(p)
    code, _, err = yawtune("replay", p, "-f", "gyro", "--json")
    one_line(code, err, 2, contains=(str(p), "row 7, column 'gyro_z'", "beyond the physical bound ±200000 deg/s"))
    assert checksums(p) == before


# -- 4. options never silently ignored ------------------------------------------------------------------
@pytest.mark.parametrize("args, contains", [
    (["--checkpoint", "99999:0"], ("--reference auto scores against it", "would ignore the --checkpoint")),
    (["-r", "mag", "--checkpoint", "10:0"], ("--reference mag scores against the magnetometer",)),
    (["-r", "checkpoint", "--checkpoint", "30:1e20"], ("--checkpoint '30:1e20'", "within ±3600")),
    (["-r", "checkpoint", "--checkpoint", "nan:0"], ("--checkpoint 'nan:0'", "TIME:HEADING")),
])
def test_4_replay_options_that_would_be_dropped_are_refused(args, contains):
    log = LOGS / "static_magnet.csv"  # has ground truth
    before = checksums(log, LOGS / "static_magnet.yawtune.json")
    code, _, err = yawtune("replay", log, "-f", "gyro", *args)
    one_line(code, err, 2, contains=contains)
    assert checksums(log, LOGS / "static_magnet.yawtune.json") == before


def test_4_truth_with_clean_windows_is_applied_and_says_so():
    code, out, err = yawtune("replay", LOGS / "static_magnet.csv", "-f", "gyro", "-r", "truth", "--clean", "0:10",
                             "--json")
    assert code == 0 and err == "", err
    ref = json.loads(out)["reference"]
    assert ref["label"] == "truth (clean windows)" and ref["scored_samples"] == 1001  # 0…10 s at 100 Hz


@pytest.mark.parametrize("option", [["--clean", "0:10"], ["--checkpoint", "5:0"]])
def test_4_optimise_refuses_what_a_truth_log_or_the_suite_would_ignore(tmp_path, option):
    code, _, err = yawtune("optimise", "--scenario", "static", "--duration", "5", "-n", "2", *option,
                           "--storage", tmp_path / "s.db", "--out", tmp_path / "b.toml")
    one_line(code, err, 2, contains=(option[0], "the emulated suite is scored against its truth"))
    code, _, err = yawtune("optimise", LOGS / "static_magnet.csv", "-n", "2", "--checkpoint", "5:0",
                           "--storage", tmp_path / "s.db", "--out", tmp_path / "b.toml")
    one_line(code, err, 2, contains=("the log has ground truth", "--checkpoint TIME:HEADING would be ignored"))
    assert not (tmp_path / "s.db").exists() and not (tmp_path / "b.toml").exists()


# -- 5. gyro bias from still segments -------------------------------------------------------------------
def test_5_calibrate_takes_the_gyro_bias_from_the_still_segments():
    log = LOGS / "quad_calibration.csv"
    before = checksums(log, LOGS / "quad_calibration.yawtune.json")
    code, out, err = yawtune("calibrate", log, "--method", "minmax", "--json")
    assert code == 0 and err == "", err
    got = json.loads(out)
    true_bias = json.loads((LOGS / "quad_calibration.yawtune.json").read_text())["calibration"]["gyro_bias"]
    # the first 2000 samples (the vehicle turning, z std 11.2 deg/s) gave +8.94 deg/s on z
    assert abs(got["gyro_bias"][2] - true_bias[2]) < 0.1, (got["gyro_bias"], true_bias)
    assert np.allclose(got["gyro_bias"], true_bias, atol=0.1)
    assert re.fullmatch(r"\d+ still segment\(s\), \d+\.\d s", got["gyro_bias_from"]), got["gyro_bias_from"]
    assert checksums(log, LOGS / "quad_calibration.yawtune.json") == before


def test_5_calibrate_refuses_a_log_without_a_still_segment_unless_a_bias_is_given(tmp_path):
    p = DATA / "framed_en.csv"  # 3 s, turning all the time
    before = checksums(p)
    code, _, err = yawtune("calibrate", p, "--method", "minmax")
    one_line(code, err, 2, contains=(str(p), "no still segment", "--gyro-bias X,Y,Z"))
    code, out, err = yawtune("calibrate", p, "--method", "minmax", "--gyro-bias", "0.5,-0.25,1", "--json")
    assert code == 0 and err == "", err
    assert json.loads(out)["gyro_bias"] == [0.5, -0.25, 1.0] and json.loads(out)["gyro_bias_from"] == "given"
    assert checksums(p) == before


def test_5_replay_warns_when_its_first_2000_samples_are_not_still():
    p = DATA / "framed_en.csv"  # no calibration with it: the bias comes from its start, which turns
    code, out, err = yawtune("replay", p, "-f", "thesis", "--clean", "0:2")
    # the bias warning comes first; the set's not-ready warning follows (docs/scoring.md)
    first, _, rest = err.partition("\nwarning:")  # (a long path may wrap right after the word)
    assert "not ready for" in rest, err
    line = one_message(code, first + "\n", 0, contains=("warning: the gyro bias is the mean of the first 2000 samples",
                                                         "not still"))
    assert line.endswith("give the bias with a calibration file from `yawtune calibrate`")
    code, _, err = yawtune("replay", LOGS / "static.csv", "-f", "thesis")  # still at the start: no warning
    assert code == 0 and "not still" not in err


# -- 6. mean_size longer than the log -------------------------------------------------------------------
def test_6_mean_size_longer_than_the_log_is_explained():
    p = DATA / "small_de.csv"  # 500 samples
    code, out, err = yawtune("replay", p, "-f", "thesis", "--set", "mean_size=9000", "--json")
    assert code == 0 and err == "", err
    obj = json.loads(out)
    # every set is scored on the same samples: this one as the gyro it stays (docs/scoring.md)
    assert obj["results"][0]["scores"]["scored_samples"] == 500 and obj["results"][0]["scores"]["not_ready"] == 1.0
    assert obj["warnings"] == ["thesis[tab4+set]: mean_size 9000 (+ period 10) samples is longer than the log "
                               "(500 samples): the filter never becomes ready, so its scores are those of its "
                               "gyro-only warm-up; lower mean_size"]
    code, out, err = yawtune("replay", p, "-f", "thesis", "--set", "mean_size=9000")
    one_message(code, err, 0, contains="warning: thesis[tab4+set]: mean_size 9000")


# -- 19.2 tracebacks: values beyond their type, seeds beyond 32 bits, malformed BROAD files ---------------
@pytest.mark.parametrize("setting, shown", [
    ("mean_size=inf", "mean_size = 'inf' is out of range"), ("mean_size=1e999", "mean_size = '1e999' is out of range"),
    ("period=inf", "period = 'inf' is out of range"), ("ref_timeout=inf", "ref_timeout = 'inf' is out of range"),
    ("period=-inf", "period = '-inf' is out of range"), ("mean_size=nan", "mean_size = 'nan' is out of range"),
])
def test_19_2_set_values_beyond_an_integer_are_one_line(setting, shown):
    code, out, err = yawtune("replay", LOGS / "static.csv", "-f", "thesis", "--set", setting)
    one_line(code, err, 2, contains=(f"--set {setting}", f"parameter {shown}", "an integer from"))
    assert out == ""


@pytest.mark.parametrize("item, contains", [
    ("mean_size=inf", "parameter mean_size = 'inf' is out of range"),
    ("mean_size=1:inf", "LOW and HIGH must be finite"), ("mean_size=1:1e999", "LOW and HIGH must be finite"),
    ("period=inf", "parameter period = 'inf' is out of range"),
])
def test_19_2_param_values_beyond_an_integer_are_one_line(tmp_path, item, contains):
    code, out, err = yawtune("optimise", LOGS / "static.csv", "-n", "2", "--param", item, "--storage",
                             tmp_path / "s.db", "--out", tmp_path / "b.toml")
    one_line(code, err, 2, contains=(f"--param {item!r}", contains))
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("args, contains", [
    (["optimise", "LOG", "--seed", "18446744073709551616"], "at most 2**32 - 1 = 4294967295"),
    (["optimise", "LOG", "--seed", "4294967296"], "at most 2**32 - 1"),
    (["optimise", "LOG", "--seed", "4294967295", "-j", "2"], "with 2 workers at most 4294967294"),
    (["optimise", "LOG", "--seed", "-1"], "a non-negative integer"),
    (["optimise", "--scenario", "static", "--seed", "18446744073709551616"], "at most 2**32 - 1"),
    (["report", "--quick", "--seed", "18446744073709551616", "--out", "r.pdf"], "at most 2**32 - 1"),
])
def test_19_2_seeds_beyond_32_bits_are_refused_before_any_work(tmp_path, args, contains):
    args = [DATA / "small_de.csv" if a == "LOG" else a for a in args]
    if args[0] == "optimise":
        args += ["-n", "3", "--storage", "s.db", "--out", "b.toml", "--no-progress"]
    t0 = time.monotonic()
    code, out, err = yawtune(*args, cwd=tmp_path)
    one_line(code, err, 2, contains=("--seed", contains))
    assert not list(tmp_path.iterdir()) and time.monotonic() - t0 < 20


@pytest.mark.parametrize("args, contains", [
    (["replay", "LOG", "-f", "thesis", "--set", "th_gyro=1_0"], "--set th_gyro=1_0: parameter th_gyro = '1_0' is not"),
    (["replay", "LOG", "-f", "thesis", "--set", "mean_size=1_00"], "parameter mean_size = '1_00' is not a valid"),
    (["replay", "LOG", "-f", "thesis", "--set", "mean_size=true"], "parameter mean_size = 'true' is not a valid"),
    (["optimise", "LOG", "-n", "2", "--param", "th_gyro=0.1:1_0"], "LOW and HIGH must be numbers"),
    (["optimise", "LOG", "-n", "2", "--param", "mean_size=1_0"], "parameter mean_size = '1_0' is not a valid"),
])
def test_19_3_numbers_only_python_reads_are_refused(tmp_path, args, contains):
    args = [LOGS / "static.csv" if a == "LOG" else a for a in args]
    code, out, err = yawtune(*args, "--out", tmp_path / ("b.toml" if args[0] == "optimise" else "r.csv"))
    one_line(code, err, 2, contains=contains)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("marks, contains", [
    (["30:0", "30:45"], "two --checkpoint at 30 s (0° and 45°): give one heading per time"),
    (["30:0,30:0"], "two --checkpoint at 30 s"),
    (["1e5e5:0"], "--checkpoint '1e5e5:0': write it as TIME:HEADING"),
])
def test_19_3_two_checkpoints_at_one_time_are_refused(marks, contains):
    args = [a for m in marks for a in ("--checkpoint", m)]
    code, out, err = yawtune("replay", LOGS / "static.csv", "-f", "gyro", "-r", "checkpoint", *args)
    one_line(code, err, 2, contains=contains)
    assert "RankWarning" not in err and out == ""
