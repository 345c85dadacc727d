"""The I8QuatPlay importer and writer (design §2.1, yawtune/io/i8quatplay/).

Every test writes its input into ``tmp_path`` (or reads ``tests/data/``, see
``tests/data/make_data.py``) and checks that the file — and its directory — is
byte-for-byte unchanged afterwards, for good and for bad input alike.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from yawtune.errors import YawtuneError
from yawtune.io.columns import describe
from yawtune.io.i8quatplay import load_mapping, plan_read, read_i8quatplay, write_i8quatplay
from yawtune.log import COLUMNS, Log, log_from_arrays

DATA = Path(__file__).resolve().parent / "data"
RAD = 180.0 / math.pi


# -- helpers ----------------------------------------------------------------------------
def write(tmp_path: Path, name: str, content: str | bytes, encoding: str = "utf-8") -> Path:
    p = tmp_path / name
    p.write_bytes(content if isinstance(content, bytes) else content.encode(encoding))
    return p


def snapshot(directory: Path) -> dict[str, str]:
    """Every file below ``directory`` with the SHA-256 of its bytes."""
    return {
        str(p.relative_to(directory)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(directory.rglob("*"))
        if p.is_file()
    }


def read_untouched(path: Path, **kw) -> Log:
    """read_i8quatplay, asserting that nothing in the file's directory changed."""
    before = snapshot(path.parent)
    try:
        return read_i8quatplay(path, **kw)
    finally:
        assert snapshot(path.parent) == before, "the reader modified its input directory"


def bits(a) -> np.ndarray:
    """The raw 64-bit patterns of a float array (tells -0.0 from 0.0)."""
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64)).view(np.uint64)


# -- dialects and sniffing -----------------------------------------------------------------
def test_german_decimal_comma_semicolon(tmp_path):
    p = write(
        tmp_path,
        "de.csv",
        "Zeit;gyro_z;mag_x;mag_y;mag_z\n"
        "0,00;1,5;0,202;-0,001;0,442\n"
        "0,01;-2,25;0,2;1,5e-3;0,44\n"
        "0,02;,5;-,25;-2,5E+2;0\n",
    )
    log = read_untouched(p)
    assert log.meta["dialect"] == "semicolon-separated, decimal comma"
    assert log.columns == ["t", "gyro_z", "mag_x", "mag_y", "mag_z"]
    assert log.t.tolist() == [0.0, 0.01, 0.02]
    assert log.array("gyro_z").tolist() == [1.5, -2.25, 0.5]
    assert log.array("mag_x").tolist() == [0.202, 0.2, -0.25]
    assert log.array("mag_y").tolist() == [-0.001, 0.0015, -250.0]
    assert log.meta["first_line"] == 2


def test_german_decimal_comma_tab(tmp_path):
    p = write(tmp_path, "de.tsv", "Zeit\tDrehrate_z\tmag_x\n0\t1,5\t0,202\n0,01\t-2,25\t0,2\n")
    log = read_untouched(p)
    assert log.meta["dialect"] == "tab-separated, decimal comma"
    assert log.array("gyro_z").tolist() == [1.5, -2.25]
    assert log.array("mag_x").tolist() == [0.202, 0.2]


def test_tab_with_decimal_point_and_semicolon_with_decimal_point(tmp_path):
    tab = read_untouched(write(tmp_path, "a.tsv", "t\tgyro_z\n0.5\t1.25\n0.75\t-3\n"))
    assert tab.meta["dialect"] == "tab-separated, decimal point"
    assert tab.array("gyro_z").tolist() == [1.25, -3.0]
    semi = read_untouched(write(tmp_path, "b.csv", "t;gyro_z\n0.0;1.5\n0.01;2.5\n"))
    assert semi.meta["dialect"] == "semicolon-separated, decimal point"
    assert semi.array("gyro_z").tolist() == [1.5, 2.5]


def test_english_comma_point(tmp_path):
    log = read_untouched(write(tmp_path, "en.csv", "time,gyro_z\n0,1.5\n0.01,-2e-3\n"))
    assert log.meta["dialect"] == "comma-separated, decimal point"
    assert log.array("gyro_z").tolist() == [1.5, -0.002]


def test_comments_bom_crlf_quotes_trailing_delimiter(tmp_path):
    text = (
        '\ufeff# exported by I8QuatPlay\r\n// firmware 1.2\r\n\r\n"Zeit";"gyro_z";\r\n"0";"1,5";\r\n"0,01";"2";\r\n\r\n'
    )
    log = read_untouched(write(tmp_path, "x.csv", text))
    assert log.meta["first_line"] == 5
    assert log.t.tolist() == [0.0, 0.01]
    assert log.array("gyro_z").tolist() == [1.5, 2.0]


def test_windows_1252_header(tmp_path):
    p = write(
        tmp_path, "cp.csv", "Zeit;Drehrate_z [°/s];Magnetfeld_x [µT]\n0;1,5;20,2\n0,01;2;-48,6\n", encoding="cp1252"
    )
    log = read_untouched(p)
    assert log.array("gyro_z").tolist() == [1.5, 2.0]
    assert log.array("mag_x").tolist() == [20.2 * 0.01, -48.6 * 0.01]
    np.testing.assert_allclose(log.array("mag_x"), [0.202, -0.486], rtol=1e-15)


