"""Issue 11: nothing a user gives yawtune is lost, and no fault ends in a traceback.

One CLI case (at least) per numbered item of the issue. Each runs ``python -m yawtune``
as a real process and checks the exit status, that stderr is ONE line, that there is no
traceback, and that every input file's checksum is unchanged. The signal cases send real
signals to a real child process.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import shutil
import signal
import socket
import sqlite3
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "tests" / "data"
LOGS = REPO / "logs"


# -- helpers --------------------------------------------------------------------------------------------
def env(**extra) -> dict[str, str]:
    e = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""), COLUMNS="100",
             PYTHONUNBUFFERED="1")
    e.update(extra)
    return e


def yawtune(*args, cwd: Path = REPO, stdout=None, **extra) -> tuple[int, str, str]:
    p = subprocess.run([sys.executable, "-m", "yawtune", *map(str, args)], cwd=cwd, env=env(**extra),
                       stdout=stdout if stdout is not None else subprocess.PIPE, stderr=subprocess.PIPE,
                       text=True, timeout=180)
    return p.returncode, p.stdout or "", p.stderr


def checksums(*paths: Path) -> dict[str, str]:
    """sha256 of every file named, and of every file in the directories named."""
    out = {}
    for p in paths:
        files = sorted(q for q in p.rglob("*") if q.is_file()) if p.is_dir() else [p]
        for f in files:
            out[str(f)] = hashlib.sha256(f.read_bytes()).hexdigest()
    return out


def one_message(code: int, err: str, status: int, *, contains: str | tuple[str, ...] = ()) -> str:
    """A warning or note: one message, which the CLI wraps to the terminal's width (its
    continuation lines are indented); returned with its lines joined."""
    assert "Traceback" not in err, err
    assert code == status, (code, err)
    lines = err.splitlines()
    assert lines and not lines[0].startswith(" ") and all(x.startswith("  ") for x in lines[1:]), err
    text = " ".join(x.strip() for x in lines)
    for part in (contains,) if isinstance(contains, str) else contains:
        assert part in text, (part, text)
    return text


def one_line(code: int, err: str, status: int, *, contains: str | tuple[str, ...] = ()) -> str:
    assert "Traceback" not in err, err
    assert code == status, (code, err)
    lines = err.splitlines()
    assert len(lines) == 1, err
    for text in (contains,) if isinstance(contains, str) else contains:
        assert text in lines[0], (text, lines[0])
    return lines[0]


@pytest.fixture
def victim(tmp_path) -> Path:
    """A copy of a shipped log with its sidecar (the files a careless --out could destroy)."""
    shutil.copy(LOGS / "static.csv", tmp_path / "victim.csv")
    shutil.copy(LOGS / "static.yawtune.json", tmp_path / "victim.yawtune.json")
    return tmp_path / "victim.csv"


def can_unshare() -> bool:
    if not shutil.which("unshare") or not shutil.which("mount"):
        return False
    return subprocess.run(["unshare", "-m", "--propagation", "private", "true"], capture_output=True).returncode == 0


needs_unshare = pytest.mark.skipif(not can_unshare(), reason="unshare -m (a private mount namespace) not permitted "
                                   "here; a read-only bind mount is how these cases make a place unwritable to root")


def in_readonly_mount(target: Path, *args, **extra) -> tuple[int, str, str]:
    """``python -m yawtune ARGS`` with ``target`` bind-mounted read-only (for this child only)."""
    cmd = " ".join([f"mount --bind -o ro '{target}' '{target}' &&", sys.executable, "-m", "yawtune",
                    *[f"'{a}'" for a in map(str, args)]])
    p = subprocess.run(["unshare", "-m", "--propagation", "private", "sh", "-c", cmd], cwd=REPO, env=env(**extra),
                       capture_output=True, text=True, timeout=180)
    return p.returncode, p.stdout, p.stderr


# -- 1. --out onto an input ---------------------------------------------------------------------------
@pytest.mark.parametrize("spelling", ["victim.csv", "./victim.csv", "ABS", "link.csv", "hard.csv"])
def test_1_replay_out_onto_its_input_is_refused(victim, spelling):
    d = victim.parent
    (d / "link.csv").symlink_to(victim)
    os.link(victim, d / "hard.csv")
    before = checksums(d)
    out = str(victim) if spelling == "ABS" else spelling
    code, _, err = yawtune("replay", "victim.csv", "-f", "gyro", "--out", out, cwd=d)
    one_line(code, err, 2, contains=(f"--out {Path(out)}", "is the input", "give another file name"))
    assert checksums(d) == before
    assert (d / "link.csv").is_symlink()  # not replaced by a plain file


@pytest.mark.parametrize("command", [["calibrate", "victim.csv", "--method", "minmax", "--out", "victim.csv"],
                                     ["calibrate", "victim.csv", "--out", "victim.yawtune.json"],
                                     ["optimise", "victim.csv", "-n", "2", "--out", "victim.csv"],
                                     ["optimise", "victim.csv", "-n", "2", "--storage", "journal:victim.csv"],
                                     ["replay", "victim.csv", "--out", "x.csv", "--plot", "x.csv"]])
def test_1_calibrate_and_optimise_out_onto_an_input_or_its_sidecar_are_refused(victim, command):
    d = victim.parent
    before = checksums(d)
    code, _, err = yawtune(*command, cwd=d)
    line = one_line(code, err, 2, contains="--")
    assert "is the input" in line or "use a .png" in line, line
    assert checksums(d) == before


# -- 2. sidecar clashes ---------------------------------------------------------------------------------
def test_2_sidecar_cannot_collide_with_the_output_users_name(tmp_path):
    code, out, err = yawtune("emulate", "static", "--duration", "3", "--out", "foo.json", cwd=tmp_path)
    assert code == 0 and err == "", err
    assert "wrote foo.json and foo.yawtune.json" in out
    side = json.loads((tmp_path / "foo.yawtune.json").read_text(encoding="utf-8"))
    assert side["format"] == "yawtune-sidecar" and side["scenario"]["name"] == "static"
    assert (tmp_path / "foo.json").read_text(encoding="utf-8").startswith("Zeit [s];")  # the CSV, whole


def test_2_replay_json_into_x_json_leaves_the_sidecar_alone(victim):
    d = victim.parent
    before = checksums(victim, d / "victim.yawtune.json")
    with open(d / "victim.json", "w", encoding="utf-8") as fh:  # what `… --json > victim.json` does
        code, _, err = yawtune("replay", "victim.csv", "-f", "thesis", "--json", cwd=d, stdout=fh)
    assert code == 0 and "Traceback" not in err and err == "", err
    obj = json.loads((d / "victim.json").read_text(encoding="utf-8"))
    assert obj["results"][0]["label"] == "thesis[firmware]"  # the sidecar's firmware parameters were read
    assert checksums(victim, d / "victim.yawtune.json") == before


def test_2_emulate_out_whose_sidecar_is_the_csv_is_refused(tmp_path):
    (tmp_path / "x.csv").write_text("keep me\n")
    (tmp_path / "x.yawtune.json").symlink_to(tmp_path / "x.csv")
    before = checksums(tmp_path / "x.csv")
    code, _, err = yawtune("emulate", "static", "--duration", "3", "--out", "x.csv", cwd=tmp_path)
    one_line(code, err, 2, contains=("--out x.csv", "the CSV and its sidecar", "would be one file"))
    assert checksums(tmp_path / "x.csv") == before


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
    line = one_message(code, err, 0, contains=("warning: the gyro bias is the mean of the first 2000 samples",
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


# -- 7. unwritable outputs, before any work -------------------------------------------------------------
@pytest.mark.parametrize("command, shown", [
    (["replay", "NOLOG.csv", "--out", "/proc/x.csv"], "--out /proc/x.csv"),
    (["replay", "NOLOG.csv", "--plot", "/proc/self/x.png"], "--plot /proc/self/x.png"),
    (["calibrate", "NOLOG.csv", "--out", "/sys/x.toml"], "--out /sys/x.toml"),
    (["replay", "NOLOG.csv", "--out", "FILE/x.csv"], "is not a directory"),
    (["emulate", "static", "--out", "/proc/a.csv"], "--out /proc/a.csv"),
    (["emulate", "--all", "/proc/logs"], "--all /proc/logs"),
    (["optimise", "NOLOG.csv", "--out", "/proc/best.toml"], "--out /proc/best.toml"),
])
def test_7_unwritable_outputs_are_refused_before_any_work(tmp_path, command, shown):
    (tmp_path / "FILE").write_text("a file, not a directory")
    before = checksums(tmp_path)
    # NOLOG.csv does not exist: an error about the output proves it came before reading the log
    t0 = time.monotonic()
    code, out, err = yawtune(*command, cwd=tmp_path)
    one_line(code, err, 2, contains=(shown, "cannot write"))
    assert "NOLOG" not in err and out == "" and checksums(tmp_path) == before
    assert time.monotonic() - t0 < 30


@needs_unshare
def test_7_read_only_directory_is_refused_before_any_work(tmp_path, victim):
    ro = tmp_path / "ro"
    ro.mkdir()
    before = checksums(tmp_path)
    code, out, err = in_readonly_mount(ro, "replay", victim, "-f", "gyro", "--out", ro / "r.csv")
    one_line(code, err, 2, contains=(f"--out {ro / 'r.csv'}", "Read-only file system"))
    code, out, err = in_readonly_mount(ro, "emulate", "static", "--out", ro / "e.csv")
    one_line(code, err, 2, contains=(f"--out {ro / 'e.csv'}", "Read-only file system"))
    assert checksums(tmp_path) == before and not list(ro.iterdir())


# -- 8. storage errors ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def study_db(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("study")
    code, _, err = yawtune("optimise", DATA / "small_de.csv", "-n", "12", "--study", "s", "--storage", d / "s.db",
                           "--no-progress", "--out", d / "b.toml", "--seed", "1")
    assert code == 0, err
    with sqlite3.connect(d / "s.db") as con:  # fold the write-ahead log into the file
        con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        con.execute("PRAGMA journal_mode=DELETE")
    return d / "s.db"


def test_8_corrupt_page_is_one_line_naming_the_storage(tmp_path, study_db):
    db = tmp_path / "corrupt.db"
    raw = bytearray(study_db.read_bytes())
    page = int.from_bytes(raw[16:18], "big")
    with sqlite3.connect(study_db) as con:  # the root page of the trials table: every command reads it
        root = con.execute("SELECT rootpage FROM sqlite_master WHERE name = 'trials'").fetchone()[0]
    at = (root - 1) * page
    raw[at: at + page // 2] = b"\xa5" * (page // 2)  # that one page, half overwritten
    db.write_bytes(bytes(raw))
    before = checksums(db, DATA / "small_de.csv")
    for args in (["study", "show", "s"], ["study", "list"],
                 ["optimise", DATA / "small_de.csv", "-n", "20", "--study", "s", "--no-progress",
                  "--out", tmp_path / "b.toml"]):
        code, _, err = yawtune(*args, "--storage", db)
        one_line(code, err, 2, contains=(f"the study storage {db}", "malformed", "the file is damaged"))
        if args[0] == "study":  # reading a study leaves its file as it is (optimise may set WAL mode)
            assert checksums(db) == {str(db): before[str(db)]}
    assert checksums(DATA / "small_de.csv") == {str(DATA / "small_de.csv"): before[str(DATA / "small_de.csv")]}


@needs_unshare
def test_8_read_only_sqlite_study_is_one_line_naming_the_storage(tmp_path, study_db):
    db = tmp_path / "ro.db"
    shutil.copy(study_db, db)
    before = checksums(db)
    code, _, err = in_readonly_mount(db, "optimise", DATA / "small_de.csv", "-n", "20", "--study", "s",
                                     "--no-progress", "--storage", db, "--out", tmp_path / "b.toml")
    one_line(code, err, 2, contains=(f"the study storage {db}", "readonly database", "the storage is read-only"))
    code, out, err = in_readonly_mount(db, "study", "show", "s", "--storage", db)
    assert code == 0 and "Traceback" not in err  # reading a read-only study is fine
    assert checksums(db) == before


# -- 9. numba cache fallback ----------------------------------------------------------------------------
@needs_unshare
def test_9_read_only_install_with_unwritable_home_still_runs(tmp_path):
    pkg = tmp_path / "install"
    shutil.copytree(REPO / "yawtune", pkg / "yawtune", ignore=shutil.ignore_patterns("__pycache__"))
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    before = checksums(LOGS / "static.csv")
    cmd = (f"mount --bind -o ro '{pkg}' '{pkg}' && {sys.executable} -m yawtune replay '{LOGS / 'static.csv'}' "
           "-f thesis --json")
    e = env(PYTHONPATH=str(pkg), HOME="/proc/no-home", TMPDIR=str(tmp))
    e.pop("NUMBA_CACHE_DIR", None)
    e.pop("XDG_CACHE_HOME", None)
    p = subprocess.run(["unshare", "-m", "--propagation", "private", "sh", "-c", cmd], cwd=tmp_path, env=e,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0 and "Traceback" not in p.stderr and p.stderr == "", p.stderr
    assert json.loads(p.stdout)["results"][0]["label"] == "thesis[firmware]"
    cache = tmp / f"yawtune-numba-cache-{os.getuid()}"
    assert cache.is_dir() and any(cache.rglob("*.nbi")), "the kernels were cached in the temporary directory"
    assert not list((pkg / "yawtune").rglob("__pycache__"))  # nothing written into the install
    assert checksums(LOGS / "static.csv") == before


# -- 10. SIGINT / SIGTERM with workers ------------------------------------------------------------------
def _trial_states(db: Path) -> dict[str, int]:
    with sqlite3.connect(db) as con:
        return dict(con.execute("SELECT state, COUNT(*) FROM trials GROUP BY state").fetchall())


def _start_optimise(tmp_path: Path, *args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "yawtune", "optimise", str(DATA / "small_de.csv"), "-n", "100000",
                             "--study", "s", "--storage", str(tmp_path / "s.db"), "--no-progress",
                             "--out", str(tmp_path / "b.toml"), *args],
                            cwd=tmp_path, env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _wait_for_trials(db: Path, n: int, timeout: float = 20.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if _trial_states(db).get("COMPLETE", 0) >= n:
                return
        except sqlite3.Error:
            pass
        time.sleep(0.1)
    raise AssertionError(f"no {n} finished trials within {timeout} s")


@pytest.mark.parametrize("sig, workers, group", [(signal.SIGINT, 2, False), (signal.SIGTERM, 2, False),
                                                 (signal.SIGINT, 2, True), (signal.SIGTERM, 1, False)],
                         ids=["SIGINT-parent-2-workers", "SIGTERM-parent-2-workers", "SIGINT-group-2-workers",
                              "SIGTERM-1-worker"])
def test_10_signal_with_two_workers_stops_within_3_s_and_keeps_finished_trials(tmp_path, sig, workers, group):
    before = checksums(DATA / "small_de.csv", DATA / "small_de.json")
    p = _start_optimise(tmp_path, "--workers", str(workers))
    try:
        _wait_for_trials(tmp_path / "s.db", 5)
        t0 = time.monotonic()
        if group:  # what a terminal's Ctrl-C does: every process of the group gets it
            os.killpg(p.pid, sig)
        else:  # the parent only (kill PID, a job scheduler)
            p.send_signal(sig)
        out, err = p.communicate(timeout=30)
        took = time.monotonic() - t0
    finally:
        if p.poll() is None:
            p.kill()
    one_line(p.returncode, err, 130, contains="interrupted: finished trials are kept in the study")
    assert took < 3.0, took
    states = _trial_states(tmp_path / "s.db")
    assert "RUNNING" not in states and states["COMPLETE"] >= 5, states
    # the hint is a command that can be pasted: on its own lines after "to continue it:"
    hint = out[out.index("to continue it:"):].replace(" \\\n", " ")
    command = " ".join(hint.split()[3:])
    assert command.startswith("yawtune optimise") and command.endswith("--study s --trials 100000"), hint
    assert checksums(DATA / "small_de.csv", DATA / "small_de.json") == before


def test_10_resume_marks_trials_of_a_killed_process_fail(tmp_path):
    import optuna

    from yawtune.tuning.runner import OWNER_ATTR

    code, _, err = yawtune("optimise", DATA / "small_de.csv", "-n", "6", "--study", "s", "--storage",
                           tmp_path / "s.db", "--no-progress", "--out", tmp_path / "b.toml")
    assert code == 0, err
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead_pid = int(gone.stdout)  # a process that has ended: what `kill -9` leaves behind
    optuna.logging.set_verbosity(optuna.logging.ERROR)
    study = optuna.load_study(study_name="s", storage=f"sqlite:///{tmp_path / 's.db'}")
    orphan = study.ask()
    orphan.set_user_attr(OWNER_ATTR, f"{socket.gethostname()}:{dead_pid}")
    alive = study.ask()  # owned by this (living) test process: another run's, left alone
    alive.set_user_attr(OWNER_ATTR, f"{socket.gethostname()}:{os.getpid()}")
    assert _trial_states(tmp_path / "s.db")["RUNNING"] == 2
    code, _, err = yawtune("optimise", DATA / "small_de.csv", "-n", "8", "--study", "s", "--storage",
                           tmp_path / "s.db", "--no-progress", "--out", tmp_path / "b.toml")
    assert code == 0 and err == "", err
    trials = {t.number: t.state.name for t in study.get_trials()}
    assert trials[orphan.number] == "FAIL" and trials[alive.number] == "RUNNING"


# -- 11. Ctrl-C while the suite is emulated -------------------------------------------------------------
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_11_interrupt_while_the_suite_is_emulated_says_nothing_was_stored(tmp_path, sig):
    p = subprocess.Popen([sys.executable, "-m", "yawtune", "optimise", "-n", "5", "--storage", str(tmp_path / "s.db"),
                          "--no-progress", "--out", str(tmp_path / "b.toml")],
                         cwd=tmp_path, env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        first = p.stdout.readline()  # printed right before the suite is emulated (seconds of work)
        assert first.startswith("suite 'thesis'"), first
        time.sleep(0.3)
        p.send_signal(sig)
        _, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
    line = one_line(p.returncode, err, 130)
    assert line == "yawtune: interrupted before the first trial; nothing stored"
    assert not (tmp_path / "s.db").exists() and not (tmp_path / "b.toml").exists()


def test_11_interrupt_while_a_first_run_compiles_its_kernels(tmp_path):
    # an empty numba cache: the first second after the suite line is spent compiling, and
    # LLVM's callbacks into Python swallow an interrupt raised inside them (the signal was
    # lost, or a traceback followed): yawtune.signals defers it to the compile's end
    p = subprocess.Popen([sys.executable, "-m", "yawtune", "optimise", "-n", "5", "--storage", str(tmp_path / "s.db"),
                          "--no-progress", "--out", str(tmp_path / "b.toml")],
                         cwd=tmp_path, env=env(NUMBA_CACHE_DIR=str(tmp_path / "numba")), stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    try:
        first = p.stdout.readline()
        assert first.startswith("suite 'thesis'"), first
        time.sleep(1.0)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert "Exception ignored" not in err, err
    assert one_line(p.returncode, err, 130) == "yawtune: interrupted before the first trial; nothing stored"


# ======================================================================================================
# Issue 19, the second round. Every case: one line on stderr and exit status 2 (or the right
# behaviour), and every input, storage, device node and FIFO as it was (checksum and file type).
# ======================================================================================================
def snapshot(d: Path) -> dict[str, tuple]:
    """Each entry of ``d`` (not followed): a link's target, a FIFO's or a device's type and
    number, a regular file's sha256. A FIFO is never opened (that would block)."""
    st = stat
    out = {}
    for p in sorted(d.rglob("*")):
        mode = os.lstat(p).st_mode
        if st.S_ISLNK(mode):
            out[p.name] = ("symlink", os.readlink(p))
        elif st.S_ISFIFO(mode):
            out[p.name] = ("fifo",)
        elif st.S_ISCHR(mode):
            out[p.name] = ("char device", os.lstat(p).st_rdev)
        elif st.S_ISREG(mode):
            out[p.name] = ("file", hashlib.sha256(p.read_bytes()).hexdigest())
        elif st.S_ISDIR(mode):
            out[p.name] = ("dir",)
    return out


