"""The journey of a CSV export as a recording rig writes it (docs/logs.md), made from an
emulated log: a title line, a group line over a component line, SI units, ';' between the
fields, four rounded repeated time stamps, missing samples, one decimal-comma cell and an
orientation truth as a quaternion in a frame turned TURN deg from north, read by position
through a mapping. Its scores are the emulator's own truth's once the frame's heading offset
is removed, and replay, ``benchmark logs`` and optimise show one number for it."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from truth_logs import SENSORS, TURN, emulated, truth_quaternion, write_csv

from yawtune.geometry import G_STD

#: (group, its components), in the file's order: the export's two header lines
GROUPS = [("Time", ["s"]), ("Gyroscope", ["X", "Y", "Z"]), ("Magnetometer", ["X", "Y", "Z"]),
          ("Accelerometer", ["X", "Y", "Z"]), ("Attitude", ["roll", "pitch"]), ("Truth", ["W", "X", "Y", "Z"])]
#: (canonical column, factor from yawtune's unit to the export's, the export's unit), in the file's order
COLUMNS = [("t", 1.0, "s"), *((f"gyro_{a}", math.pi / 180.0, "rad/s") for a in "xyz"),
           *((f"mag_{a}", 100.0, "µT") for a in "xyz"), *((f"acc_{a}", G_STD, "m/s^2") for a in "xyz"),
           ("roll", 1.0, "deg"), ("pitch", 1.0, "deg"), *((f"truth_q{c}", 1.0, None) for c in "wxyz")]
REPEATS = (400, 1100, 1900, 2600)  # rows whose stamp is rounded down onto the one before
GAPS = ((700, 2), (1500, 4), (2300, 3))  # (first row, rows) missing
COMMA_ROW = 1300  # the row whose gyro_z cell is written with a decimal comma
FILTERS = ("-f", "gyro", "-f", "thesis")


def _mapping_text() -> str:
    """Every column by position (``#N``), with the unit the export writes it in; no truth_frame,
    and no header_lines: the two header lines under the title are sniffed."""
    rows = ["[columns]"]
    for i, (name, _f, unit) in enumerate(COLUMNS):
        rows.append(f'"#{i + 1}" = ' + (f'{{ name = "{name}", unit = "{unit}" }}' if unit else f'"{name}"'))
    return "\n".join(rows) + "\n"


def _write_export(log, path):
    """``log`` as the rig's export, its truth turned by TURN; returns the rows kept and the
    file lines of the first repeated stamp and of the decimal-comma cell."""
    keep = np.ones(len(log), dtype=bool)
    for start, count in GAPS:
        keep[start:start + count] = False
    rows = np.flatnonzero(keep)
    t = log.t.copy()
    for r in REPEATS:
        t[r] = t[r - 1]
    q = truth_quaternion(log, TURN)
    values = {"t": t, **{c: log.array(c) for c in SENSORS if c != "t"},
              **{f"truth_q{c}": q[:, j] for j, c in enumerate("wxyz")}}
    columns = [values[name] * f for name, f, _u in COLUMNS]
    gz = [c for c, _f, _u in COLUMNS].index("gyro_z")
    lines = ["Motion capture rig export, session 3, IMU 1 (SI units)",
             ";".join(g + ";" * (len(parts) - 1) for g, parts in GROUPS),
             ";".join(p for _g, parts in GROUPS for p in parts)]
    where = {}
    for r in rows:
        cells = [repr(float(col[r])) for col in columns]
        if r == COMMA_ROW:  # all its digits, so that the comma is the only difference
            assert "." in cells[gz]
            cells[gz] = cells[gz].replace(".", ",")
            where["comma_line"] = len(lines) + 1
        if r == REPEATS[0]:
            where["repeat_line"] = len(lines) + 1
        if r == GAPS[0][0] + GAPS[0][1]:
            where["gap_line"] = len(lines) + 1
        lines.append(";".join(cells))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    # the emulator's calibration and firmware set (the filters' exact inputs), no word on the truth's frame
    side = {"format": "yawtune-sidecar", "calibration": log.meta["calibration"],
            "firmware_params": log.meta["firmware_params"]}
    path.with_suffix(".yawtune.json").write_text(json.dumps(side))
    return {"rows": rows, **where}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    from yawtune import load_log

    d = tmp_path_factory.mktemp("recorded")
    log = emulated()
    path, mapping = d / "rig.csv", d / "rig.toml"
    info = _write_export(log, path)
    mapping.write_text(_mapping_text(), encoding="utf-8")
    read = load_log(path, mapping=mapping)
    # the reference: the rows as read (the repaired stamps, the sensors as converted) in a plain
    # CSV with the emulator's own, north-aligned truth: only the truth's frame differs
    own = write_csv(read, d / "own.csv", truth_quaternion(log)[info["rows"]])
    # the same, with the turned truth, in a file optimise reads without a mapping
    plain = write_csv(read, d / "plain.csv", truth_quaternion(log, TURN)[info["rows"]])
    return {"log": log, "read": read, "path": path, "mapping": mapping, "own": own, "plain": plain, **info}


def _json(run, *args):
    code, out, err = run(*args)
    assert code == 0, (args, err)
    return json.loads(out)


def _scores(obj) -> dict:
    return {r["label"]: r["scores"] for r in obj["results"]}


def test_the_export_reads_as_recorded(recorded):
    """The two header lines (a preamble above), ``#N``, the units, the repairs: one warning each."""
    log, read, rows = recorded["log"], recorded["read"], recorded["rows"]
    assert len(read) == len(rows) == len(log) - 9
    assert read.meta["warnings"] == [
        f"1 cell(s) with a decimal comma in a file of decimal points, first at line {recorded['comma_line']}: "
        "read as numbers",
        f"4 repeated time stamp(s) (rounded, within one median step), first at line {recorded['repeat_line']}: "
        "spread evenly between their neighbours (--strict-time refuses them)",
        f"time jumps by more than 1.5× the median step (0.01 s) at {len(GAPS)} place(s), first at line "
        f"{recorded['gap_line']}: samples may be missing",
    ]
    for name in SENSORS[1:]:  # rad/s → deg/s, µT → G, m/s² → g; the comma cell with all its digits
        want = log.array(name)[rows]
        assert np.abs(read.array(name) - want).max() <= 1e-12 * max(1.0, np.abs(want).max()), name
    t = read.t
    assert np.all(np.diff(t) > 0)
    for r in REPEATS:  # spread halfway between the stamps around it
        i = int(np.searchsorted(rows, r))
        assert t[i] == pytest.approx((log.t[r - 1] + log.t[r + 1]) / 2, abs=1e-12)
    assert read.meta.get("truth_frame") is None  # neither the mapping nor the sidecar says north


def test_replay_scores_the_turned_frame_as_the_emulators_own_truth(run, recorded):
    obj = _json(run, "replay", recorded["path"], "--mapping", recorded["mapping"], *FILTERS, "--json")
    assert obj["warnings"] == recorded["read"].meta["warnings"]
    assert sum("decimal comma" in w for w in obj["warnings"]) == 1
    assert sum("repeated time stamp" in w for w in obj["warnings"]) == 1
    got = _scores(obj)
    want = _scores(_json(run, "replay", recorded["own"], *FILTERS, "--json"))
    assert got.keys() == want.keys() == {"gyro", "thesis[firmware]"}
    for label, s in got.items():
        o = want[label]
        for key in ("rmse_abs", "rmse", "drift", "max_abs"):
            assert s[key] == pytest.approx(o[key], abs=1e-6), (label, key)
        # the truth turned by +TURN: the error, and so its offset, by −TURN
        assert (o["heading_offset"] - s["heading_offset"]) % 360.0 == pytest.approx(TURN, abs=1e-6), label
    assert got["thesis[firmware]"]["rmse_abs"] < 1.0  # the 130° of the frame removed, not scored


def test_benchmark_logs_shows_replays_rmse_abs(run, recorded):
    obj = _json(run, "benchmark", "logs", recorded["path"], "--mapping", recorded["mapping"],
                "-f", "thesis[tab4]", "-f", "gyro", "--json")
    rows = {r["filter"]: r for r in obj["trials"]}
    from yawtune import replay
    from yawtune.filters.params import FilterParams

    # the benchmark's rows start from the absolute magnetic heading (yawtune/benchmark.py, _row_params)
    p = FilterParams.preset("tab4").replace(heading="absolute")
    want = {r.label: r.scores for r in replay(recorded["read"], filters=["thesis", "gyro"], params=p).runs}
    assert rows["thesis[tab4]"]["trial"] == "rig.csv"
    # one scoring function (yawtune/benchmark.py, score_run_heading): bit for bit
    assert rows["thesis[tab4]"]["heading_rmse"] == want["thesis[tab4]"]["rmse_abs"]
    assert rows["gyro"]["heading_rmse"] == want["gyro"]["rmse_abs"]
    assert rows["thesis[tab4]"]["heading_offset"] == want["thesis[tab4]"]["heading_offset"]
    assert rows["thesis[tab4]"]["heading_rmse"] < 5.0


@pytest.mark.slow  # a 3-trial study
def test_optimise_minimises_the_number_replay_shows_on_the_export(run, recorded, tmp_path, monkeypatch):
    """optimise reads the export through its mapping, as replay does, and replay of the
    study's set shows the study's best value, bit for bit; the plain CSV of the same rows
    gives the same study."""
    monkeypatch.chdir(tmp_path)
    s = _json(run, "optimise", recorded["path"], "--mapping", recorded["mapping"], "--trials", "3", "--seed", "1",
              "--storage", tmp_path / "s.db", "--study", "rig", "--out", tmp_path / "best.toml", "--json")
    assert s["objective"] == "rmse_abs"  # an orientation truth in a frame of unknown heading
    best = s["best"]["values"][0]
    obj = _json(run, "replay", recorded["path"], "--mapping", recorded["mapping"], "--params", tmp_path / "best.toml",
                "-f", "thesis", "--json")
    (result,) = obj["results"]
    assert result["scores"][s["objective"]] == best
    plain = _json(run, "optimise", recorded["plain"], "--trials", "3", "--seed", "1", "--storage", tmp_path / "p.db",
                  "--study", "plain", "--out", tmp_path / "plain.toml", "--json")
    assert plain["best"]["values"][0] == best  # the same rows, read through either door


def test_a_mapping_is_refused_without_log_files(run):
    code, _, err = run("optimise", "--suite", "thesis", "--mapping", "m.toml", "--trials", "2", "--no-progress")
    assert code == 2 and err.startswith("yawtune: error:") and "--mapping" in err and len(err.splitlines()) == 1, err