# -- $ … # framing ---------------------------------------------------------------------------
def test_framed_debug_lines_with_header():
    p = DATA / "framed_en.csv"
    log = read_untouched(p)
    assert log.columns == ["t", "gyro_z", "mag_x", "mag_y", "mag_z", "mag_angle", "filter_mode", "trust"]
    assert len(log) == 300
    # first data line: "$, 0, 0.74041, 20.2, -0, 44.2, 0, 0, 0, #"
    assert log.data.iloc[0].tolist() == [0.0, 0.74041 * RAD, 20.2 * 0.01, -0.0, 44.2 * 0.01, 0.0, 0.0, 0.0]
    assert log.array("gyro_z")[0] == pytest.approx(42.42236, abs=1e-5)
    assert np.signbit(log.array("mag_y")[0])
    assert log.t[-1] == 2990 * 1e-3
    assert log.array("filter_mode")[100] == 2.0
    assert [c["how"] for c in log.meta["columns"]][::9] == ["framing", "framing"]


def test_framed_debug_lines_without_header_need_a_mapping(tmp_path):
    p = write(tmp_path, "dbg.csv", "$, 1.234, 5.678, 0.1, #\n$, 1.5, 5.7, 0.2, #\n")
    with pytest.raises(YawtuneError, match=r"no header row; name the columns by position .*--mapping"):
        read_untouched(p)
    # the positions count every field: '$' is #1
    plan = plan_read(p)
    assert [(c.index, c.source, c.how) for c in plan.columns] == [
        (0, "$", "framing"),
        (1, "#2", "extra"),
        (2, "#3", "extra"),
        (3, "#4", "extra"),
        (4, "#", "framing"),
    ]
    m = write(
        tmp_path,
        "dbg.toml",
        '[options]\nrate = 50\n[columns]\n"#2" = "gyro_z"\n'
        '"#3" = { name = "mag_x", scale = 0.0025 }\n"#4" = "ignore"\n',
    )
    log = read_untouched(p, mapping=m)
    assert log.columns == ["t", "gyro_z", "mag_x"]
    assert log.t.tolist() == [0.0, 0.02]
    assert log.array("gyro_z").tolist() == [1.234, 1.5]
    assert log.array("mag_x").tolist() == [5.678 * 0.0025, 5.7 * 0.0025]


def test_headerless_data_file_with_its_mapping():
    log = read_untouched(DATA / "headerless.csv", mapping=DATA / "headerless.toml")
    assert log.columns == ["t", "gyro_z", "mag_x", "mag_y", "mag_z"]
    # first line: "$, 0, 0.74041, 81, 0, 157, 17, #"
    assert log.data.iloc[0].tolist() == [0.0, 0.74041 * RAD, 81 * 0.0025, 0.0, 157 * 0.0028169014084507044]
    assert log.array("mag_z")[0] == pytest.approx(0.44225, abs=1e-5)
    assert log.t[1] == 10 * 1e-3


# -- aliases ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "header, canonical",
    [
        ("Zeit", "t"),
        ("ZEIT", "t"),
        ("time", "t"),
        ("Timestamp", "t"),
        ("Zeitstempel", "t"),
        ("t", "t"),
        ("Drehrate_z", "gyro_z"),
        ("Drehrate Z", "gyro_z"),
        ("gyroZ", "gyro_z"),
        ("Gyroscope Z", "gyro_z"),
        ("GYRO_X", "gyro_x"),
        ("gyr_y", "gyro_y"),
        ("Magnetfeld_x", "mag_x"),
        ("Magnetometer Y", "mag_y"),
        ("mz", "mag_z"),
        ("Beschleunigung_z", "acc_z"),
        ("accel_x", "acc_x"),
        ("Rollwinkel", "roll"),
        ("Nickwinkel", "pitch"),
        ("Nick", "pitch"),
        ("winkel_z_mag", "mag_angle"),
        ("Magnetfeldwinkel", "mag_angle"),
        ("yaw_filter_modi", "filter_mode"),
        ("Modi", "filter_mode"),
        ("yaw_filter_mag_trust_value", "trust"),
        ("Vertrauen", "trust"),
        ("yaw_unfiltered", "yaw_unfiltered"),
        ("Gier_ungefiltert", "yaw_unfiltered"),
        ("YAW_FILTERED", "yaw_filtered"),
        ("Gierwinkel gefiltert", "yaw_filtered"),
        ("truth_yaw", "truth_yaw"),
        ("gt_disturbed", "truth_disturbed"),
    ],
)
def test_aliases(tmp_path, header, canonical):
    text = f"{header}\n0\n1\n" if canonical == "t" else f"Zeit;{header}\n0;7,5\n1;-2\n"
    if canonical == "t":
        text = f"{header};gyro_z\n0;7,5\n1;-2\n"
    log = read_untouched(write(tmp_path, "a.csv", text))
    assert canonical in log.columns
    assert log.t.tolist() == [0.0, 1.0]
    other = "gyro_z" if canonical == "t" else canonical
    assert log.array(other).tolist() == [7.5, -2.0]


def test_firmware_state_fields_kept_as_extra_columns(tmp_path):
    text = (
        "Zeit;winkel_z_mag;winkel_z_mag_offset;mag_vector_length;yaw_filter_modi;"
        "yaw_filter_mag_trust_value;MAG_THRESHOLD_VALUE;filter_ready\n"
        "0;12,5;-3,25;0,486;2;0,4;0,1;1\n0,01;13;-3;0,49;1;0;0,1;0\n"
    )
    log = read_untouched(write(tmp_path, "fw.csv", text))
    assert log.array("mag_angle").tolist() == [12.5, 13.0]
    assert log.array("filter_mode").tolist() == [2.0, 1.0]
    assert log.array("trust").tolist() == [0.4, 0.0]
    assert log.data["winkel_z_mag_offset"].tolist() == [-3.25, -3.0]
    assert log.data["mag_threshold_value"].tolist() == [0.1, 0.1]
    hows = {c["source"]: c["how"] for c in log.meta["columns"]}
    assert hows["winkel_z_mag"] == "assumed unit" and hows["filter_ready"] == "extra"


