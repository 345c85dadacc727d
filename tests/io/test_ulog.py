"""PX4 ULog flight logs read as logs: small files built here by a ULog writer of the
tests' own (the format as PX4 documents it: a 16-byte header ``ULog\\x01\\x12\\x35`` +
version + start time, a definitions section of 'F' formats and 'I' infos, then 'A'
subscriptions, 'D' data and 'O' dropouts), and the two real files of ../shared."""

from __future__ import annotations

import json
import math
import struct
from pathlib import Path

import numpy as np
import pytest

from yawtune.errors import YawtuneError
from yawtune.io import load_log

REPO = Path(__file__).resolve().parents[2]
ULOG_DIR = REPO.parent / "shared" / "data" / "ulog"
REAL = ["sample.ulg", "sample_logging_tagged_and_default_params.ulg"]

_TYPES = {"uint64_t": "<u8", "int64_t": "<i8", "uint32_t": "<u4", "int32_t": "<i4", "uint16_t": "<u2",
          "uint8_t": "u1", "float": "<f4", "double": "<f8"}


class ULogWriter:
    """Topics (their fields as ``(type, name, size)``) and their samples, written as a ULog."""

    def __init__(self, start_us: int = 1_000_000) -> None:
        self.start_us = start_us
        self.formats: dict[str, list[tuple[str, str, int]]] = {}
        self.subscriptions: list[tuple[int, str, np.ndarray]] = []  # (multi_id, topic, records)
        self.dropouts: list[tuple[int, int]] = []  # (after this time µs, duration ms)

    def topic(self, name: str, fields: list[tuple[str, str, int]]) -> None:
        self.formats[name] = [("uint64_t", "timestamp", 0), *fields]

    def dtype(self, name: str) -> np.dtype:
        return np.dtype([(f, _TYPES[t], (n,)) if n else (f, _TYPES[t]) for t, f, n in self.formats[name]])

    def add(self, name: str, multi_id: int = 0, **columns) -> None:
        """Samples of topic ``name``: ``timestamp`` (µs) and every field as an array."""
        rows = np.zeros(len(columns["timestamp"]), dtype=self.dtype(name))
        for key, values in columns.items():
            rows[key] = values
        self.subscriptions.append((multi_id, name, rows))

    def bytes(self) -> bytes:
        out = bytearray(b"ULog\x01\x12\x35" + bytes([1]) + struct.pack("<Q", self.start_us))

        def message(kind: str, payload: bytes) -> None:
            out.extend(struct.pack("<HB", len(payload), ord(kind)) + payload)

        key = b"char[7] sys_name"
        message("I", bytes([len(key)]) + key + b"yawtune")
        for name, fields in self.formats.items():
            text = name + ":" + "".join(f"{t}[{n}] {f};" if n else f"{t} {f};" for t, f, n in fields)
            message("F", text.encode())
        for msg_id, (multi_id, name, _rows) in enumerate(self.subscriptions):
            message("A", struct.pack("<BH", multi_id, msg_id) + name.encode())
        items = [(int(r["timestamp"]), 0, struct.pack("<H", msg_id) + r.tobytes())
                 for msg_id, (_m, _n, rows) in enumerate(self.subscriptions) for r in rows]
        items += [(t, 1, struct.pack("<H", ms)) for t, ms in self.dropouts]
        for _t, kind, payload in sorted(items, key=lambda item: (item[0], item[1])):
            message("O" if kind else "D", payload)
        return bytes(out)

    def write(self, path: Path) -> Path:
        path.write_bytes(self.bytes())
        return path


COMBINED_NEW = [("float", "gyro_rad", 3), ("uint32_t", "gyro_integral_dt", 0),
                ("int32_t", "accelerometer_timestamp_relative", 0), ("float", "accelerometer_m_s2", 3)]
COMBINED_OLD = COMBINED_NEW + [("int32_t", "magnetometer_timestamp_relative", 0), ("float", "magnetometer_ga", 3)]
MAGNETOMETER = [("uint64_t", "timestamp_sample", 0), ("uint32_t", "device_id", 0), ("float", "magnetometer_ga", 3)]
ATTITUDE = [("float", "q", 4)]

