"""Parameter tables: TOML values of the wrong type or beyond their range, nested tables, and
firmware headers that the compiler would get wrong.

Each case runs ``python -m yawtune`` as a real process (helpers in reliability_helpers.py) and
checks the exit status, that stderr is ONE line, that there is no traceback, and that every
input file's checksum is unchanged.
"""

from __future__ import annotations

import shutil
import subprocess

import pytest

from reliability_helpers import (LOGS, one_line, snapshot, yawtune)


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