def test_two_headers_for_one_column_is_an_error(tmp_path):
    p = write(tmp_path, "d.csv", "t,Zeit,gyro_z\n0,0,1\n1,1,1\n")
    with pytest.raises(YawtuneError, match=r"columns 't' and 'Zeit' both read as 't'.*ignore"):
        read_untouched(p)


def test_extra_columns_with_the_same_name_stay_apart(tmp_path):
    log = read_untouched(write(tmp_path, "x.csv", "t,Temp,temp,note\n0,1,2,a.b\n1,3,4,c\n"))
    assert log.data["temp"].tolist() == [1.0, 3.0]
    assert log.data["temp_2"].tolist() == [2.0, 4.0]
    assert log.data["note"].tolist() == ["a.b", "c"]


# -- units in headers --------------------------------------------------------------------------
def test_units_in_headers_are_converted(tmp_path):
    text = (
        "Zeit [ms];gyro_z [rad/s];gyro_x [mdps];gyro_y [°/s];mag_x (uT);mag_y [mG];mag_z [nT];"
        "acc_x [m/s^2];acc_z [mg];acc_y (g);roll [rad];pitch [deg]\n"
        "0;1;1000;2,5;48,6;202;44200;9,80665;-1000;0,5;3,141592653589793;10\n"
        "10;-0,5;-500;0;-20,2;-202;0;-19,6133;500;0;0;-10\n"
    )
    log = read_untouched(write(tmp_path, "u.csv", text))
    d = log.data
    # exactly the file's number times the factor …
    assert d["t"].tolist() == [0.0, 10 * 1e-3]
    assert d["gyro_z"].tolist() == [1 * RAD, -0.5 * RAD]
    assert d["gyro_x"].tolist() == [1000 * 1e-3, -500 * 1e-3]
    assert d["gyro_y"].tolist() == [2.5, 0.0]
    assert d["mag_x"].tolist() == [48.6 * 0.01, -20.2 * 0.01]
    assert d["mag_y"].tolist() == [202 * 1e-3, -202 * 1e-3]
    assert d["mag_z"].tolist() == [44200 * 1e-5, 0.0]
    assert d["acc_x"].tolist() == [9.80665 * (1 / 9.80665), -19.6133 * (1 / 9.80665)]
    assert d["acc_y"].tolist() == [0.5, 0.0]
    assert d["acc_z"].tolist() == [-1000 * 1e-3, 500 * 1e-3]
    assert d["roll"].tolist() == [math.pi * RAD, 0.0]
    assert d["pitch"].tolist() == [10.0, -10.0]
    # … which are the physical values in the canonical units of design §1
    np.testing.assert_allclose(d["gyro_z"], [57.29577951308232, -28.64788975654116], rtol=1e-15)
    np.testing.assert_allclose(d["gyro_x"], [1.0, -0.5], rtol=1e-15)
    np.testing.assert_allclose(d["mag_x"], [0.486, -0.202], rtol=1e-15)
    np.testing.assert_allclose(d["mag_y"], [0.202, -0.202], rtol=1e-15)
    np.testing.assert_allclose(d["mag_z"], [0.442, 0.0], rtol=1e-15)
    np.testing.assert_allclose(d["acc_x"], [1.0, -2.0], rtol=1e-15)
    np.testing.assert_allclose(d["acc_z"], [-1.0, 0.5], rtol=1e-15)
    np.testing.assert_allclose(d["roll"], [180.0, 0.0], rtol=1e-15)
    plan = {c["source"]: c for c in log.meta["columns"]}
    assert plan["gyro_z [rad/s]"]["scale"] == RAD and plan["gyro_z [rad/s]"]["how"] == "header unit"
    assert plan["mag_x (uT)"]["unit"] == "uT" and plan["mag_x (uT)"]["scale"] == 0.01


@pytest.mark.parametrize(
    "header, match",
    [
        (
            "gyro_z [furlong/s]",
            r"column 'gyro_z \[furlong/s\]': unknown unit 'furlong/s' for a rate column; known: .*rad/s",
        ),
        ("mag_x [deg/s]", r"unknown unit 'deg/s' for a field column; known: .*ut"),
        ("Zeit [h]", r"unknown unit 'h' for a time column"),
    ],
)
def test_unknown_unit_is_an_error_naming_the_column(tmp_path, header, match):
    p = write(tmp_path, "u.csv", f"{header},t2\n0,1\n")
    with pytest.raises(YawtuneError, match=match) as exc:
        read_untouched(p)
    assert str(exc.value).startswith(f"{p}: ")


# -- the mapping file ----------------------------------------------------------------------------
MAPPING = """
[options]
delimiter = ";"
decimal = ","

[columns]
"Stamp" = { name = "t", unit = "ms" }             # rename + unit
"W" = { name = "gyro_z", unit = "rad/s" }
"#3" = { name = "mag_x", scale = 0.0025 }          # by position, raw counts
"MY" = { name = "mag_y", scale = 0.0025 }
"MZ [counts]" = { name = "mag_z", scale = 0.002 }  # the whole header text, unit included
"Gier" = "yaw_filtered"                            # rename only
"Heading [rad]" = "mag_angle"                      # rename; the header's unit is honoured
"Temp" = "ignore"
"""


