"""Inputs: malformed BROAD trials, logs given twice, manifests, UTF-16 text, FIFOs, process
substitution and devices are each one line (or read right), and no input file is changed.

Each case runs ``python -m yawtune`` as a real process (helpers in reliability_helpers.py) and
checks the exit status, that stderr is ONE line, that there is no traceback, and that every
input file's checksum is unchanged.
"""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from reliability_helpers import (DATA, LOGS, _broad_like, env, one_line, one_message, snapshot, yawtune)


MALFORMED = {
    "lengths": (dict(imu_acc=np.tile([0.0, 0.0, 9.81], (300, 1))), "the datasets differ in length"),
    "quat-n3": (dict(opt_quat=np.tile([1.0, 0.0, 0.0], (400, 1))), "opt_quat has shape 400×3, expected N×4"),
    "gyr-1d": (dict(imu_gyr=np.zeros(400)), "imu_gyr has shape 400, expected N×3"),
    "gyr-transposed": (dict(imu_gyr=np.zeros((3, 400))), "imu_gyr has shape 3×400, expected N×3 (transposed?"),
    "movement-float": (dict(movement=np.full(400, 0.5)), "movement row 0 is 0.5; it must be 0 or 1"),
    "rate-string": (dict(sampling_rate="fast"), "the sampling_rate attribute is 'fast', not a number"),
    "rate-zero": (dict(sampling_rate=0.0), "the sampling_rate attribute is 0 Hz; it must be a finite rate > 0"),
    "rate-nan": (dict(sampling_rate=float("nan")), "the sampling_rate attribute is nan Hz"),
    "gyr-strings": (dict(imu_gyr=np.array([[b"a", b"b", b"c"]] * 400)), "imu_gyr holds |S1 values, not numbers"),
}


@pytest.mark.parametrize("case", list(MALFORMED))
@pytest.mark.parametrize("command", ["replay", "columns", "benchmark"])
def test_19_2_malformed_broad_files_are_one_line_naming_the_dataset(tmp_path, case, command):
    change, contains = MALFORMED[case]
    d = tmp_path / "broad"
    d.mkdir()
    p = _broad_like(d / "01_trial.hdf5", **change)
    before = snapshot(d)
    args = {"replay": ["replay", p, "-f", "gyro"], "columns": ["columns", p],
            "benchmark": ["benchmark", "broad", d, "-f", "gyro"]}[command]
    code, out, err = yawtune(*args, "--json")
    one_line(code, err, 2, contains=(f"{p}: not a BROAD trial: ", contains))
    assert out == "" and snapshot(d) == before


def test_19_2_a_well_formed_broad_like_file_replays_and_an_n_by_1_movement_is_read(tmp_path):
    p = _broad_like(tmp_path / "ok.hdf5", movement=np.ones((400, 1), dtype=np.uint8))
    code, out, err = yawtune("replay", p, "-f", "gyro", "--json")
    assert code == 0 and "Traceback" not in err, err
    assert json.loads(out)["reference"]["scored_samples"] == 400


@pytest.fixture
def two_names(tmp_path) -> Path:
    shutil.copy(LOGS / "static.csv", tmp_path / "a.csv")
    shutil.copy(LOGS / "static.yawtune.json", tmp_path / "a.yawtune.json")
    shutil.copy(LOGS / "rotations.csv", tmp_path / "b.csv")
    os.link(tmp_path / "a.csv", tmp_path / "hard.csv")
    (tmp_path / "link.csv").symlink_to("a.csv")
    return tmp_path


@pytest.mark.parametrize("args, contains", [
    (["a.csv", "a.csv"], "LOGS a.csv: is given twice (the same file as a.csv); each log counts once"),
    (["a.csv", "b.csv", "./a.csv"], "LOGS a.csv: is given twice"),
    (["a.csv", "hard.csv"], "LOGS hard.csv: is given twice (the same file as a.csv)"),
    (["a.csv", "--holdout", "a.csv"], "--holdout a.csv: is the training log a.csv"),
    (["a.csv", "--holdout", "link.csv"], "--holdout link.csv: is the training log a.csv"),
    (["link.csv", "--holdout", "b.csv", "--holdout", "hard.csv"], "--holdout hard.csv: is the training log link.csv"),
    (["a.csv", "--holdout", "b.csv", "--holdout", "b.csv"], "--holdout b.csv: is held out twice"),
])
def test_19_3_a_log_given_twice_or_held_out_and_trained_on_is_refused(two_names, args, contains):
    before = snapshot(two_names)
    code, out, err = yawtune("optimise", *args, "-n", "2", "--storage", "s.db", "--out", "o.toml", cwd=two_names)
    one_line(code, err, 2, contains=contains)
    assert snapshot(two_names) == before