@pytest.fixture(scope="module")
def studies(tmp_path_factory) -> Path:
    """A directory with a SQLite study (s.db) and a journal study (s.log), 4 trials each, and
    a parameter file (mine.toml)."""
    d = tmp_path_factory.mktemp("studies")
    for storage in ("s.db", "s.log"):
        code, _, err = yawtune("optimise", DATA / "small_de.csv", "-n", "4", "--study", "s", "--storage", storage,
                               "--no-progress", "--out", "mine.toml", "--seed", "1", cwd=d)
        assert code == 0, err
    with sqlite3.connect(d / "s.db") as con:  # one file: its checksum is the study's
        con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        con.execute("PRAGMA journal_mode=DELETE")
    return d


@pytest.fixture
def outputs_dir(studies, tmp_path) -> Path:
    """A copy of ``studies`` with links to its files, a FIFO, a character device (the numbers
    of /dev/null, made here, so the system's is never at risk) and a link to /proc/self/fd/1."""
    d = tmp_path / "w"
    shutil.copytree(studies, d)
    os.link(d / "s.db", d / "hard.db")
    (d / "link.log").symlink_to(d / "s.log")
    os.link(d / "mine.toml", d / "hard.toml")
    (d / "link.toml").symlink_to("mine.toml")
    os.mkfifo(d / "fifo")
    with contextlib.suppress(PermissionError):  # not root: the device cases skip
        os.mknod(d / "null", 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    (d / "stdout").symlink_to("/proc/self/fd/1")
    return d


@pytest.mark.parametrize("args, contains", [
    (["optimise", "LOG", "-n", "6", "--study", "s", "--storage", "s.db", "--out", "s.db"], "is the study storage"),
    (["optimise", "LOG", "-n", "6", "--study", "s", "--storage", "s.db", "--out", "hard.db"],
     "is the study storage s.db"),
    (["optimise", "LOG", "-n", "6", "--study", "s", "--storage", "journal:s.log", "--out", "s.log"],
     "is the study storage"),
    (["optimise", "LOG", "-n", "6", "--study", "s", "--storage", "s.log", "--out", "link.log"],
     "is the study storage s.log"),
    (["study", "export", "s", "--storage", "s.db", "--out", "s.db"], "is the study storage"),
    (["study", "export", "s", "--storage", "s.log", "--out", "link.log"], "is the study storage s.log"),
    (["study", "export", "s", "--storage", "s.db", "--out", "hard.db"], "is the study storage s.db"),
])
def test_19_1_an_output_that_is_the_study_storage_is_refused(outputs_dir, args, contains):
    d = outputs_dir
    before = snapshot(d)
    args = [DATA / "small_de.csv" if a == "LOG" else a for a in args]
    code, out, err = yawtune(*args, cwd=d)
    one_line(code, err, 2, contains=(f"--out {args[-1]}", contains, "give another file name"))
    assert snapshot(d) == before


@pytest.mark.parametrize("args", [
    ["params", "export", "mine.toml", "--out", "mine.toml"],
    ["params", "export", "mine.toml", "--out", "hard.toml"],
    ["params", "export", "link.toml", "--out", "mine.toml"],
    ["params", "export", "mine.toml", "--format", "toml", "--out", "./link.toml"],
    ["params", "--params", "mine.toml", "--out", "hard.toml"],
])
def test_19_1_an_output_that_is_an_input_of_the_command_is_refused(outputs_dir, args):
    d = outputs_dir
    before = snapshot(d)
    code, out, err = yawtune(*args, cwd=d)
    one_line(code, err, 2, contains=(f"--out {Path(args[-1])}", "is the input", "give another file name"))
    assert snapshot(d) == before and out == ""


@pytest.mark.parametrize("args", [
    ["params", "export", "mine.toml", "--out", "OUT"],
    ["params", "--preset", "tab6", "--out", "OUT"],
    ["study", "export", "s", "--storage", "s.db", "--out", "OUT"],
    ["replay", "LOG", "-f", "gyro", "--out", "OUT"],
    ["calibrate", "LOG", "--method", "minmax", "--gyro-bias", "0,0,0", "--out", "OUT"],
    ["emulate", "static", "--duration", "2", "--out", "OUT"],
    ["optimise", "LOG", "-n", "6", "--study", "s", "--storage", "s.db", "--out", "OUT"],
])
@pytest.mark.parametrize("target, kind", [("fifo", "a FIFO"), ("null", "a character device"),
                                          ("stdout", "a FIFO")])
def test_19_1_an_output_that_is_not_a_regular_file_is_refused_and_left_as_it_is(outputs_dir, args, target, kind):
    d = outputs_dir
    if not (d / target).exists() and not (d / target).is_symlink():
        pytest.skip("mknod needs root")
    target_name = target
    if args[0] in ("replay", "emulate"):  # they want a .csv name: a link of that name to it
        target_name = target + ".csv"
        (d / target_name).symlink_to(target)
    before = snapshot(d)
    args = [DATA / "small_de.csv" if a == "LOG" else target_name if a == "OUT" else a for a in args]
    code, out, err = yawtune(*args, cwd=d)
    one_line(code, err, 2, contains=(f"--out {target_name}", f"it is {kind}, not a regular file"))
    assert snapshot(d) == before


def test_19_1_a_storage_that_is_a_fifo_or_device_is_refused(outputs_dir):
    d = outputs_dir
    before = snapshot(d)
    for storage in ("journal:fifo", "journal:stdout") + (("journal:null",) if (d / "null").exists() else ()):
        code, _, err = yawtune("optimise", DATA / "small_de.csv", "-n", "3", "--storage", storage, "--out", "b.toml",
                               cwd=d)
        one_line(code, err, 2, contains=(f"--storage {storage.split(':')[1]}", "cannot keep a study there",
                                         "not a regular file"))
    assert snapshot(d) == before


def test_19_1_an_output_through_a_symlink_writes_its_target_and_keeps_the_link(outputs_dir):
    d = outputs_dir
    (d / "real.toml").write_text("old\n")
    (d / "to_real.toml").symlink_to("real.toml")
    code, out, err = yawtune("params", "--preset", "tab6", "--out", "to_real.toml", cwd=d)
    assert code == 0 and err == "", err
    assert os.readlink(d / "to_real.toml") == "real.toml"
    assert "\nth_gyro = 0.2\n" in (d / "real.toml").read_text()  # tab6's, where the link leads
    assert not list(d.glob(".*.tmp"))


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


@pytest.mark.parametrize("body, shown", [
    ("mean_size = inf", "mean_size = inf is out of range"), ("period = -inf", "period = -inf is out of range"),
    ("ref_timeout = nan", "ref_timeout = nan is out of range"),
])
def test_19_2_toml_values_beyond_an_integer_are_one_line(tmp_path, body, shown):
    p = tmp_path / "p.toml"
    p.write_text(f"[filter]\n{body}\n", encoding="utf-8")
    before = snapshot(tmp_path)
    code, out, err = yawtune("replay", LOGS / "static.csv", "-f", "thesis", "--params", p)
    one_line(code, err, 2, contains=(f"{p}: parameter {shown}",))
    assert snapshot(tmp_path) == before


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


def _broad_like(path: Path, n: int = 400, **change) -> Path:
    """A small BROAD-like trial (still, level, movement all through) with datasets or the
    sampling_rate replaced by ``change`` (None removes one)."""
    h5py = pytest.importorskip("h5py")
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    data = {"imu_gyr": np.zeros((n, 3)), "imu_acc": np.tile([0.0, 0.0, 9.81], (n, 1)),
            "imu_mag": np.tile([0.0, 20.0, -40.0], (n, 1)), "opt_quat": q, "movement": np.ones(n, dtype=bool)}
    rate = change.pop("sampling_rate", 100.0)
    data.update(change)
    with h5py.File(path, "w") as h:
        h.attrs["sampling_rate"] = rate
        for k, v in data.items():
            if v is not None:
                h[k] = v
    return path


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


def _states(storage: Path) -> dict[str, int]:
    """Trial states of study 's' in a SQLite or journal storage (a journal read by Optuna's own reader)."""
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    st = (f"sqlite:///{storage}" if storage.suffix == ".db" else JournalStorage(JournalFileBackend(str(storage))))
    counts: dict[str, int] = {}
    for t in optuna.load_study(study_name="s", storage=st).trials:
        counts[t.state.name] = counts.get(t.state.name, 0) + 1
    return counts


def _complete_values(storage: Path) -> dict[int, list[float]]:
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    st = (f"sqlite:///{storage}" if storage.suffix == ".db" else JournalStorage(JournalFileBackend(str(storage))))
    return {t.number: list(t.values) for t in optuna.load_study(study_name="s", storage=st).trials
            if t.state.name == "COMPLETE"}


@needs_unshare
@pytest.mark.parametrize("storage, size_k, fill", [("s.log", 128, 90_000), ("s.log", 128, 110_000),
                                                   ("s.db", 1024, 700_000), ("s.db", 1024, 760_000)])
def test_19_2_a_full_disk_stops_the_run_with_one_line_and_the_study_resumes_whole(tmp_path, storage, size_k, fill):
    """A tmpfs of ``size_k`` KiB (in a private mount namespace: gone with the child), ``fill``
    bytes taken by a filler file: the run stops when the journal or database cannot grow;
    the storage is copied out, the filler removed and the same study resumed."""
    mnt, out = tmp_path / "mnt", tmp_path / "out"
    mnt.mkdir()
    out.mkdir()
    run = [sys.executable, "-m", "yawtune", "optimise", str(DATA / "small_de.csv"), "--study", "s", "--storage",
           str(mnt / storage), "--no-progress", "--seed", "3", "--out", str(out / "b.toml")]
    first = " ".join(f"'{a}'" for a in run) + " -n 100000"
    # the second run asks for the trials the first kept, + 5: $K counted from the copy
    count = (f"{sys.executable} -c \"import sys; sys.path.insert(0, '{REPO / 'tests'}'); "
             f"from test_reliability import _states; print(_states(__import__('pathlib').Path('{out / storage}'))"
             ".get('COMPLETE', 0))\"")
    script = "\n".join([
        "set -u", f"mount -t tmpfs -o size={size_k}k tmpfs '{mnt}'", f"head -c {fill} /dev/zero > '{mnt}/filler'",
        f"{first} > '{out}/run1.out' 2> '{out}/run1.err'; echo $? > '{out}/rc1'",
        f"cp '{mnt / storage}' '{out / storage}'", f"K=$({count})", f"rm '{mnt}/filler'",
        " ".join(f"'{a}'" for a in run) + f" -n $((K + 5)) > '{out}/run2.out' 2> '{out}/run2.err';"
        f" echo $? > '{out}/rc2'", f"cp '{mnt / storage}' '{out}/after{Path(storage).suffix}'"])
    p = subprocess.run(["unshare", "-m", "--propagation", "private", "sh", "-c", script], cwd=tmp_path, env=env(),
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    err1 = (out / "run1.err").read_text()
    one_line(int((out / "rc1").read_text()), err1, 2, contains=(
        f"cannot write to the study storage {mnt / storage}", "full", "free space, then run the same command again"))
    kept = _complete_values(out / storage)
    # the trial being written when the disk filled may stay RUNNING (marking it FAIL needs a
    # write too); the resume marks it FAIL, as any trial of a process that is gone
    assert len(kept) >= 2 and _states(out / storage).get("RUNNING", 0) <= 1, _states(out / storage)
    code2, err2 = int((out / "rc2").read_text()), (out / "run2.err").read_text()
    assert code2 == 0 and "Traceback" not in err2 and err2 == "", err2
    after = _complete_values(out / f"after{Path(storage).suffix}")
    assert len(after) == len(kept) + 5 and all(after[k] == v for k, v in kept.items())  # no finished trial lost
    assert "RUNNING" not in _states(out / f"after{Path(storage).suffix}")


def test_19_2_a_journal_torn_by_a_killed_writer_resumes_with_its_finished_trials(tmp_path, studies):
    shutil.copy(studies / "s.log", tmp_path / "s.log")
    kept = _complete_values(tmp_path / "s.log")
    with open(tmp_path / "s.log", "ab") as f:  # what a write cut short by kill -9 or a full disk leaves
        f.write(b'{"op_code":5,"worker_id":"x","trial_id":3,"sta')
    code, out, err = yawtune("optimise", DATA / "small_de.csv", "-n", str(len(kept) + 3), "--study", "s",
                             "--storage", "s.log", "--no-progress", "--out", "b.toml", "--seed", "1", cwd=tmp_path)
    assert code == 0 and err == "", err
    after = _complete_values(tmp_path / "s.log")
    assert len(after) == len(kept) + 3 and all(after[k] == v for k, v in kept.items())
    assert (tmp_path / "s.log").read_bytes().endswith(b"\n")


@needs_unshare
def test_19_2_a_journal_on_a_read_only_file_system_is_one_line_and_still_readable(tmp_path, studies):
    ro = tmp_path / "ro"
    ro.mkdir()
    shutil.copy(studies / "s.log", ro / "s.log")
    before = snapshot(ro)
    code, _, err = in_readonly_mount(ro, "optimise", DATA / "small_de.csv", "-n", "50", "--study", "s",
                                     "--no-progress", "--storage", ro / "s.log", "--out", tmp_path / "b.toml")
    one_line(code, err, 2, contains=(f"the study storage {ro / 's.log'}", "Read-only file system",
                                     "the storage is read-only"))
    code, out, err = in_readonly_mount(ro, "study", "show", "s", "--storage", ro / "s.log")
    assert code == 0 and "Traceback" not in err and "study s in" in out, err
    assert snapshot(ro) == before


# -- 19.3 silently wrong --------------------------------------------------------------------------------
@pytest.mark.parametrize("body, contains", [
    ("mean_size = true", "parameter mean_size = true is not a valid value: give an integer"),
    ("th_gyro = true", "parameter th_gyro = true is not a valid value: give a number"),
    ("th_norm = false", "parameter th_norm = false is not a valid value: give a number"),
    ("hold = 1", "parameter hold = 1 is not a valid value: give true or false"),
    ("tilt = 1", "parameter tilt = 1 is not a valid value: give a string"),
    ("th_gyro = 0.3\n[filter.x]\nth_diff = 5", "[filter.x] is a table, not a parameter"),
    ("[filter.criteria]\nth_gyro = 0.3", "[filter.criteria] is a table, not a parameter"),
])
def test_19_3_toml_values_of_the_wrong_type_and_nested_tables_are_refused(tmp_path, body, contains):
    p = tmp_path / "p.toml"
    p.write_text(f"[filter]\n{body}\n", encoding="utf-8")
    before = snapshot(tmp_path)
    for args in (["replay", LOGS / "static.csv", "-f", "thesis", "--params", p], ["params", "--params", p],
                 ["params", "export", p]):
        code, out, err = yawtune(*args)
        one_line(code, err, 2, contains=(f"{p}: ", contains))
        assert out == ""
    assert snapshot(tmp_path) == before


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


@pytest.mark.parametrize("body, args, contains", [
    ("th_gyro = 1e300", [], "parameter th_gyro = 1e+300 does not fit the firmware's float"),
    ("th_diff = 1e-300", [], "parameter th_diff = 1e-300 does not fit the firmware's float"),
    ("bias_max = 1e39", [], "the compiler would make it inf"),
    ("", ["--sample-time", "10" * 15], f"--sample-time {'10' * 15}: YAW_FILTER_SAMPLE_TIME"),
    ("period = 100000", ["--sample-time", "100000"], "does not fit a 32-bit integer constant"),
])
def test_19_3_params_export_refuses_what_the_firmware_cannot_hold(tmp_path, body, args, contains):
    p = tmp_path / "p.toml"
    p.write_text(f"[filter]\n{body}\n", encoding="utf-8")
    before = snapshot(tmp_path)
    code, out, err = yawtune("params", "export", p, *args, "--out", tmp_path / "y.h")
    one_line(code, err, 2, contains=contains)
    assert snapshot(tmp_path) == before


@pytest.mark.skipif(not shutil.which("cc"), reason="no C compiler (cc) here to check the header with")
@pytest.mark.parametrize("body, sample_time", [("", 10), ("th_gyro = 3.4e38\nth_norm = 1.2e-38\nmean_size = 100000\n"
                                                         "ref_timeout = 10000000", 20000)])
def test_19_3_params_export_writes_a_header_that_compiles_with_its_values(tmp_path, body, sample_time):
    p = tmp_path / "p.toml"
    p.write_text(f"[filter]\n{body}\n", encoding="utf-8")
    code, out, err = yawtune("params", "export", p, "--sample-time", sample_time, "--out", tmp_path / "yaw_filter.h")
    assert code == 0 and "Traceback" not in err, err
    from yawtune.filters.params import FilterParams

    want = FilterParams.from_toml(p)
    checks = [f"_Static_assert(YAW_FILTER_MEAN_SIZE == {want.mean_size}L, \"mean_size\");",
              f"_Static_assert(YAW_FILTER_REF_TIMEOUT == {want.ref_timeout}L, \"ref_timeout\");",
              f"_Static_assert(YAW_FILTER_SAMPLE_TIME == {want.period * sample_time}L, \"sample time\");",
              # a float constant beyond FLT_MAX is inf and one below FLT_MIN a denormal or 0: neither is
              f"_Static_assert(YAW_FILTER_TH_GYRO > {want.th_gyro * 0.999:.9g} && "
              "YAW_FILTER_TH_GYRO <= 3.40282347e38f, \"th_gyro\");",
              f"_Static_assert(YAW_FILTER_TH_NORM >= 1.17549435e-38f && "
              f"YAW_FILTER_TH_NORM > {want.th_norm * 0.999:.9g}, \"th_norm\");"]
    (tmp_path / "check.c").write_text('#include "yaw_filter.h"\n' + "\n".join(checks) + "\n", encoding="utf-8")
    # (no -pedantic: a float comparison in _Static_assert is a GNU C extension, which this check needs)
    c = subprocess.run(["cc", "-std=gnu11", "-Wall", "-Wextra", "-Werror", "-fsyntax-only",
                        str(tmp_path / "check.c")], cwd=tmp_path, capture_output=True, text=True)
    assert c.returncode == 0, c.stderr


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


def _two_at_once(tmp_path: Path, storage: str, study: str = "s") -> list[tuple[int, str, str]]:
    """Two `optimise` processes started at the same moment on one study."""
    procs = [subprocess.Popen([sys.executable, "-m", "yawtune", "optimise", str(DATA / "small_de.csv"), "-n", "6",
                               "--study", study, "--storage", storage, "--no-progress", "--out", f"b{k}.toml"],
                              cwd=tmp_path, env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for k in range(2)]
    outputs = [p.communicate(timeout=300) for p in procs]
    return [(p.returncode, out, err) for p, (out, err) in zip(procs, outputs, strict=True)]


@pytest.mark.parametrize("storage", ["new.db", "new.log", "old.db"])
def test_19_4_two_runs_started_together_on_a_new_study_both_join_it(tmp_path, studies, storage):
    if storage == "old.db":  # a new study in an existing database
        shutil.copy(studies / "s.db", tmp_path / "old.db")
    for study in ("x", "y"):  # two rounds: the race is a matter of milliseconds
        for code, out, err in _two_at_once(tmp_path, storage, study):
            assert code == 0 and "Traceback" not in err and err == "", err
            assert f"study {study}: " in out, out
    import optuna

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    st = (f"sqlite:///{tmp_path / storage}" if storage.endswith(".db") else
          optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(tmp_path / storage))))
    names = sorted(s.study_name for s in optuna.get_all_study_summaries(st))
    assert names == (["s", "x", "y"] if storage == "old.db" else ["x", "y"])
    for study in ("x", "y"):
        s = optuna.load_study(study_name=study, storage=st)
        assert "yawtune" in s.user_attrs and sum(t.state.name == "COMPLETE" for t in s.trials) >= 6


# -- 19.5 late errors and stale files --------------------------------------------------------------------
@pytest.mark.parametrize("case, contains", [
    ("bad-log", "bad.csv: no column is recognised"),
    ("truncated-broad", "02_t.hdf5: not a readable HDF5 file"),
    ("broad-without-movement", "01_m.hdf5: no 'movement' dataset"),
    ("proc-out", "--out /proc/x.pdf: cannot write"),
    ("figures-a-file", "--out r/figures/00_title.png: cannot write"),
    ("fifo-log", "--logs fifo.csv: is not a regular file"),
])
def test_19_5_report_refuses_bad_inputs_and_outputs_before_any_work(tmp_path, case, contains):
    args = ["report", "--quick", "--out", "r/e.pdf"]
    if case == "bad-log":
        (tmp_path / "bad.csv").write_text("garbage;x\n1;2\n", encoding="utf-8")
        args += ["--logs", "bad.csv"]
    elif case == "truncated-broad":
        (tmp_path / "br").mkdir()
        _broad_like(tmp_path / "br" / "01_ok.hdf5")
        (tmp_path / "br" / "02_t.hdf5").write_bytes((tmp_path / "br" / "01_ok.hdf5").read_bytes()[:3000])
        args += ["--broad", "br"]
    elif case == "broad-without-movement":
        (tmp_path / "br").mkdir()
        _broad_like(tmp_path / "br" / "01_m.hdf5", movement=None)
        args += ["--broad", "br"]
    elif case == "proc-out":
        args[-1] = "/proc/x.pdf"
    elif case == "figures-a-file":
        (tmp_path / "r").mkdir()
        (tmp_path / "r" / "figures").write_text("a file where the PNGs would go\n")
    else:
        os.mkfifo(tmp_path / "fifo.csv")
        args += ["--logs", "fifo.csv"]
    before = snapshot(tmp_path)
    t0 = time.monotonic()
    code, out, err = yawtune(*args, cwd=tmp_path)
    one_line(code, err, 2, contains=contains)
    assert time.monotonic() - t0 < 30, "refused only after the work"  # the report's work takes > 30 s here
    assert snapshot(tmp_path) == before


def test_19_5_png_set_moves_the_figures_after_the_file_and_keeps_the_old_set_on_an_error(tmp_path):
    from yawtune.fileio import png_set, write_atomic

    figs = tmp_path / "figures"
    figs.mkdir()
    (figs / "00_old.png").write_bytes(b"old 0")
    (figs / "07_gone.png").write_bytes(b"old 7: a page the new set has not")
    (figs / "notes.txt").write_text("the user's own file")
    before = snapshot(tmp_path)
    with pytest.raises(KeyboardInterrupt), png_set(figs) as staging:
        (staging / "00_old.png").write_bytes(b"new 0")
        raise KeyboardInterrupt  # Ctrl-C before the PDF was written
    assert snapshot(tmp_path) == before  # the earlier set, whole, and no staging directory
    with png_set(figs) as staging:
        (staging / "00_old.png").write_bytes(b"new 0")
        (staging / "01_new.png").write_bytes(b"new 1")
        write_atomic(tmp_path / "e.pdf", b"%PDF new")
        assert not (figs / "01_new.png").exists()  # not before the block ends (the PDF is written)
    assert sorted(p.name for p in figs.iterdir()) == ["00_old.png", "01_new.png", "notes.txt"]
    assert (figs / "00_old.png").read_bytes() == b"new 0"


def test_19_5_an_interrupted_first_set_leaves_no_empty_figures_directory(tmp_path):
    from yawtune.fileio import png_set

    figs = tmp_path / "reports" / "figures"
    (tmp_path / "reports").mkdir()
    with pytest.raises(KeyboardInterrupt), png_set(figs) as staging:
        (staging / "00_title.png").write_bytes(b"new 0")
        raise KeyboardInterrupt  # Ctrl-C while the first report there was written
    assert list((tmp_path / "reports").iterdir()) == []  # as it was: the set made figures/, and took it back
    with png_set(figs) as staging:
        (staging / "00_title.png").write_bytes(b"new 0")
    assert [p.name for p in figs.iterdir()] == ["00_title.png"]


def test_19_5_temporaries_of_a_killed_writer_are_removed_by_the_next_write(tmp_path):
    from yawtune.fileio import png_set, write_atomic

    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead = int(gone.stdout)  # a process that has ended, as kill -9 leaves one
    figs = tmp_path / "figures"
    figs.mkdir()
    (tmp_path / f".e.pdf.{dead}.0123abcd.tmp").write_bytes(b"half a PDF")
    (tmp_path / f".e.pdf.{os.getpid()}.0123abcd.tmp").write_bytes(b"a living writer's")
    (tmp_path / f".other.pdf.{dead}.0123abcd.tmp").write_bytes(b"another file's")
    (figs / f".png-set.{dead}.0123abcd.tmp").mkdir()
    (figs / f".png-set.{dead}.0123abcd.tmp" / "00_x.png").write_bytes(b"half a set")
    with png_set(figs):
        write_atomic(tmp_path / "e.pdf", b"%PDF")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["e.pdf", "figures", f".e.pdf.{os.getpid()}.0123abcd.tmp", f".other.pdf.{dead}.0123abcd.tmp"])
    assert list(figs.iterdir()) == []


def test_19_5_ctrl_c_while_the_report_is_written_keeps_the_earlier_pdf_with_its_pngs(tmp_path):
    r = tmp_path / "r"
    (r / "figures").mkdir(parents=True)
    (r / "e.pdf").write_bytes(b"%PDF the earlier report")
    for k in range(3):
        (r / "figures" / f"{k:02d}_earlier.png").write_bytes(f"earlier {k}".encode())
    before = snapshot(tmp_path)
    p = subprocess.Popen([sys.executable, "-m", "yawtune", "report", "--quick", "--out", str(r / "e.pdf")],
                         cwd=tmp_path, env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline and p.poll() is None:  # the first PNG of the new set is written
            if any(s.is_dir() and any(s.iterdir()) for s in (r / "figures").glob(".png-set.*.tmp")):
                break
            time.sleep(0.05)
        assert p.poll() is None, p.communicate()
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    line = one_line(p.returncode, "\n".join(x for x in err.splitlines() if not x.startswith("report:")), 130)
    assert line == f"yawtune: interrupted; the report was not written ({r / 'e.pdf'} is the earlier one, untouched)"
    assert snapshot(tmp_path) == before  # the PDF and its PNGs as they were, no temporary left