FIELD = np.array([0.2, 0.0, 0.43])  # G in NED: north and down, as in central Europe


def _yaw_quat(yaw_deg: np.ndarray) -> np.ndarray:
    half = np.radians(yaw_deg) / 2
    return np.stack([np.cos(half), 0 * half, 0 * half, np.sin(half)], axis=1)


def _field_in_body(yaw_deg: np.ndarray) -> np.ndarray:
    """The field a level vehicle measures (FRD) at heading ``yaw_deg``."""
    c, s = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    return np.stack([c * FIELD[0] + s * FIELD[1], -s * FIELD[0] + c * FIELD[1], np.full_like(c, FIELD[2])], axis=1)


STILL = 10.5  # s at rest first: the gyro bias is the mean of the first 2000 samples (the firmware's)
RATE = 9.0  # deg/s, then


def yaw_at(t_s):
    """The heading (deg) of :func:`turning_flight` at ``t_s`` s from its start."""
    return RATE * np.maximum(0.0, np.asarray(t_s, dtype=np.float64) - STILL)


def turning_flight(*, seconds: float = 20.0, gyro_hz: float = 200.0, mag_hz: float | None = 25.0,
                   att_hz: float = 50.0, t0: int = 5_000_000, old_layout: bool = False,
                   mag_instances: tuple[int, ...] = (0,)) -> ULogWriter:
    """A level vehicle at rest for :data:`STILL` s, then turning at :data:`RATE` deg/s
    (positive: clockwise seen from above, as yaw), its field and its onboard attitude
    consistent in FRD / NED. ``old_layout``: the
    field inside sensor_combined (PX4 ≤ 1.9), else a vehicle_magnetometer topic at
    ``mag_hz`` (None: no magnetometer at all), one per ``mag_instances``, the n-th with
    half the samples of the (n−1)-th."""
    w = ULogWriter()
    t = t0 + np.arange(int(seconds * gyro_hz)) * int(1e6 / gyro_hz)
    yaw = yaw_at((t - t0) / 1e6)
    gyro = np.zeros((len(t), 3))
    gyro[:, 2] = np.where((t - t0) / 1e6 >= STILL, np.radians(RATE), 0.0)
    acc = np.tile([0.0, 0.0, -9.80665], (len(t), 1))  # specific force of a level vehicle at rest, z down
    w.topic("sensor_combined", COMBINED_OLD if old_layout else COMBINED_NEW)
    cols = dict(timestamp=t, gyro_rad=gyro, accelerometer_m_s2=acc, gyro_integral_dt=int(1e6 / gyro_hz))
    if old_layout:
        cols.update(magnetometer_ga=_field_in_body(yaw), magnetometer_timestamp_relative=0)
    w.add("sensor_combined", **cols)
    if not old_layout and mag_hz:
        w.topic("vehicle_magnetometer", MAGNETOMETER)
        for k, multi_id in enumerate(mag_instances):
            tm = t0 + np.arange(int(seconds * mag_hz / 2 ** k)) * int(1e6 * 2 ** k / mag_hz)
            w.add("vehicle_magnetometer", multi_id, timestamp=tm + 2000, timestamp_sample=tm, device_id=7 + k,
                  magnetometer_ga=_field_in_body(yaw_at((tm - t0) / 1e6)) * (1 + 0.01 * k))
    w.topic("vehicle_attitude", ATTITUDE)
    ta = t0 + np.arange(int(seconds * att_hz)) * int(1e6 / att_hz)
    w.add("vehicle_attitude", timestamp=ta, q=_yaw_quat(yaw_at((ta - t0) / 1e6)))
    return w


# -- the reader ------------------------------------------------------------------------------

