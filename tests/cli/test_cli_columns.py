"""The CLI of the new CSV dialects: ``yawtune columns`` shows the header's lines, the
flattened names and the repairs; --write-mapping, --strict-time and --rate are checked, and
every bad input is one line, exit 2."""

from __future__ import annotations

import json


def _export(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("Recorded with the rig\nTime;IMU Gyroscope;;;IMU Magnetometer;;\ns;X;Y;Z;X;Y;Z\n"
                 "0.00;0.1;0.2;1.5;0.2;0.0;0.4\n0.01;0.1;0.2;1.6;0.2;0.0;0.4\n0.01;0.1;0.2;1,7;0.2;0.0;0.4\n"
                 "0.03;0.1;0.2;1.8;0.2;0.0;0.4\n0.04;0.1;0.2;1.8;0.2;0.0;0.4\n", encoding="utf-8")
    return p


def test_columns_shows_the_header_lines_names_and_repairs(run, tmp_path):
    code, out, err = run("columns", _export(tmp_path))
    assert code == 0, err
    out = " ".join(out.split())  # lines wrapped at 80 columns
    assert "header of 2 lines (2–3), names flattened, 1 line(s) of preamble skipped, data from line 4" in out
    assert "IMU Gyroscope Z" in out and "gyro_z" in out
    assert "repaired: 1 repeated time stamp(s)" in out and "repaired: 1 cell(s) with a decimal comma" in out
    code, out, _ = run("columns", _export(tmp_path), "--json")
    info = json.loads(out)
    assert info["header_lines"] == [2, 3] and info["preamble"] == 1 and len(info["repairs"]) == 2


def test_strict_time_refuses_the_repeat(run, tmp_path):
    p = _export(tmp_path)
    code, _, err = run("replay", p, "--strict-time")
    assert code == 2 and err.count("\n") == 1 and "time repeats at line 6" in err
    code, out, err = run("columns", p, "--strict-time")
    out = " ".join(out.split())
    assert code == 0 and "the rows cannot be read as they are: " in out and "time repeats at line 6" in out


def test_write_mapping_writes_a_template_and_never_an_input(run, tmp_path):
    p = _export(tmp_path)
    before = p.read_bytes()
    code, _, err = run("columns", p, "--write-mapping", p)
    assert code == 2 and err.count("\n") == 1 and "--write-mapping" in err and p.read_bytes() == before
    code, out, err = run("columns", p, "--write-mapping", tmp_path / "m.toml")
    assert code == 0, err
    code, out, err = run("replay", p, "--mapping", tmp_path / "m.toml")
    assert code == 0, err


def test_bad_rates_and_mappings_are_one_line_exit_2(run, tmp_path):
    p = _export(tmp_path)
    for rate in ("-5", "nan", "0"):
        code, _, err = run("columns", p, "--rate", rate)
        assert code == 2 and err.count("\n") == 1 and "--rate" in err and "a positive number of Hz" in err, err
    m = tmp_path / "m.toml"
    m.write_text('[columns]\n"#12" = "mag_x"\n')
    code, _, err = run("columns", p, "--mapping", m)
    assert code == 2 and err.count("\n") == 1 and "names column #12, but the file has 7 column(s)" in err
    m.write_text('[colums]\n"#2" = "gyro_x"\n')
    code, _, err = run("replay", p, "--mapping", m)
    assert code == 2 and err.count("\n") == 1 and "unknown table [colums]" in err
