"""`yawtune params`: the catalogue, presets, --out for editing, export to yaw_filter.h."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from yawtune.filters.header import parse_c_header
from yawtune.filters.params import PARAMETERS, FilterParams

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "tests" / "data"


def test_params_lists_every_field_of_filter_params(run):
    code, out, err = run("params")
    assert code == 0, err
    fields = [f.name for f in dataclasses.fields(FilterParams) if f.name != "name"]
    listed = [line.split()[0] for line in out.splitlines() if line and not line.startswith((" ", "─"))]
    assert [n for n in listed if n in fields] == fields
    row = next(line for line in out.splitlines() if line.startswith("th_norm "))
    assert row.split()[:4] == ["th_norm", "G/period", "G/s", "0.1"]  # the unit in samples, then in seconds
    assert "criterion 2" in out and "§4.2.2" in out
    assert max(len(line) for line in out.splitlines()) <= 80


def test_params_json_has_unit_default_range_meaning_section(run):
    code, out, _ = run("params", "--preset", "tab6", "--json")
    assert code == 0
    obj = json.loads(out)
    assert obj["set"] == "tab6"
    by = {r["name"]: r for r in obj["parameters"]}
    assert list(by) == list(PARAMETERS)
    assert by["th_diff"] == {"name": "th_diff", "unit": "deg/period", "unit_seconds": "deg/s", "default": 0.2,
                             "default_seconds": 2.0, "valid": "> 0 (1e9: off)", "valid_seconds": "> 0 (1e9: off)",
                             "meaning": PARAMETERS["th_diff"].meaning, "section": "§3.3, §4.2.2, Tab. 3",
                             "value": 0.85}
    assert obj["timing"] == "samples"


def test_params_preset_out_round_trips_through_replay_params(run, tmp_path):
    out = tmp_path / "p.toml"
    code, text, err = run("params", "--preset", "tab4", "--out", out)
    assert code == 0, err
    assert "tab4" in text.splitlines()[0].split()  # the preset's column
    assert FilterParams.from_toml(out) == FilterParams.preset("tab4")
    log = DATA / "small_de.csv"
    code, a, _ = run("replay", log, "-f", "thesis", "--params", out, "--json")
    assert code == 0
    code, b, _ = run("replay", log, "-f", "thesis", "--preset", "tab4", "--json")
    assert code == 0
    ra, rb = json.loads(a)["results"][0], json.loads(b)["results"][0]
    assert ra["label"] == rb["label"] == "thesis[tab4]"
    assert ra["scores"] == rb["scores"] and ra["params"] == rb["params"]


def test_params_export_writes_the_c_header_that_parses_back(run, tmp_path):
    src = tmp_path / "best.toml"
    src.write_text("[filter]\nth_gyro = 1.555\nth_norm = 0.3398\nth_diff = 0.5103\nmean_size = 78\n")
    header = tmp_path / "yaw_filter.h"
    code, out, err = run("params", "export", src, "--format", "c", "--out", header)
    assert code == 0, err
    assert f"wrote {header}" in " ".join(out.split())
    back = FilterParams().replace(**parse_c_header(header.read_text()), name="best")
    assert back == FilterParams.from_toml(src)
    code, stdout, _ = run("params", "export", src)  # no --out: the header on stdout, c by default
    assert code == 0 and stdout == header.read_text()


def test_params_bad_input_is_one_line(run, tmp_path):
    for args, match in ((["params", "--preset", "tab9"], "unknown preset 'tab9'"),
                        (["params", "export", tmp_path / "none.toml"], "none.toml"),
                        (["params", "export", DATA / "headerless.toml", "--format", "pdf"],
                         "--format 'pdf': choose one of c, toml")):
        code, out, err = run(*args)
        assert code == 2 and out == "", (args, out)
        assert err.startswith("yawtune: error: ") and err.count("\n") == 1 and match in err, err