def test_units_time_and_frames_of_the_old_layout(tmp_path):
    """sensor_combined with its own magnetometer_ga: rad/s → deg/s, m/s² → g, µs since boot
    → s from the first sample, FRD as yawtune's."""
    log = load_log(turning_flight(old_layout=True).write(tmp_path / "old.ulg"))
    assert len(log) == 4000 and log.t[0] == 0.0 and log.t[-1] == pytest.approx(19.995)
    assert log.meta["t0_us"] == 5_000_000
    assert np.allclose(log.array("gyro_z")[log.t >= STILL], 9.0, atol=1e-5) and not log.array("gyro_x").any()
    assert np.allclose(log.array("acc_z"), -1.0) and log.meta["mag_source"] == "sensor_combined.magnetometer_ga"
    assert log.array("mag_x")[0] == pytest.approx(0.2) and log.array("mag_z")[0] == pytest.approx(0.43)
    assert not log.has("roll") and not log.has("pitch")  # the 6D path: the onboard attitude is the reference


def test_the_reference_is_the_onboard_estimator_interpolated_onto_the_gyro(tmp_path):
    log = load_log(turning_flight().write(tmp_path / "f.ulg"))
    m = log.meta
    assert m["reference_kind"] == "onboard estimator" and m["truth_frame"] is None
    assert "not ground truth" in m["reference_label"]
    # 50 Hz attitude at 200 Hz rows: interpolated; the Euler truth beside it
    yaw = log.array("truth_yaw")
    t = log.t
    inside = t <= 19.98  # the last attitude sample is at 19.98 s; later rows have no reference
    assert np.allclose(yaw[inside], (yaw_at(t[inside]) + 180) % 360 - 180, atol=1e-3)
    assert np.isnan(yaw[~inside]).all() and (~inside).sum() == 3
    q = np.stack([log.array(f"truth_q{c}") for c in "wxyz"], axis=1)[inside]
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0)


def test_multi_rate_field_is_held_onto_the_gyro_rows(tmp_path):
    """A 25 Hz vehicle_magnetometer at 200 Hz gyro rows: each row has the last field measured
    by then (timestamp_sample), steps of 8 rows, never a mix of two samples."""
    log = load_log(turning_flight(mag_hz=25.0).write(tmp_path / "f.ulg"))
    mx = log.array("mag_x")
    t = log.t
    measured = np.floor(t * 25 + 1e-9) / 25  # the sample held at each row
    assert np.allclose(mx, 0.2 * np.cos(np.radians(yaw_at(measured))), atol=1e-6)
    turning = t[1:] > STILL
    assert np.count_nonzero(np.diff(mx)[turning]) == 237  # a step at each new sample of the turn
    assert log.meta["mag_rate"] == pytest.approx(25.0)


def test_the_log_starts_at_the_first_field_sample(tmp_path):
    w = turning_flight()
    _, name, rows = w.subscriptions[1]
    w.subscriptions[1] = (0, name, rows[5:])  # the magnetometer starts 0.2 s after the gyro
    log = load_log(w.write(tmp_path / "f.ulg"))
    assert len(log) == 4000 - 40 and log.meta["t0_us"] == 5_200_000
    assert any("first 40 gyro sample(s)" in x for x in log.meta["warnings"])


def test_replay_tracks_a_turn_against_the_onboard_estimator(tmp_path, run):
    """End to end on the 6D path: a 9 deg/s turn whose gyro, field and onboard attitude agree
    (FRD / NED) replays with no heading error, scored against the onboard estimator and
    labelled so in the header line and the JSON."""
    path = turning_flight().write(tmp_path / "turn.ulg")
    code, out, err = run("replay", path, "-f", "gyro", "-f", "thesis", "--json")
    assert code == 0, err
    obj = json.loads(out)
    assert obj["reference"]["kind"] == "truth"
    assert obj["reference"]["label"].startswith("onboard estimator") and "not ground truth" in obj["reference"]["label"]
    for r in obj["results"]:
        assert r["scores"]["rmse"] < 0.05, r
        assert r["scores"]["drift"] == pytest.approx(0.0, abs=0.05)
    code, out, err = run("replay", path, "-f", "gyro")
    assert code == 0, err
    assert "reference: onboard estimator (PX4 vehicle_attitude; a reference, not ground truth)" in " ".join(out.split())