def test_mapping_rename_unit_scale_position_ignore(tmp_path):
    p = write(
        tmp_path,
        "m.csv",
        "Stamp;W;MX;MY;MZ [counts];Gier;Heading [rad];Temp;Batt\n"
        "0;0,5;80;-4;158;1,5;0,1;21,5;11,1\n"
        "10;-1;81;0;157;2;-3,141592653589793;21,6;11,0\n",
    )
    m = write(tmp_path, "m.toml", MAPPING)
    log = read_untouched(p, mapping=m)
    assert log.columns == ["t", "gyro_z", "mag_x", "mag_y", "mag_z", "yaw_filtered", "mag_angle", "batt"]
    d = log.data
    assert d["t"].tolist() == [0.0, 10 * 1e-3]
    assert d["gyro_z"].tolist() == [0.5 * RAD, -1 * RAD]
    assert d["mag_x"].tolist() == [80 * 0.0025, 81 * 0.0025]
    assert d["mag_y"].tolist() == [-4 * 0.0025, 0.0]
    assert d["mag_z"].tolist() == [158 * 0.002, 157 * 0.002]
    np.testing.assert_allclose(d["mag_z"], [0.316, 0.314], rtol=1e-15)
    assert d["yaw_filtered"].tolist() == [1.5, 2.0]
    assert d["mag_angle"].tolist() == [0.1 * RAD, -math.pi * RAD]
    assert d["batt"].tolist() == [11.1, 11.0]
    hows = {c["source"]: c["how"] for c in log.meta["columns"]}
    assert hows == {
        "Stamp": "mapping",
        "W": "mapping",
        "MX": "mapping (scale)",
        "MY": "mapping (scale)",
        "MZ [counts]": "mapping (scale)",
        "Gier": "mapping",
        "Heading [rad]": "mapping",
        "Temp": "ignored",
        "Batt": "extra",
    }


def test_mapping_options_header_false_and_rate(tmp_path):
    p = write(tmp_path, "n.csv", "1;2,5\n3;4,5\n5;6,5\n")
    m = write(
        tmp_path,
        "n.toml",
        '[options]\nheader = false\nrate = 20\n[columns]\n"#1" = "gyro_z"\n"#2" = { name = "mag_x", unit = "mG" }\n',
    )
    log = read_untouched(p, mapping=m)
    assert log.t.tolist() == [0.0, 0.05, 0.1]
    assert log.array("gyro_z").tolist() == [1.0, 3.0, 5.0]
    assert log.array("mag_x").tolist() == [2.5 * 1e-3, 4.5 * 1e-3, 6.5 * 1e-3]


def test_mapping_entries_that_match_nothing_are_reported(tmp_path):
    p = write(tmp_path, "m.csv", "Zeit [s];GyroZ;Temp\n0;1;20\n0,01;2;20\n")
    m = write(
        tmp_path, "m.toml", '[columns]\n"GyroZZ" = "gyro_z"\n"Zeit [s]" = "t"\n"GyroZ" = "gyro_z"\n'
    )
    log = read_untouched(p, mapping=m)
    assert log.array("gyro_z").tolist() == [1.0, 2.0]
    assert log.meta["warnings"] == [
        "the mapping's column 'gyrozz' matches no column of the file",
    ]
    notes = describe(p, mapping=m)["notes"]
    assert "the mapping's column 'gyrozz' matches no column of the file" in notes


@pytest.mark.parametrize(
    "text, match",
    [
        ('[columns\n"a" = \n', r"does not parse as TOML \(.*line 1"),
        ("[options]\nsep = ';'\n", r"unknown option 'sep' in \[options\]"),
        ("[options]\ndelimiter = '|'\n", r"delimiter must be ',', ';' or '\\t'"),
        ("[options]\ndecimal = ':'\n", r"decimal must be '.' or ','"),
        ("[options]\nheader = 'yes'\n", r"header must be true or false"),
        ("[options]\nrate = 0\n", r"rate must be a positive number of Hz"),
        ("[options]\nrate = 'fast'\n", r"rate must be a positive number of Hz"),
        ("options = 3\n", r"\[options\] must be a table"),
        ("columns = 3\n", r"\[columns\] must be a table"),
        ('[columns]\n"Gz" = "gyroz"\n', r"column 'Gz': 'gyroz' is not a yawtune column; use one of t, gyro_x"),
        ('[columns]\n"Gz" = 3\n', r"column 'Gz': give a name"),
        ('[columns]\n"Gz" = { name = "gyro_z", factor = 2 }\n', r"unknown key 'factor' \(name, unit, scale\)"),
        ('[columns]\n"Gz" = { name = "gyro_z", scale = "x" }\n', r"scale must be a number"),
    ],
)
def test_mapping_errors(tmp_path, text, match):
    m = write(tmp_path, "bad.toml", text)
    before = snapshot(tmp_path)
    with pytest.raises(YawtuneError, match=match) as exc:
        load_mapping(m)
    assert str(exc.value).startswith(f"{m}: ")
    assert snapshot(tmp_path) == before


