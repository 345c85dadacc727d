"""The command line: `yawtune replay` and `yawtune columns`, good and bad input.

Most cases run the real entry point :func:`yawtune.cli.main` in this process (it is what
the console script and ``python -m yawtune`` call, and it is what turns a
:class:`~yawtune.errors.YawtuneError` into ``yawtune: error: …`` and exit status 2);
a few run ``python -m yawtune`` as a subprocess to prove the same at the process
boundary. Every bad input must give exactly one line on stderr naming the file (and
line/column where that applies), exit status 2, no traceback, nothing on stdout, and
leave every file in its directory byte-for-byte as it was.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from yawtune.io import load_log
from yawtune.io.columns import describe
from yawtune.replay import replay as run_replay

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "tests" / "data"
SCORES = ("drift", "drift_rate", "rmse", "max_abs", "rmse_abs")


# -- helpers ------------------------------------------------------------------------------
def snapshot(directory: Path) -> dict[str, str]:
    return {str(p.relative_to(directory)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(directory.rglob("*")) if p.is_file()}


def run_process(*args: str | Path, cwd: Path = REPO):
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""), COLUMNS="100")
    p = subprocess.run([sys.executable, "-m", "yawtune", *map(str, args)], capture_output=True, text=True,
                       cwd=cwd, env=env, timeout=120)
    return p.returncode, p.stdout, p.stderr


def assert_one_line_error(code: int, out: str, err: str, *, names: str | Path | None, match: str) -> str:
    import re

    assert "Traceback" not in err, err
    assert code == 2, (code, out, err)
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith("yawtune: error: ")
    if names is not None:
        assert str(names) in line, line
    assert re.search(match, line), f"{match!r} not in {line!r}"
    return line


def good_csv(n: int = 300, rate: float = 100.0) -> str:
    """A small level log: a steady 10°/s turn seen by gyro and magnetometer."""
    lines = ["t,gyro_z,mag_x,mag_y,mag_z"]
    for i in range(n):
        t = i / rate
        psi = math.radians(10.0 * t)
        lines.append(f"{t!r},{10.0!r},{0.202 * math.cos(psi)!r},{-0.202 * math.sin(psi)!r},0.442")
    return "\n".join(lines) + "\n"


@pytest.fixture
def log_csv(tmp_path) -> Path:
    p = tmp_path / "log.csv"
    p.write_text(good_csv(), encoding="utf-8")
    return p


# -- bad input, one by one -----------------------------------------------------------------
PNG = (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\x00\x00\x00\x01\x00\x00\x00\x01\x08\x06\x00\x00\x00\x1f\x15\xc4"
       b"\x89\x00\x00\x00\rIDATx\x9cc\xf8\x0f\x00\x00\x01\x01\x00\x05\x18\xd8N\x00\x00\x00\x00IEND\xaeB`\x82")


def _gaps(gap_rows: range) -> str:
    lines = good_csv(60).splitlines()
    for r in gap_rows:
        f = lines[1 + r].split(",")
        f[1] = ""
        lines[1 + r] = ",".join(f)
    return "\n".join(lines) + "\n"


def _longer(line: int, extra: str) -> bytes:
    """good_csv(6) with ``extra`` fields appended to (1-based) file line ``line``."""
    lines = good_csv(6).splitlines()
    lines[line - 1] += extra
    return ("\n".join(lines) + "\n").encode()


def _times(ts) -> str:
    return "t,gyro_z,mag_x,mag_y,mag_z\n" + "".join(f"{t},1,0.2,0,0.44\n" for t in ts)


# (id, file name, file content, extra CLI arguments, regex the message must match)
BAD_FILES = [
    ("empty", "empty.csv", b"", [], r"the file is empty"),
    ("binary", "noise.csv", bytes(range(256)) * 8, [], r"not a CSV text file \(it contains binary data\)"),
    ("png", "picture.png", PNG, [], r"not a CSV text file"),
    ("png named csv", "picture.csv", PNG, [], r"not a CSV text file"),
    ("one field per line", "words.csv", b"hello\nworld\nfoo\n", [],
     r"not a CSV file \(no ',', ';' or tab separates the fields of line 1\)"),
    ("missing required column", "nomag.csv", b"Zeit;Drehrate_z;mag_x\n0;1;0,2\n0,01;1;0,2\n", [],
     r"missing column\(s\) mag_y, mag_z; found t, gyro_z, mag_x\. Map them with --mapping FILE\.toml"),
    ("nothing recognised", "foreign.csv", b"A;B;C\n1;2;3\n", [],
     r"no column is recognised \(found: A, B, C\); map them with --mapping FILE\.toml"),
    ("text in a number column", "text.csv", good_csv(5).replace("0.01,10.0", "0.01,zehn").encode(), [],
     r"line 3, column 'gyro_z': 'zehn' is not a number \(1 such cell\(s\) in this column\)"),
    ("empty cells", "gaps.csv", _gaps(range(10, 12)).encode(), [],
     r"column 'gyro_z' has 2 empty or NaN cell\(s\), at line 12, line 13; use --fix-gaps"),
    ("nan cells", "nans.csv", good_csv(20).replace(",0.442\n", ",nan\n", 4).encode(), [],
     r"column 'mag_z' has 4 empty or NaN cell\(s\), at line 2, line 3, line 4, …"),
    ("long gap with --fix-gaps", "longgap.csv", _gaps(range(20, 35)).encode(), ["--fix-gaps"],
     r"column 'gyro_z' has a gap of 15 empty cell\(s\) from line 22 that --fix-gaps cannot fill"),
    # more than a median step back (a stamp within one step back or repeated is spread: docs/logs.md)
    ("time backwards", "back.csv", _times([0, 0.01, 0.02, 0.005, 0.03]).encode(), [],
     r"time goes backwards at line 5 \(t = 0\.005 s after 0\.02 s\); time stamps must increase"),
    ("time repeats", "repeat.csv", _times([0, 0.01, 0.02, 0.02, 0.03]).encode(), ["--strict-time"],
     r"time repeats at line 5 \(t = 0\.02 s after 0\.02 s\)"),
    ("unknown unit", "unit.csv", good_csv(5).replace("gyro_z", "gyro_z [furlong/s]").encode(), [],
     r"column 'gyro_z \[furlong/s\]': unknown unit 'furlong/s' for a rate column; known: .*rad/s"),
    ("first row with extra fields", "ragged.csv", _longer(2, ",7,8"), [],
     r"line 2 has 7 fields, more than the 5 of the header; check the delimiter"),
    ("later row with extra fields", "ragged4.csv", _longer(4, ",7,8"), [], r"line 4 has 7 fields, more than the 5"),
    ("a row with one field too many", "ragged1.csv", _longer(5, ",1"), [], r"line 5 has 6 fields, more than the 5"),
    ("no time column", "notime.csv", b"gyro_z;mag_x;mag_y;mag_z\n1;0,2;0;0,4\n", [],
     r"no time column; give the sample rate with --rate HZ"),
    ("--rate with a time column", "log.csv", good_csv(5).encode(), ["--rate", "100"],
     r"the file has a time column; --rate is only for files without one"),
]


@pytest.mark.parametrize("name, content, extra, match", [b[1:] for b in BAD_FILES], ids=[b[0] for b in BAD_FILES])
def test_bad_log_file(run, tmp_path, name, content, extra, match):
    path = tmp_path / name
    path.write_bytes(content)
    before = snapshot(tmp_path)
    assert_one_line_error(*run("replay", path, *extra), names=path, match=match)
    assert snapshot(tmp_path) == before


def test_missing_file(run, tmp_path):
    path = tmp_path / "no_such_log.csv"
    assert_one_line_error(*run("replay", path), names=path, match=r"no_such_log\.csv: no such log file$")
    assert_one_line_error(*run("columns", path), names=path, match=r"no such log file$")
    assert_one_line_error(*run("replay", tmp_path), names=tmp_path, match=r"is a directory, not a log file")
    assert snapshot(tmp_path) == {}


def test_fix_gaps_repairs_a_short_gap_only_when_asked(run, tmp_path):
    path = tmp_path / "gaps.csv"
    path.write_bytes(_gaps(range(10, 12)).encode())
    before = snapshot(tmp_path)
    assert_one_line_error(*run("replay", path, "-f", "gyro"), names=path, match=r"2 empty or NaN cell")
    code, out, err = run("replay", path, "--fix-gaps", "-f", "gyro", "--json")
    assert code == 0, err
    res = json.loads(out)
    assert res["warnings"] == ["--fix-gaps: interpolated 2 cell(s) in 1 gap(s) of column 'gyro_z'"]
    # the gap was in a constant 10°/s column: the repaired log integrates exactly as the full one
    full = tmp_path.parent / "full.csv"
    full.write_text(good_csv(60), encoding="utf-8")
    code, out_full, _ = run("replay", full, "-f", "gyro", "--json")
    assert json.loads(out_full)["results"][0]["scores"] == res["results"][0]["scores"]
    assert snapshot(tmp_path) == before


BAD_OPTIONS = [
    ("unknown preset", ["--preset", "tab9"], r"unknown preset 'tab9': choose one of tab3, tab4, tab5, tab6"),
    ("unknown parameter", ["--set", "th_foo=1"],
     r"--set th_foo=1: unknown parameter 'th_foo': the parameters are th_gyro, th_norm, th_diff, mean_size"),
    ("out of range", ["--set", "mean_size=0"],
     r"--set mean_size=0: parameter mean_size = 0 is out of range: it must be an integer from 1 to 100000"),
    ("negative threshold", ["--set", "th_gyro=-0.5"], r"th_gyro = -0.5 is out of range"),
    ("infinite threshold", ["--set", "th_diff=inf"], r"th_diff = inf is out of range: it must be a finite number"),
    ("not a number", ["--set", "mean_size=ten"], r"parameter mean_size = 'ten' is not a valid value"),
    ("not name=value", ["--set", "mean_size"], r"--set 'mean_size': write it as name=value"),
    ("bad tilt", ["--set", "tilt=sideways"], r"tilt = 'sideways': choose one of corrected, thesis, off"),
    ("tau_mag below 0.1 s", ["--set", "tau_mag=0"],
     r"--set tau_mag=0: parameter tau_mag = 0.0 is out of range: it must be a finite number ≥ 0.1 s \(the sample"),
    ("unknown blend", ["--set", "blend=kalman"], r"blend = 'kalman': choose one of thesis, time_constant"),
    ("the second --set is named", ["--set", "mean_size=5", "--set", "period=0"], r"^yawtune: error: --set period=0: "),
    ("clean end before start", ["--clean", "5:1"], r"--clean window '5:1': END must be after START"),
    ("clean not a window", ["--clean", "abc"], r"--clean 'abc': write windows as START:END seconds"),
    ("clean outside the log", ["--clean", "100:200"], r"no sample lies in the --clean windows \(log spans 0–2\.99 s\)"),
    ("checkpoint outside", ["--checkpoint", "99:0"], r"--checkpoint at 99 s lies outside the log"),
    ("unknown filter", ["-f", "kalman"], r"unknown filter 'kalman': choose from gyro, concept1, reject, thesis"),
    ("no truth", ["--reference", "truth"], r"--reference truth needs a truth_yaw column"),
    ("bad reference", ["--reference", "north"], r"--reference 'north': choose auto, truth, mag or checkpoint"),
    ("same set twice", ["--preset", "tab3", "--preset", "tab3"], r"parameter sets need distinct names"),
    ("bad --out", ["--out", "{tmp}/r.txt"], r"--out .*r\.txt: use a \.csv or \.parquet file name"),
    ("bad --plot", ["--plot", "{tmp}/r.jpg"], r"--plot .*r\.jpg: use a \.png, \.pdf or \.svg file name"),
]


@pytest.mark.parametrize("extra, match", [b[1:] for b in BAD_OPTIONS], ids=[b[0] for b in BAD_OPTIONS])
def test_bad_option(run, tmp_path, log_csv, extra, match):
    before = snapshot(tmp_path)
    args = [a.replace("{tmp}", str(tmp_path)) for a in extra]
    assert_one_line_error(*run("replay", log_csv, *args), names=None, match=match)
    assert snapshot(tmp_path) == before


BAD_SIDE_FILES = [
    ("mapping does not parse", "--mapping", "map.toml", b"[columns\n\"a\" = \n",
     r"the mapping file does not parse as TOML \(.*line 1, column 9\)"),
    ("mapping names no column", "--mapping", "map.toml", b"[columns]\n\"Gz\" = \"gyroz\"\n",
     r"column 'Gz': 'gyroz' is not a yawtune column"),
    ("mapping is binary", "--mapping", "map.toml", PNG, r"the mapping file does not parse as TOML"),
    ("mapping is a directory", "--mapping", "", None, r"is a directory, not a mapping file"),
    ("mapping missing", "--mapping", "none.toml", None, r"no such mapping file"),
    ("params do not parse", "--params", "p.toml", b"th_gyro = = 1\n", r"the parameter file does not parse as TOML"),
    ("params unknown name", "--params", "p.toml", b"[filter]\nth_foo = 1\n", r"unknown parameter 'th_foo'"),
    ("params out of range", "--params", "p.toml", b"[filter]\nmean_size = 0\n",
     r"p\.toml: parameter mean_size = 0 is out of range"),
    ("params is a directory", "--params", "", None, r"is a directory, not a parameter file"),
    ("params missing", "--params", "none.toml", None, r"no such parameter file"),
]


@pytest.mark.parametrize("option, name, content, match", [b[1:] for b in BAD_SIDE_FILES],
                         ids=[b[0] for b in BAD_SIDE_FILES])
def test_bad_mapping_or_parameter_file(run, tmp_path, log_csv, option, name, content, match):
    side = tmp_path / "side"
    side.mkdir()
    path = side / name if name else side
    if content is not None:
        path.write_bytes(content)
    before = snapshot(tmp_path)
    assert_one_line_error(*run("replay", log_csv, option, path), names=path, match=match)
    if option == "--mapping":
        assert_one_line_error(*run("columns", log_csv, option, path), names=path, match=match)
    assert snapshot(tmp_path) == before


def test_bad_input_at_the_process_boundary(tmp_path):
    """The same one-line errors from a real `python -m yawtune` process."""
    text = tmp_path / "text.csv"
    text.write_bytes(b"Zeit;Drehrate_z;mag_x;mag_y;mag_z\n0;1;0,2;0;0,4\n0,01;eins;0,2;0;0,4\n")
    before = snapshot(tmp_path)
    assert_one_line_error(*run_process("replay", text), names=text,
                          match=r"line 3, column 'Drehrate_z': 'eins' is not a number")
    assert_one_line_error(*run_process("replay", tmp_path / "missing.csv"), names=tmp_path / "missing.csv",
                          match="no such log file")
    good = tmp_path / "good.csv"
    good.write_text(good_csv(), encoding="utf-8")
    before = snapshot(tmp_path)
    assert_one_line_error(*run_process("replay", good, "--set", "mean_size=0"), names=None,
                          match=r"mean_size = 0 is out of range")
    assert snapshot(tmp_path) == before


# -- good paths --------------------------------------------------------------------------------
def _library(path: Path, filters, **kw):
    return run_replay(load_log(path, **kw), filters)


def _rows(out: str) -> dict[str, list[str]]:
    return {cells[0]: cells[1:] for cells in
            ([c.strip() for c in line.split("│")[1:-1]] for line in out.splitlines() if line.startswith("│"))}


def test_replay_prints_the_compact_table_by_default(run):
    """filter, drift, rmse, max_abs, detections, not ready: what fits 80 columns."""
    path = DATA / "small_de.csv"
    code, out, err = run("replay", path)
    assert code == 0, err
    rows = _rows(out)
    lib = {r.label: r.scores for r in _library(path, ("gyro", "concept1", "reject", "thesis")).runs}
    assert list(rows) == list(lib)
    for label, s in lib.items():
        assert rows[label][:3] == [f"{s[k]:.3f}" for k in ("drift", "rmse", "max_abs")], label
    assert rows["thesis[tab4]"][3:] == ["4", "87.2 %"] and rows["gyro"][3:] == ["–", "–"]
    assert "drift_rate" not in out and "precision" not in out
    # every line fits, but for the log's path, which is never cut (in a deep checkout it is
    # longer than 80 columns and has the title's first line to itself)
    assert all(len(line) <= 80 or line.strip() == str(path) for line in out.splitlines()), out


def test_replay_prints_the_table(run):
    path = DATA / "small_de.csv"
    before = snapshot(DATA)
    code, out, err = run("replay", path, "--wide")
    assert code == 0, err
    assert snapshot(DATA) == before
    # (the title line starts with the log's path: wrapped at 80 columns when the checkout's path is long)
    assert "500 samples, 5.0 s, reference: truth" in " ".join(out.split())
    rows = {cells[0]: cells[1:] for cells in
            ([c.strip() for c in line.split("│")[1:-1]] for line in out.splitlines() if line.startswith("│"))}
    assert list(rows) == ["gyro", "concept1[tab4]", "reject[tab4]", "thesis[tab4]"]
    lib = _library(path, ("gyro", "concept1", "reject", "thesis"))
    for r in lib.runs:
        expect = [f"{r.scores[k]:.3f}" for k in SCORES]
        assert rows[r.label][:5] == expect, r.label
    # the truth's frame is not declared north-aligned: the offset removed from rmse_abs (docs/logs.md §5)
    assert rows["thesis[tab4]"][5] == f"{lib.runs[3].scores['heading_offset']:.2f}" == "0.16"
    # the detection columns: the magnet at 3.5–4 s is found by the thesis filter
    assert rows["thesis[tab4]"][6:] == ["4", "0.25", "1.00", "87.2 %"]
    assert rows["gyro"][6:] == ["–", "–", "–", "–"]
    assert "…" not in out  # no number cut short, however narrow the output
    # a truth reference needs no caveat; the 500-sample log leaves mean_size 100 mostly not ready
    assert "note:" not in err and "thesis[tab4] not ready for 87.2 % of the log" in " ".join(err.split())


def test_replay_of_a_log_without_truth_says_it_scored_against_the_magnetometer(run):
    code, out, err = run("replay", DATA / "framed_en.csv", "-f", "thesis")
    assert code == 0
    assert "reference: mag (whole log, not validated" in " ".join(out.split())
    # (after the warning that the log turns during the first 2000 samples)
    # (the note is wrapped to the terminal's width: compare it with its lines joined)
    last = err[err.rindex("note: "):]
    assert " ".join(last.split()).startswith("note: scored against the magnetometer over the whole log; restrict "
                                             "with --clean")


def test_replay_json_is_one_object_with_the_documented_keys(run):
    path = DATA / "small_de.csv"
    code, out, err = run("replay", path, "--json")
    assert code == 0, err
    obj = json.loads(out)  # the whole of stdout is one JSON document …
    assert isinstance(obj, dict) and out.lstrip().startswith("{") and out.rstrip().endswith("}")
    assert {"log", "reference", "results"} <= set(obj)
    assert obj["log"] == str(path)
    assert obj["reference"]["kind"] == "truth" and obj["reference"]["validated"] is True
    assert obj["samples"] == 500
    assert [r["filter"] for r in obj["results"]] == ["gyro", "concept1", "reject", "thesis"]
    lib = {r.label: r for r in _library(path, ("gyro", "concept1", "reject", "thesis")).runs}
    for r in obj["results"]:
        assert {"filter", "params", "scores"} <= set(r)
        assert set(SCORES) <= set(r["scores"])
        for k in SCORES:
            assert isinstance(r["scores"][k], float) and math.isfinite(r["scores"][k])
            assert r["scores"][k] == lib[r["label"]].scores[k]
    by = {r["filter"]: r for r in obj["results"]}
    assert by["gyro"]["params"] is None
    # every FilterParams field: the thesis's, then the variants' (design §10) at their plain defaults
    from yawtune.filters.params import PARAMETERS, FilterParams

    # (timing is in a set's dict only when it is "seconds": a samples set's JSON is as before)
    variants = {k: getattr(FilterParams(), k) for k in list(PARAMETERS)[list(PARAMETERS).index("hold") + 1:]
                if k != "timing"}
    assert by["thesis"]["params"] == {"th_gyro": 0.5, "th_norm": 0.1, "th_diff": 0.2, "mean_size": 100,
                                      "period": 10, "alpha_max": 0.1, "trust_step": 0.2, "tilt": "corrected",
                                      "heading": "relative", "hold": False, **variants, "name": "tab4"}
    # what the thesis is about: the magnet misleads plain rejection, the offset compensates it
    assert by["thesis"]["scores"]["rmse"] < by["reject"]["scores"]["rmse"] / 10
    assert abs(by["reject"]["scores"]["drift"]) > 10.0 > 1.0 > abs(by["thesis"]["scores"]["drift"])
    assert by["thesis"]["scores"]["recall"] == 1.0


def test_replay_with_rate_for_a_file_without_time(run, tmp_path):
    body = "\n".join(",".join(line.split(",")[1:]) for line in good_csv(250).splitlines()) + "\n"
    path = tmp_path / "notime.csv"
    path.write_text(body, encoding="utf-8")
    before = snapshot(tmp_path)
    assert_one_line_error(*run("replay", path), names=path, match=r"no time column; give the sample rate with --rate")
    out_path = tmp_path.parent / "notime_replayed.parquet"
    code, out, err = run("replay", path, "--rate", "50", "-f", "gyro", "--json", "--out", out_path)
    assert code == 0, err
    obj = json.loads(out)
    assert obj["samples"] == 250 and obj["duration"] == 249 / 50
    assert np.array_equal(pd.read_parquet(out_path)["t"].to_numpy(), np.arange(250) / 50.0)
    code, out, _ = run("columns", path, "--rate", "50")
    assert code == 0 and "no time column: pass --rate HZ (given: 50 Hz)" in out
    assert_one_line_error(*run("replay", path, "--rate", "0"), names=None,
                          match=r"--rate 0\.0: the sample rate must be a positive number of Hz")
    assert snapshot(tmp_path) == before


def test_replay_presets_params_and_set_side_by_side(run, tmp_path, log_csv):
    p = tmp_path / "mine.toml"
    p.write_text("[filter]\nth_gyro = 0.3\nmean_size = 20\n", encoding="utf-8")
    code, out, err = run("replay", log_csv, "-f", "thesis", "--preset", "tab3", "--preset", "tab6",
                         "--params", p, "--set", "period=5", "--json")
    assert code == 0, err
    res = json.loads(out)["results"]
    assert [r["label"] for r in res] == ["thesis[tab3+set]", "thesis[tab6+set]", "thesis[mine+set]"]
    assert [r["params"]["th_diff"] for r in res] == [0.1, 0.85, 0.2]
    assert [r["params"]["mean_size"] for r in res] == [100, 100, 20]
    assert {r["params"]["period"] for r in res} == {5}
    assert res[2]["params"]["th_gyro"] == 0.3


def test_replay_out_csv_has_the_logged_and_the_replayed_columns(run, tmp_path):
    out_path = tmp_path / "out" / "replayed.csv"
    code, out, err = run("replay", DATA / "small_de.csv", "-f", "thesis", "-f", "gyro", "--out", out_path)
    assert code == 0, err
    assert f"wrote {out_path}" in " ".join(out.split())  # wrapped at 80 columns where the path is long
    frame = pd.read_csv(out_path)
    logged = load_log(DATA / "small_de.csv")
    assert len(frame) == len(logged) == 500
    assert list(frame.columns[:11]) == ["t [s]", "gyro_x [deg/s]", "gyro_y [deg/s]", "gyro_z [deg/s]", "mag_x [G]",
                                        "mag_y [G]", "mag_z [G]", "roll [deg]", "pitch [deg]", "truth_yaw [deg]",
                                        "truth_disturbed [-]"]
    for c in ("thesis[tab4].yaw [deg]", "thesis[tab4].mag_angle [deg]", "thesis[tab4].offset [deg]",
              "thesis[tab4].alpha", "thesis[tab4].ready", "thesis[tab4].failed", "gyro.yaw [deg]", "reference [deg]"):
        assert c in frame.columns, c
    lib = {r.label: r for r in _library(DATA / "small_de.csv", ("thesis", "gyro")).runs}
    assert np.array_equal(frame["t [s]"].to_numpy(), logged.t)
    assert np.array_equal(frame["gyro_z [deg/s]"].to_numpy(), logged.array("gyro_z"))
    assert np.array_equal(frame["thesis[tab4].yaw [deg]"].to_numpy(), lib["thesis[tab4]"].outputs["yaw"])
    assert np.array_equal(frame["gyro.yaw [deg]"].to_numpy(), lib["gyro"].outputs["yaw"])
    assert frame["thesis[tab4].failed"].max() > 0  # the magnet was detected
    assert sorted(p.name for p in out_path.parent.iterdir()) == ["replayed.csv"]


def test_replay_out_parquet(run, tmp_path):
    out_path = tmp_path / "replayed.parquet"
    code, out, err = run("replay", DATA / "framed_en.csv", "-f", "thesis", "--out", out_path, "--json")
    assert code == 0, err
    json.loads(out)  # --out does not disturb the JSON on stdout
    frame = pd.read_parquet(out_path)
    logged = load_log(DATA / "framed_en.csv")
    assert list(frame.columns[:8]) == logged.columns
    assert np.array_equal(frame["mag_x"].to_numpy(), logged.array("mag_x"))
    lib = _library(DATA / "framed_en.csv", ("thesis",)).runs[0]
    for k, v in lib.outputs.items():
        assert np.array_equal(frame[f"thesis[tab4].{k}"].to_numpy(), v), k
    assert frame["thesis[tab4].ready"].dtype == bool


def test_replay_plot_writes_a_png(run, tmp_path):
    png = tmp_path / "fig.png"
    code, out, err = run("replay", DATA / "small_de.csv", "-f", "thesis", "--plot", png)
    assert code == 0, err
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    assert width >= 600 and height >= 400
    assert len(data) > 20_000  # a figure, not an empty canvas
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig.png"]


def test_columns_shows_source_canonical_unit_scale(run):
    code, out, err = run("columns", DATA / "framed_en.csv")
    assert code == 0, err
    # the first line(s): the file and its format, wrapped at the terminal's width
    assert " ".join(out.split()).startswith(f"{DATA / 'framed_en.csv'}: I8QuatPlay CSV, comma-separated, "
                                            "decimal point")
    # a listing: columns separated by runs of blanks (cells hold single blanks at most)
    lines = out.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("#")) + 2
    rows = [re.split(r"\s{2,}", line.strip()) for line in lines[start:start + 10]]
    assert rows[1] == ["2", "Zeit [ms]", "t", "ms", "0.001", "header unit"]
    assert rows[2] == ["3", "gyro_z [rad/s]", "gyro_z", "rad/s", "57.2958", "header unit"]
    assert rows[3] == ["4", "mag_x (uT)", "mag_x", "uT", "0.01", "header unit"]
    assert rows[6] == ["7", "winkel_z_mag", "mag_angle", "deg", "1", "assumed unit"]
    assert rows[7] == ["8", "yaw_filter_modi", "filter_mode", "-", "1", "assumed unit"]
    assert rows[8] == ["9", "yaw_filter_mag_trust_value", "trust", "-", "1", "assumed unit"]
    assert rows[0][1:3] == ["$", "–"] and rows[9][-1] == "framing"


def test_columns_json_and_mapping(run):
    code, out, _ = run("columns", DATA / "headerless.csv", "--mapping", DATA / "headerless.toml", "--json")
    assert code == 0
    info = json.loads(out)
    assert info == json.loads(json.dumps(describe(DATA / "headerless.csv", mapping=DATA / "headerless.toml")))
    by = {c["source"]: c for c in info["columns"]}
    assert (by["#4"]["name"], by["#4"]["scale"], by["#4"]["how"]) == ("mag_x", 0.0025, "mapping (scale)")
    assert (by["#2"]["name"], by["#2"]["unit"], by["#2"]["scale"]) == ("t", "ms", 0.001)
    assert by["#7"]["how"] == "ignored"


def test_columns_of_a_headerless_file_shows_the_positions_to_map(run):
    code, out, err = run("columns", DATA / "headerless.csv")
    assert code == 0, err
    assert "no header row; name the columns by position" in " ".join(out.split())
    assert "#2" in out and "#7" in out


def test_replay_good_path_at_the_process_boundary(tmp_path):
    src = DATA / "small_de.csv"
    log = tmp_path / "small_de.csv"
    shutil.copy(src, log)
    shutil.copy(src.with_suffix(".json"), tmp_path / "small_de.json")
    before = snapshot(tmp_path)
    code, out, err = run_process("replay", log, "-f", "thesis", "--json")
    assert code == 0, err
    obj = json.loads(out)
    assert obj["results"][0]["label"] == "thesis[tab4]"
    lib = _library(log, ("thesis",)).runs[0]
    assert obj["results"][0]["scores"]["rmse"] == lib.scores["rmse"]
    assert snapshot(tmp_path) == before


def test_ctrl_c_in_a_command_says_so_in_one_line(run, monkeypatch):
    # typer turns a KeyboardInterrupt into a silent exit 130; the CLI names it
    import importlib

    replay_module = importlib.import_module("yawtune.replay")  # (yawtune.replay is also the function)

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(replay_module, "replay", interrupted)
    code, out, err = run("replay", REPO / "logs" / "static_magnet.csv")
    assert (code, out, err) == (130, "", "yawtune: interrupted\n")


def test_ctrl_c_in_the_report_says_the_earlier_pdf_is_untouched(run, monkeypatch, tmp_path):
    import yawtune.report.build

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(yawtune.report.build, "build_report", interrupted)
    code, _, err = run("report", "--out", tmp_path / "r.pdf")
    assert (code, err.splitlines()[-1]) == (130, "yawtune: interrupted; the report was not written")
    (tmp_path / "r.pdf").write_bytes(b"%PDF-1.4 earlier")
    code, _, err = run("report", "--out", tmp_path / "r.pdf")
    assert err.splitlines()[-1] == f"yawtune: interrupted; the report was not written ({tmp_path / 'r.pdf'} is the " \
                                   "earlier one, untouched)"
    assert (tmp_path / "r.pdf").read_bytes() == b"%PDF-1.4 earlier"