def test_columns_shows_topics_units_and_the_reference(tmp_path, run):
    path = turning_flight().write(tmp_path / "f.ulg")
    code, out, err = run("columns", path, "--json")
    assert code == 0, err
    info = json.loads(out)
    assert info["format"] == "PX4 ULog, 4000 samples at 200.0 Hz, 20.0 s"
    by_name = {c["name"]: c for c in info["columns"]}
    assert by_name["gyro_z"]["source"] == "sensor_combined.gyro_rad[2]"
    assert by_name["gyro_z"]["scale"] == pytest.approx(180 / math.pi)
    assert by_name["mag_y"]["source"] == "vehicle_magnetometer.magnetometer_ga[1]" and by_name["mag_y"]["how"] == "held"
    assert by_name["truth_qz"]["source"] == "vehicle_attitude.q[3]"
    assert any("onboard estimator" in n and "not declared north-aligned" in n for n in info["notes"])


def test_a_ulog_by_another_name_or_through_a_pipe_is_read_by_its_first_bytes(tmp_path, run):
    import os
    import threading

    data = turning_flight().bytes()
    want = load_log(turning_flight().write(tmp_path / "f.ulg"))
    (tmp_path / "download.bin").write_bytes(data)
    assert load_log(tmp_path / "download.bin").data.equals(want.data)
    os.mkfifo(tmp_path / "fifo")
    writer = threading.Thread(target=(tmp_path / "fifo").write_bytes, args=(data,))
    writer.start()
    try:
        code, out, err = run("columns", tmp_path / "fifo", "--json")
    finally:
        writer.join(timeout=10)
    assert code == 0, err
    assert json.loads(out)["format"] == "PX4 ULog, 4000 samples at 200.0 Hz, 20.0 s"


# -- instances ---------------------------------------------------------------------------------

def test_several_instances_the_most_samples_by_default_or_the_one_asked(tmp_path, run):
    path = turning_flight(mag_instances=(0, 1)).write(tmp_path / "two.ulg")
    log = load_log(path)  # instance 0 has 500 samples, instance 1 250
    assert log.meta["mag_source"] == "vehicle_magnetometer instance 0"
    one = load_log(path, instance=1)
    assert one.meta["mag_source"] == "vehicle_magnetometer instance 1"
    assert one.array("mag_x")[0] == pytest.approx(0.2 * 1.01)  # instance 1's own samples
    assert np.count_nonzero(np.diff(one.array("mag_x"))) == 118  # its samples in the turn
    # the most samples wins, whatever its number
    w = turning_flight(mag_instances=(1, 0))
    assert load_log(w.write(tmp_path / "swapped.ulg")).meta["mag_source"] == "vehicle_magnetometer instance 1"
    code, out, err = run("columns", path, "--instance", "1", "--json")
    assert code == 0, err
    assert any("vehicle_magnetometer instance 1" in n for n in json.loads(out)["notes"])
    code, out, err = run("replay", path, "--instance", "3", "-f", "gyro")
    assert code == 2 and err.strip() == f"yawtune: error: {path}: vehicle_magnetometer has no instance 3 (it has 0, 1)"


def test_instance_on_a_log_with_one_instance_per_topic_or_a_csv_is_refused(tmp_path, run):
    path = turning_flight().write(tmp_path / "one.ulg")
    code, _, err = run("replay", path, "--instance", "1")
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert err.strip().endswith("(sensor_combined, vehicle_magnetometer, vehicle_attitude) has one instance: there "
                                "is no instance 1 to choose")
    code, _, err = run("replay", REPO / "logs" / "static_magnet.csv", "--instance", "1")
    assert code == 2 and "--instance chooses a topic instance of a PX4 .ulg file" in err
    code, _, err = run("replay", path, "--rate", "100")
    assert code == 2 and err.strip().endswith("--rate is for CSV exports; a PX4 .ulg file needs none")


# -- gaps --------------------------------------------------------------------------------------