@pytest.mark.parametrize("entries, contains", [
    ('[[log]]\npath = "a.csv"\n[[log]]\npath = "hard.csv"\nsplit = "held-out"\n',
     "log 2 (hard.csv): the same file as log 1"),
    ('[[log]]\npath = "a.csv"\ncheckpoints = [[30, 1e6]]\n',
     "checkpoints '30:1e+06': the heading change must be a number of degrees within ±3600"),
    ('[[log]]\npath = "a.csv"\ncheckpoints = ["30:1e6"]\n', "checkpoints '30:1e6': the heading change must be"),
    ('[[log]]\npath = "a.csv"\ncheckpoints = [[30, 0], [30, 45]]\n', "two checkpoints at 30 s (0° and 45°): give one "
     "heading per time"),
    ('[[log]]\npath = "a.csv"\ncheckpoints = "10:0,10:5"\n', "two checkpoints at 10 s (0° and 5°)"),
])
def test_19_3_manifest_duplicates_and_checkpoints_are_checked_as_the_cli_checks_them(two_names, entries, contains):
    (two_names / "m.toml").write_text(entries, encoding="utf-8")
    before = snapshot(two_names)
    code, out, err = yawtune("optimise", "--manifest", "m.toml", "-n", "2", "--storage", "s.db", "--out", "o.toml",
                             cwd=two_names)
    one_line(code, err, 2, contains=("m.toml: log ", contains))
    assert snapshot(two_names) == before


@pytest.mark.parametrize("case, change, contains", [
    ("no-movement", dict(movement=np.zeros(400, dtype=bool)), "no movement samples"),
    ("truth-all-nan", dict(opt_quat=np.full((400, 4), np.nan)), "no optical truth (opt_quat) during the movement"),
    ("truth-zero-rows", dict(opt_quat=np.zeros((400, 4))), "no optical truth (opt_quat) during the movement"),
])
def test_19_3_benchmark_warns_about_a_trial_with_nothing_to_score(tmp_path, case, change, contains):
    d = tmp_path / "broad"
    d.mkdir()
    bad = _broad_like(d / "01_bad.hdf5", **change)
    _broad_like(d / "02_good.hdf5")
    before = snapshot(d)
    code, out, err = yawtune("benchmark", "broad", d, "-f", "gyro", "--json")
    assert code == 0 and err == "", err
    obj = json.loads(out)
    assert obj["warnings"] == [f"{bad}: {contains}" + obj["warnings"][0][len(f"{bad}: {contains}"):]]
    assert "so nothing is scored; the trial is left out of its group's means" in obj["warnings"][0]
    good = [t["heading_rmse"] for t in obj["trials"] if t["trial"] == "02_good"]
    assert [g["heading_rmse"] for g in obj["groups"]] == good and good[0] is not None  # the mean of the scored one
    code, out, err = yawtune("benchmark", "broad", d, "-f", "gyro")
    err = "".join(x + "\n" for x in err.splitlines() if not x.startswith("BROAD trials: "))  # progress, if slow
    text = one_message(code, err, 0, contains=(f"warning: {bad}: {contains}",))
    assert "RuntimeWarning" not in text and "--fix-gaps" not in text
    assert snapshot(d) == before


@pytest.mark.parametrize("command", ["replay", "benchmark"])
def test_19_3_nan_sensor_values_in_a_broad_trial_name_no_option_the_command_lacks(tmp_path, command):
    gyr = np.zeros((400, 3))
    gyr[10:20, 1] = np.nan
    d = tmp_path / "broad"
    d.mkdir()
    p = _broad_like(d / "01_nan.hdf5", imu_gyr=gyr)
    code, out, err = yawtune(*(["replay", p] if command == "replay" else ["benchmark", "broad", d]), "-f", "gyro")
    line = one_line(code, err, 2, contains=(f"{p}: imu_gyr has 10 NaN or infinite value(s), the first at row 10, "
                                            "column y", "must be finite"))
    assert "--fix-gaps" not in line and "RuntimeWarning" not in err


@pytest.mark.parametrize("encoding, name", [("utf-16", "UTF-16LE"), ("utf-16-be", "UTF-16BE"),
                                            ("utf-16-le", "UTF-16LE"), ("utf-32", "UTF-32LE")])