def test_mapping_file_missing_binary_or_a_directory(tmp_path):
    with pytest.raises(YawtuneError, match="no such mapping file"):
        load_mapping(tmp_path / "none.toml")
    with pytest.raises(YawtuneError, match="is a directory, not a mapping file"):
        load_mapping(tmp_path)
    with pytest.raises(YawtuneError, match="does not parse as TOML"):
        load_mapping(write(tmp_path, "b.toml", b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe"))


# -- --rate ----------------------------------------------------------------------------------------
def test_rate_for_a_file_without_time(tmp_path):
    p = write(tmp_path, "r.csv", "gyro_z,mag_x,mag_y,mag_z\n" + "1,0.2,0,0.4\n" * 5)
    log = read_untouched(p, rate=50)
    assert log.columns[0] == "t"
    assert bits(log.t).tolist() == bits(np.arange(5) / 50.0).tolist()
    assert log.t[-1] == 0.08
    assert log.rate == pytest.approx(50.0, rel=1e-12)
    with pytest.raises(YawtuneError, match=r"no time column; give the sample rate with rate HZ"):
        read_untouched(p)
    for bad in (0, -100, float("nan"), float("inf")):
        with pytest.raises(YawtuneError, match=r"the sample rate must be a positive number of Hz"):
            read_untouched(p, rate=bad)


def test_rate_for_a_file_with_time_is_an_error(tmp_path):
    p = write(tmp_path, "t.csv", "t,gyro_z\n0,1\n0.01,1\n")
    with pytest.raises(YawtuneError, match=r"has a time column; rate is only for files without one"):
        read_untouched(p, rate=100)


# -- gaps -------------------------------------------------------------------------------------------
def _gap_file(tmp_path, gaps: dict[int, str], n: int = 30, name: str = "g.csv") -> Path:
    rows = ["t;gyro_z;mag_x"]
    for i in range(n):
        rows.append(f"{i / 100:.2f}".replace(".", ",") + f";{gaps.get(i, str(i))};0,2")  # gyro_z = index
    return write(tmp_path, name, "\n".join(rows) + "\n")


def test_nan_and_empty_cells_are_reported_with_lines(tmp_path):
    p = _gap_file(tmp_path, {4: "", 5: "NaN", 6: "nan", 20: ""})
    with pytest.raises(
        YawtuneError,
        match=r"column 'gyro_z' has 4 empty or NaN cell\(s\), at line 6, line 7, "
        r"line 8, …; use --fix-gaps",
    ) as exc:
        read_untouched(p)
    assert str(exc.value).startswith(f"{p}: ")


def test_fix_gaps_interpolates_short_gaps_exactly(tmp_path):
    p = _gap_file(tmp_path, {4: "", 5: "NaN", 6: "", 20: ""})
    log = read_untouched(p, fix_gaps=True)
    g = log.array("gyro_z")
    assert g.tolist() == [float(i) for i in range(30)]  # the gyro_z column was the sample index
    assert log.meta["warnings"] == ["--fix-gaps: interpolated 4 cell(s) in 2 gap(s) of column 'gyro_z'"]
    # ten samples is the longest gap that is filled
    ten = read_untouched(_gap_file(tmp_path, {i: "" for i in range(5, 15)}, name="ten.csv"), fix_gaps=True)
    assert ten.array("gyro_z").tolist() == [float(i) for i in range(30)]


@pytest.mark.parametrize(
    "gaps, match",
    [
        ({i: "" for i in range(5, 16)}, r"column 'gyro_z' has a gap of 11 empty cell\(s\) from line 7"),
        ({0: "", 1: ""}, r"gap of 2 empty cell\(s\) from line 2"),
        ({29: ""}, r"gap of 1 empty cell\(s\) from line 31"),
    ],
)
def test_fix_gaps_refuses_long_and_edge_gaps(tmp_path, gaps, match):
    p = _gap_file(tmp_path, gaps)
    with pytest.raises(YawtuneError, match=match + r" that --fix-gaps cannot fill"):
        read_untouched(p, fix_gaps=True)


def test_infinite_cells_are_named_as_such(tmp_path):
    p = write(tmp_path, "i.csv", "t,gyro_z\n0,1\n0.01,inf\n0.02,1\n")
    with pytest.raises(YawtuneError, match=r"column 'gyro_z' has 1 infinite cell\(s\), at line 3$"):
        read_untouched(p)


def test_messages_name_the_column_as_the_file_spells_it(tmp_path):
    p = write(tmp_path, "s.csv", "Zeit [s];Drehrate_z [°/s]\n0;1\n0,01;\n0,02;1\n")
    with pytest.raises(YawtuneError, match=r"column 'Drehrate_z \[°/s\]' has 1 empty or NaN cell\(s\), at line 3"):
        read_untouched(p)


# -- time ----------------------------------------------------------------------------------------------
def test_time_backwards_repeats_and_jumps(tmp_path):
    # more than one median step back: refused (a stamp within a step back or repeated is rounding,
    # spread evenly: tests/io/test_timestamps.py)
    back = write(tmp_path, "b.csv", "t,gyro_z\n0,1\n0.01,1\n0.02,1\n0.005,1\n0.03,1\n")
    with pytest.raises(YawtuneError, match=r"time goes backwards at line 5 \(t = 0\.005 s after 0\.02 s\)"):
        read_untouched(back)
    rep = write(tmp_path, "r.csv", "t,gyro_z\n0,1\n0.01,1\n0.01,1\n")
    with pytest.raises(YawtuneError, match=r"time repeats at line 4 \(t = 0\.01 s after 0\.01 s\)"):
        read_untouched(rep, strict_time=True)
    jump = read_untouched(write(tmp_path, "j.csv", "t,gyro_z\n0,1\n0.01,1\n0.02,1\n0.05,1\n0.06,1\n"))
    assert jump.meta["warnings"] == [
        "time jumps by more than 1.5× the median step (0.01 s) at 1 place(s), first at line 5: samples may be missing"
    ]


# -- bad input: every one a one-line YawtuneError naming the file, the file untouched --------------
PNG = (
    b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\x00\x00\x00\x01\x00\x00\x00\x01\x08\x06\x00\x00\x00\x1f\x15\xc4"
    b"\x89\x00\x00\x00\rIDATx\x9cc\xf8\x0f\x00\x00\x01\x01\x00\x05\x18\xd8N\x00\x00\x00\x00IEND\xaeB`\x82"
)
BAD_INPUTS = [
    ("empty", b"", {}, r"the file is empty"),
    ("blank lines", b"\n \n\t\n", {}, r"the file is empty"),
    ("binary", bytes(range(256)) * 4, {}, r"not a CSV text file \(it contains binary data\)"),
    ("png", PNG, {}, r"not a CSV text file"),
    ("not text", b"t,gyro_z\n0,\x81\x8d\x8f\x90\n" * 3, {}, r"not a CSV text file \(not UTF-8 or Windows-1252"),
    (
        "one field per line",
        b"hello\nworld\nfoo\n",
        {},
        r"not a CSV file \(no ',', ';' or tab separates the fields of line 1\)",
    ),
    ("numbers one per line", b"1\n2\n3\n", {}, r"not a CSV file"),
    ("only comments", b"# I8QuatPlay\n// nothing\n", {}, r"no data rows \(only comments or blank lines\)"),
    ("header only", b"t;gyro_z;mag_x\n", {}, r"the file has a header but no data rows"),
    (
        "nothing recognised",
        b"foo,bar\n1,2\n",
        {},
        r"no column is recognised \(found: foo, bar\); map them with mapping",  # the CLI says --mapping
    ),
    (
        "text in a number column",
        b"# c\nt;gyro_z;mag_x\n0;1;0,2\n0,01;abc;0,2\n0,02;x;0,2\n",
        {},
        r"line 4, column 'gyro_z': 'abc' is not a number \(2 such cell\(s\) in this column\)",
    ),
    ("thousands separator", b"t;gyro_z\n0;1.000,5\n1;2\n", {}, r"line 2, column 'gyro_z': '1.000,5' is not a number"),
    (
        "a row too long",
        b"t,gyro_z,mag_x\n0,1,2\n0.01,1,2,3,4\n",
        {},
        r"line 3 has 5 fields, more than the 3 of the header; check the delimiter; a decimal comma in a ','-sep",
    ),
    (
        "one field too many",
        b"t,gyro_z,mag_x\n0,1,2\n0.01,1,2,3\n",
        {},
        r"line 3 has 4 fields, more than the 3 of the header",
    ),
    ("decimal comma in a comma file", b"t,gyro_z\n0,1,5\n0,01,2,5\n", {}, r"more than the 2 of the header"),
    ("unknown unit", b"t [s],gyro_z [furlong/s]\n0,1\n", {}, r"unknown unit 'furlong/s'"),
    ("no time", b"gyro_z\t\tmag_x\n1\t\t2\n", {}, r"no time column; give the sample rate with rate HZ"),
    (
        "nan",
        b"t,gyro_z\n0,1\n0.01,nan\n0.02,\n",
        {},
        r"column 'gyro_z' has 2 empty or NaN cell\(s\), at line 3, line 4",
    ),
    ("backwards", b"t,gyro_z\n0,1\n0.02,1\n0.04,1\n0.01,1\n", {}, r"time goes backwards at line 5"),
    ("repeats", b"t,gyro_z\n0,1\n0,1\n", {}, r"time repeats at line 3"),
    (
        "long gap",
        b"t,gyro_z\n0,1\n" + b"".join(b"%d,\n" % i for i in range(1, 13)) + b"13,1\n",
        {"fix_gaps": True},
        r"gap of 12 empty cell\(s\) from line 3 that --fix-gaps cannot fill",
    ),
    ("headerless", b"1,2,3\n4,5,6\n", {}, r"no header row; name the columns by position"),
]


@pytest.mark.parametrize("content, kw, match", [b[1:] for b in BAD_INPUTS], ids=[b[0] for b in BAD_INPUTS])
def test_bad_input_is_one_line_naming_the_file(tmp_path, content, kw, match):
    p = write(tmp_path, "bad.csv", content)
    (tmp_path / "bad.json").write_text('{"format": "yawtune-sidecar", "seed": 1}')  # a sidecar stays too
    with pytest.raises(YawtuneError, match=match) as exc:
        read_untouched(p, **kw)
    msg = str(exc.value)
    assert msg.startswith(f"{p}: ") and "\n" not in msg


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(YawtuneError, match=r"none\.csv: no such log file$"):
        read_i8quatplay(tmp_path / "none.csv")
    with pytest.raises(YawtuneError, match=r"is a directory, not a log file"):
        read_i8quatplay(tmp_path)
    assert snapshot(tmp_path) == {}


def test_broken_sidecar_is_an_error_and_left_alone(tmp_path):
    p = write(tmp_path, "s.csv", "t,gyro_z\n0,1\n0.01,1\n")
    write(tmp_path, "s.yawtune.json", "{not json")
    with pytest.raises(YawtuneError, match=r"s\.yawtune\.json: the sidecar is not valid JSON .*fix or remove it"):
        read_untouched(p)


def test_an_old_name_file_that_is_no_sidecar_is_not_read(tmp_path):
    # `yawtune replay s.csv --json > s.json` empties s.json before yawtune runs
    p = write(tmp_path, "s.csv", "t,gyro_z\n0,1\n0.01,1\n")
    write(tmp_path, "s.json", "")
    assert "seed" not in read_untouched(p).meta
    write(tmp_path, "s.json", '{"format": "yawtune-sidecar", "seed": 3}')  # an old-name sidecar is still read
    assert read_untouched(p).meta["seed"] == 3
    write(tmp_path, "s.yawtune.json", '{"format": "yawtune-sidecar", "seed": 4}')  # the new name wins
    assert read_untouched(p).meta["seed"] == 4


# -- writer: layout --------------------------------------------------------------------------------------
def _small_log(**meta) -> Log:
    return log_from_arrays(
        source="mem",
        meta=meta,
        t=[0.0, 0.01],
        gyro_z=[1.5, -0.25],
        mag_x=[0.2, 0.1],
        mag_angle=[10.0, 11.0],
        filter_mode=[0, 2],
        trust=[0.0, 0.2],
        yaw_filtered=[1.0, 2.0],
    )


def test_writer_dialects_layout(tmp_path):
    de = write_i8quatplay(_small_log(), tmp_path / "de.csv")
    en = write_i8quatplay(_small_log(), tmp_path / "en.csv", dialect="en")
    assert de.read_text(encoding="utf-8") == (
        "Zeit [s];gyro_z [dps];mag_x [G];winkel_z_mag [deg];yaw_filter_modi [-];yaw_filter_mag_trust_value [-];"
        "yaw_filtered [deg]\n"
        "0;1,5;0,2;10;0;0;1\n"
        "0,01;-0,25;0,1;11;2;0,2;2\n"
    )
    assert en.read_text(encoding="utf-8") == (
        "Zeit [s],gyro_z [dps],mag_x [G],winkel_z_mag [deg],yaw_filter_modi [-],yaw_filter_mag_trust_value [-],"
        "yaw_filtered [deg]\n"
        "0,1.5,0.2,10,0,0,1\n"
        "0.01,-0.25,0.1,11,2,0.2,2\n"
    )
    assert read_untouched(de).meta["dialect"] == "semicolon-separated, decimal comma"
    assert read_untouched(en).meta["dialect"] == "comma-separated, decimal point"
    assert not (tmp_path / "de.yawtune.json").exists()  # no metadata, no sidecar
    with pytest.raises(YawtuneError, match=r"^dialect = 'fr': choose de .* or en"):
        write_i8quatplay(_small_log(), tmp_path / "fr.csv", dialect="fr")


# -- writer → reader round trip, bit for bit ----------------------------------------------------------------
AWKWARD = [
    0.1 + 0.2,
    1e-300,
    -0.0,
    0.0,
    5e-324,
    2.2250738585072014e-308,
    1.7976931348623157e308,
    -1e300,
    123456789012345.67,
    1 / 3,
    2.0**53 + 2,
    1e22,
    1e21,
    1e16,
    1e-5,
    1e-7,
    -123.456,
    math.pi,
    math.e,
    0.30000000000000004,
    9.80665,
    4.35e-10,
    1e15 + 0.5,
    -(2.0**-1074),
]


def _awkward_log(n: int, seed: int) -> Log:
    rng = np.random.default_rng(seed)
    cols: dict[str, np.ndarray] = {}
    t = (0.1 + 0.2) + np.cumsum(rng.uniform(1e-4, 0.02, n))
    cols["t"] = t
    for i, c in enumerate(c for c in COLUMNS if c != "t"):
        # random bit patterns (every finite double is fair game), with the awkward values spliced in
        raw = rng.integers(0, 2**64 - 1, size=n, dtype=np.uint64, endpoint=True).view(np.float64)
        raw[~np.isfinite(raw)] = 1.0
        k = (i * 7) % n
        take = AWKWARD[: max(0, min(len(AWKWARD), n - k))]
        raw[k : k + len(take)] = take
        cols[c] = raw
    df = pd.DataFrame(cols)
    df["temp_board"] = rng.normal(25.0, 3.0, n)
    df["note"] = pd.array([f"v{i}.{i % 7}" for i in range(n)], dtype="string")
    meta = {
        "calibration": {"gyro_bias": [0.1 + 0.2, -1e-300, 0.5], "hard_iron": [0.01, -0.02, 0.03]},
        "firmware_params": {"th_gyro": 0.5, "th_norm": 0.1, "th_diff": 0.2, "mean_size": 100},
        "scenario": "static_magnet",
        "seed": 42,
    }
    return Log(df, source="awkward", meta=meta)


@pytest.mark.parametrize("dialect", ["de", "en"])
def test_round_trip_is_bit_exact_with_sidecar(tmp_path, dialect):
    log = _awkward_log(3000, seed=7 if dialect == "de" else 8)
    path = write_i8quatplay(log, tmp_path / f"rt_{dialect}.csv", dialect=dialect)
    side = json.loads((tmp_path / f"rt_{dialect}.yawtune.json").read_text(encoding="utf-8"))
    assert side["format"] == "yawtune-sidecar" and side["seed"] == 42
    back = read_untouched(path, check_bounds=False)  # every finite double, beyond any sensor's range
    assert back.columns == log.columns
    assert len(back) == len(log)
    for c in log.columns:
        if c == "note":
            assert back.data[c].tolist() == log.data[c].tolist()
            continue
        a, b = log.data[c].to_numpy(), back.data[c].to_numpy()
        assert np.array_equal(a, b), c
        assert np.array_equal(bits(a), bits(b)), f"{c}: not bit-exact (sign of zero or last digit)"
    assert np.signbit(back.data["gyro_x"].to_numpy()[np.flatnonzero(bits(log.data["gyro_x"]) == bits([-0.0])[0])]).all()
    for key in ("calibration", "firmware_params", "scenario", "seed"):
        assert back.meta[key] == log.meta[key]
    assert back.meta["calibration"]["gyro_bias"][0] == 0.30000000000000004
    # and the calibration is what a replay of the file would use
    np.testing.assert_array_equal(back.calibration().gyro_bias, [0.1 + 0.2, -1e-300, 0.5])
    # writing what was read gives the same bytes again
    again = write_i8quatplay(back, tmp_path / f"again_{dialect}.csv", dialect=dialect)
    assert again.read_bytes() == path.read_bytes()


def test_awkward_values_survive_each_dialect(tmp_path):
    t = np.arange(len(AWKWARD)) * 0.01
    log = log_from_arrays(t=t, gyro_z=AWKWARD, mag_x=[-v for v in AWKWARD])
    for dialect in ("de", "en"):
        back = read_untouched(write_i8quatplay(log, tmp_path / f"a_{dialect}.csv", dialect=dialect),
                              check_bounds=False)
        assert bits(back.array("gyro_z")).tolist() == bits(AWKWARD).tolist()
        assert bits(back.array("mag_x")).tolist() == bits([-v for v in AWKWARD]).tolist()
        assert back.array("gyro_z")[0] == 0.30000000000000004 and back.array("gyro_z")[1] == 1e-300
        assert np.signbit(back.array("gyro_z")[2]) and not np.signbit(back.array("gyro_z")[3])


def test_round_trip_of_int_bool_float32_and_text_columns(tmp_path):
    df = pd.DataFrame(
        {
            "t": [0.0, 0.01, 0.02],
            "filter_mode": np.array([0, 1, 2]),
            "truth_disturbed": np.array([True, False, True]),
            "temp": np.array([0.1, 0.2, 1e-5], dtype=np.float32),
            "note": pd.array(["a.b", "c", "d,e"], dtype="string"),
        }
    )
    log = Log(df, source="mixed")
    for dialect in ("de", "en"):
        if dialect == "en":
            log = Log(df.assign(note=pd.array(["a.b", "c", "d;e"], dtype="string")), source="mixed")
        back = read_untouched(write_i8quatplay(log, tmp_path / f"m_{dialect}.csv", dialect=dialect))
        assert back.array("filter_mode").tolist() == [0.0, 1.0, 2.0]
        assert back.array("truth_disturbed").tolist() == [1.0, 0.0, 1.0]
        assert bits(back.data["temp"]).tolist() == bits(df["temp"].astype(np.float64)).tolist()
        assert back.data["note"].tolist() == list(log.data["note"])  # the point in "a.b" is no decimal mark


def test_text_that_the_layout_cannot_hold_is_refused(tmp_path):
    log = Log(pd.DataFrame({"t": [0.0, 1.0], "note": pd.array(["ok", "a;b"], dtype="string")}), source="x")
    with pytest.raises(YawtuneError, match=r"column 'note' has text with ';'"):
        write_i8quatplay(log, tmp_path / "x.csv")
    assert not (tmp_path / "x.csv").exists()


def test_overwriting_removes_the_stale_sidecar(tmp_path):
    p = tmp_path / "log.csv"
    write_i8quatplay(_small_log(calibration={"gyro_bias": [1.0, 2.0, 3.0]}), p)
    assert read_untouched(p).meta["calibration"] == {"gyro_bias": [1.0, 2.0, 3.0]}
    write_i8quatplay(_small_log(), p)
    assert not (tmp_path / "log.yawtune.json").exists()
    assert "calibration" not in read_untouched(p).meta
    assert sorted(x.name for x in tmp_path.iterdir()) == ["log.csv"]  # no temporary files left


def test_a_long_log_round_trips(tmp_path):
    """Twenty columns of a 20-minute 100 Hz log round-trip exactly (the fast path of the reader)."""
    n = 120_000
    rng = np.random.default_rng(3)
    cols = {"t": np.arange(n) / 100.0}
    for c in [c for c in COLUMNS if c != "t"][:19]:
        cols[c] = rng.normal(0.0, 50.0, n)
    log = Log(pd.DataFrame(cols), source="hour")
    back = read_untouched(write_i8quatplay(log, tmp_path / "hour.csv"))
    assert all(np.array_equal(bits(log.data[c]), bits(back.data[c])) for c in log.columns)


# -- yawtune columns ----------------------------------------------------------------------------------------
def test_describe_shows_source_canonical_unit_scale():
    info = describe(DATA / "framed_en.csv")
    assert info["format"] == ("I8QuatPlay CSV, comma-separated, decimal point, header at line 1, data from line 2")
    rows = [(c["source"], c["name"], c["unit"], c["scale"], c["how"]) for c in info["columns"]]
    assert rows == [
        ("$", "", "", 1.0, "framing"),
        ("Zeit [ms]", "t", "ms", 1e-3, "header unit"),
        ("gyro_z [rad/s]", "gyro_z", "rad/s", RAD, "header unit"),
        ("mag_x (uT)", "mag_x", "uT", 0.01, "header unit"),
        ("mag_y (uT)", "mag_y", "uT", 0.01, "header unit"),
        ("mag_z (uT)", "mag_z", "uT", 0.01, "header unit"),
        ("winkel_z_mag", "mag_angle", "deg", 1.0, "assumed unit"),
        ("yaw_filter_modi", "filter_mode", "-", 1.0, "assumed unit"),
        ("yaw_filter_mag_trust_value", "trust", "-", 1.0, "assumed unit"),
        ("#", "", "", 1.0, "framing"),
    ]
    assert info["notes"] == ["no roll/pitch or accelerometer columns: the heading is computed as if level"]


def test_describe_names_what_replay_misses_and_headerless_positions(tmp_path):
    p = write(tmp_path, "d.csv", "gyro_z;Temp\n1;2\n")
    info = describe(p)
    assert "no time column: pass --rate HZ" in info["notes"]
    assert "replay needs mag_x, mag_y, mag_z: map them with --mapping FILE.toml" in info["notes"]
    assert "kept as extra columns (not used by the filters): Temp" in info["notes"]
    h = describe(write(tmp_path, "h.csv", "$,1,2,#\n$,3,4,#\n"))
    assert h["format"].endswith("no header row, data from line 1")
    assert [c["source"] for c in h["columns"]] == ["$", "#2", "#3", "#"]
    assert any(n.startswith("no header row; name the columns by position") for n in h["notes"])