def test_a_gyro_dropout_is_a_gap_in_time(tmp_path):
    w = turning_flight()
    _, name, rows = w.subscriptions[0]
    w.subscriptions[0] = (0, name, np.r_[rows[:1000], rows[1100:]])  # 0.5 s lost
    w.dropouts.append((int(rows[999]["timestamp"]), 500))
    log = load_log(w.write(tmp_path / "f.ulg"))
    assert len(log) == 3900 and log.t[1000] - log.t[999] == pytest.approx(0.505)
    warnings = " ".join(log.meta["warnings"])
    assert "time jumps by more than 1.5× the median step" in warnings
    assert "lost data 1 time(s), 500 ms in total" in warnings


def test_a_field_dropout_is_refused_unless_fix_gaps(tmp_path, run):
    w = turning_flight()
    multi_id, name, rows = w.subscriptions[1]
    w.subscriptions[1] = (multi_id, name, np.r_[rows[:100], rows[110:]])  # 0.4 s without a field sample
    path = w.write(tmp_path / "gap.ulg")
    code, _, err = run("replay", path, "-f", "gyro")
    assert code == 2
    assert err.strip() == (f"yawtune: error: {path}: the field (vehicle_magnetometer instance 0) has 1 dropout(s) of "
                           "more than 4 median steps (0.160 s), the first 0.440 s long from t = 3.960 s, the longest "
                           "0.440 s; pass --fix-gaps to hold the last field across them")
    log = load_log(path, fix_gaps=True)
    assert "held across them" in " ".join(log.meta["warnings"])
    held = (log.t > 3.96) & (log.t < 4.4)
    assert np.ptp(log.array("mag_x")[held]) == 0.0


# -- bad files ---------------------------------------------------------------------------------

def _one_line_error(run, path, *args) -> str:
    code, out, err = run("replay", path, *args)
    assert code == 2 and out == "" and "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0], err
    return lines[0]


def test_without_a_magnetometer_or_a_gyro(tmp_path, run):
    path = turning_flight(mag_hz=None).write(tmp_path / "nomag.ulg")
    line = _one_line_error(run, path)
    assert "no magnetometer: neither sensor_combined.magnetometer_ga nor a vehicle_magnetometer topic" in line
    assert "(topics: sensor_combined, vehicle_attitude)" in line
    w = turning_flight()
    w.subscriptions = [s for s in w.subscriptions if s[1] != "sensor_combined"]
    line = _one_line_error(run, w.write(tmp_path / "nogyro.ulg"))
    assert "no gyro: the ULog has no sensor_combined topic" in line


def test_a_truncated_file_is_refused_where_pyulog_raises_and_where_it_reads_partial_data(tmp_path, run):
    data = turning_flight().bytes()
    # inside the 16-byte header: pyulog raises
    (tmp_path / "head.ulg").write_bytes(data[:10])
    assert "shorter than a ULog header (16 bytes)" in _one_line_error(run, tmp_path / "head.ulg")
    # inside a data message: pyulog returns the messages before the cut without a word
    from pyulog import ULog

    cut = len(data) * 2 // 3 + 5
    (tmp_path / "cut.ulg").write_bytes(data[:cut])
    partial = ULog(str(tmp_path / "cut.ulg"))
    assert not partial.file_corruption and partial.data_list  # (what pyulog makes of it)
    line = _one_line_error(run, tmp_path / "cut.ulg")
    assert f"the ULog file is truncated: it ends inside a message at byte {cut}" in line
    # inside the definitions: the first format message cut short
    (tmp_path / "defs.ulg").write_bytes(data[:60])
    assert "truncated" in _one_line_error(run, tmp_path / "defs.ulg")


def test_a_nan_sample_is_refused_with_its_time(tmp_path, run):
    w = turning_flight()
    rows = w.subscriptions[0][2]
    rows["gyro_rad"][1234, 1] = np.nan
    line = _one_line_error(run, w.write(tmp_path / "nan.ulg"))
    assert line.endswith("sensor_combined.gyro_rad has 1 NaN or infinite sample(s), the first at t = 6.170 s; the "
                         "sensor data must be finite")