def test_19_3_a_utf16_csv_is_named_with_how_to_save_it(tmp_path, encoding, name):
    p = tmp_path / "wide.csv"
    p.write_bytes((LOGS / "static.csv").read_text(encoding="utf-8").encode(encoding))
    before = snapshot(tmp_path)
    for command in ("replay", "columns"):
        code, out, err = yawtune(command, p)
        one_line(code, err, 2, contains=(f"{p}: the file is {name} text", "yawtune reads UTF-8",
                                         f"iconv -f {name} -t UTF-8"))
    assert snapshot(tmp_path) == before
    if shutil.which("iconv"):  # the command the message gives works
        conv = subprocess.run(["iconv", "-f", name, "-t", "UTF-8", str(p)], capture_output=True, check=True)
        (tmp_path / "u8.csv").write_bytes(conv.stdout)
        code, out, err = yawtune("replay", tmp_path / "u8.csv", "-f", "gyro", "--json")
        assert code == 0 and json.loads(out)["results"][0]["label"] == "gyro", err


# -- 19.4 hangs and races --------------------------------------------------------------------------------
def _fed_fifo(path: Path, source: Path) -> subprocess.Popen:
    """A FIFO at ``path`` that a writer process fills with ``source`` once."""
    os.mkfifo(path)
    return subprocess.Popen(["sh", "-c", f"cat '{source}' > '{path}'"])


@pytest.mark.parametrize("command", [["replay", "-f", "gyro", "--json"], ["columns", "--json"]])
def test_19_4_a_fifo_is_read_once_like_the_file(tmp_path, command):
    shutil.copy(LOGS / "static.csv", tmp_path / "plain.csv")  # without its sidecar, as a pipe has none
    want = yawtune(command[0], tmp_path / "plain.csv", *command[1:])
    writer = _fed_fifo(tmp_path / "fifo.csv", LOGS / "static.csv")
    try:
        code, out, err = yawtune(command[0], tmp_path / "fifo.csv", *command[1:])
    finally:
        writer.kill()
        writer.wait()
    assert code == 0 and err == "", err
    got, expected = json.loads(out), json.loads(want[1])
    for obj in (got, expected):
        obj.pop("log", None), obj.pop("file", None), obj.pop("sidecar", None)
    assert got == expected
    assert stat.S_ISFIFO(os.lstat(tmp_path / "fifo.csv").st_mode)


@pytest.mark.skipif(not shutil.which("bash"), reason="process substitution <(…) needs bash")
@pytest.mark.parametrize("source", [LOGS / "static.csv", DATA / "small_de.csv"])
def test_19_4_process_substitution_is_read_once(tmp_path, source):
    cmd = f"'{sys.executable}' -m yawtune replay <(cat '{source}') -f gyro --json"
    p = subprocess.run(["bash", "-c", cmd], env=env(), capture_output=True, text=True, timeout=180)
    assert p.returncode == 0 and p.stderr == "", p.stderr
    shutil.copy(source, tmp_path / "plain.csv")  # without its sidecar, as a pipe has none
    direct = yawtune("replay", tmp_path / "plain.csv", "-f", "gyro", "--json")
    assert json.loads(p.stdout)["samples"] == json.loads(direct[1])["samples"] > 0
    assert json.loads(p.stdout)["results"][0]["scores"] == json.loads(direct[1])["results"][0]["scores"]


def test_19_4_process_substitution_errors_name_the_pipe_not_a_temporary_copy():
    cmd = f"'{sys.executable}' -m yawtune replay <(head -c 300 '{LOGS / 'static.csv'}') -f gyro"
    p = subprocess.run(["bash", "-c", cmd], env=env(), capture_output=True, text=True, timeout=180)
    line = one_line(p.returncode, p.stderr, 2, contains=("/dev/fd/", "the file has a header but no data rows"))
    assert "yawtune-stream-" not in line


@pytest.mark.parametrize("device", ["/dev/zero", "/dev/null"])
@pytest.mark.parametrize("command", ["replay", "columns", "calibrate"])
def test_19_4_a_device_as_a_log_is_refused_at_once(device, command):
    t0 = time.monotonic()
    code, out, err = yawtune(command, device)
    one_line(code, err, 2, contains=(f"{device}: is a character device, not a log file",))
    assert time.monotonic() - t0 < 30 and stat.S_ISCHR(os.stat(device).st_mode)