def test_not_a_ulog_and_no_such_file(tmp_path, run):
    (tmp_path / "x.ulg").write_bytes(b"time,gyro_z\n0,1\n1,2\n" * 3)
    assert "not a ULog file (it does not start with the ULog magic bytes)" in _one_line_error(run, tmp_path / "x.ulg")
    assert "no such log file" in _one_line_error(run, tmp_path / "missing.ulg")


def test_instance_must_be_a_whole_number():
    with pytest.raises(YawtuneError, match="whole number"):
        load_log(REPO / "nowhere.ulg", instance=-1)


# -- the real files (../shared) ---------------------------------------------------------------

@pytest.fixture
def ulog_dir():
    if not all((ULOG_DIR / f).is_file() for f in REAL):
        pytest.skip(f"PX4 ULog files not found at {ULOG_DIR} (only present beside the project checkout)")
    return ULOG_DIR


def test_real_files_frames_agree_with_the_onboard_estimator(ulog_dir):
    """FRD / NED: the accelerometer turned by the onboard attitude is (0, 0, −1 g), the field's
    horizontal part points to the estimator's north within a few degrees, and the gyro's
    vertical rate follows the estimator's yaw."""
    from yawtune.geometry import quat_to_matrix

    for name, field_north in zip(REAL, (0.12, 0.0), strict=True):
        log = load_log(ulog_dir / name)
        q = np.stack([log.array(f"truth_q{c}") for c in "wxyz"], axis=1)
        ok = np.all(np.isfinite(q), axis=1)
        r = quat_to_matrix(q[ok])
        acc = np.einsum("nij,nj->ni", r, log.vector(("acc_x", "acc_y", "acc_z"))[ok]).mean(axis=0)
        assert acc == pytest.approx([0, 0, -0.99], abs=0.02)
        mag = np.einsum("nij,nj->ni", r, log.vector(("mag_x", "mag_y", "mag_z"))[ok])
        assert np.degrees(np.arctan2(mag[:, 1], mag[:, 0])).mean() == pytest.approx(field_north, abs=4.0)
        assert mag[:, 2].mean() > 0.4  # down in the northern hemisphere


@pytest.mark.slow
def test_real_files_columns_and_replay(ulog_dir, run):
    code, out, err = run("columns", ulog_dir / REAL[0])
    assert code == 0, err
    flat = " ".join(out.split())
    assert "PX4 ULog, 17070 samples at 250.0 Hz, 68.9 s" in flat and "sensor_combined.magnetometer_ga[0]" in flat
    code, out, err = run("columns", ulog_dir / REAL[1], "--json")
    assert code == 0, err
    info = json.loads(out)
    assert info["format"].startswith("PX4 ULog, 2028 samples") and "vehicle_magnetometer instance 0" in info["notes"][1]
    for name in REAL:
        code, out, err = run("replay", ulog_dir / name, "-f", "thesis", "-p", "tab3", "--json")
        assert code == 0, err
        obj = json.loads(out)
        assert obj["reference"]["label"].startswith("onboard estimator")
        (r,) = obj["results"]
        assert 0 < r["scores"]["rmse"] < 5


@pytest.mark.slow
def test_real_files_optimise_cross_validated(ulog_dir, run, tmp_path):
    code, out, err = run("optimise", ulog_dir / REAL[0], ulog_dir / REAL[1], "--cv", "2", "--trials", "3",
                         "--seed", "1", "--storage", f"sqlite:///{tmp_path / 's.db'}", "--study", "cv",
                         "--out", tmp_path / "best.toml", "--json")
    assert code == 0, err
    cv = json.loads(out)["cross_validation"]
    assert cv["objective"] == "rmse_abs" and cv["folds"] == 2  # (the onboard reference taken as BROAD's truth, for now)
    folds = cv["configurations"][0]["folds"]
    assert sorted(Path(f["heldout"][0]).name for f in folds) == sorted(REAL)
    assert all(math.isfinite(f["tuned"]) and f["tuned"] > 0 for f in folds)
