"""Mapping files are strict (yawtune/io/i8quatplay/mapping.py): an unknown table or key is
one line naming it, the known ones and the closest, never silently dropped."""

from __future__ import annotations

import pytest

from yawtune.errors import YawtuneError
from yawtune.io.i8quatplay import load_mapping, read_i8quatplay
from yawtune.io.i8quatplay.mapping import OPTIONS


def _toml(tmp_path, text):
    p = tmp_path / "m.toml"
    p.write_text(text, encoding="utf-8")
    return p


@pytest.mark.parametrize("text, match", [
    ('[colums]\n"GyroZ" = { name = "gyro_z", unit = "rad/s" }\n',
     r"unknown table \[colums\] in the mapping \(did you mean \[columns\]\?\); known: \[options\], \[columns\]$"),
    ("[filter]\nth_gyro = 0.3\n", r"unknown table \[filter\] in the mapping; known: \[options\], \[columns\]$"),
    ("[options]\nheder_lines = 2\n", r"unknown option 'heder_lines' in \[options\] \(did you mean 'header_lines'\?\); "
                                     r"known: delimiter, decimal, header, header_lines, rate, time, quaternion"),
    ("[options]\nheader_lines = -1\n", r"header_lines must be a whole number of lines, 0 or more, got -1"),
    ("[options]\nheader_lines = 2\nheader = false\n", r"header = false contradicts header_lines = 2"),
    ("[options]\ntime = 'lenient'\n", r"time must be 'repair' or 'strict', got 'lenient'"),
    ('[columns]\n"Gz" = "gyro_zz"\n', r"is not a yawtune column; use one of .* \(did you mean 'gyro_z'\?\)$"),
    ('[columns]\n"Gz" = { name = "gyro_z", unit = 3 }\n', r"column 'Gz': unit must be text"),
])
def test_a_mapping_typo_is_one_line(tmp_path, text, match):
    m = _toml(tmp_path, text)
    with pytest.raises(YawtuneError, match=match) as exc:
        load_mapping(m)
    assert str(exc.value).startswith(f"{m}: ") and "\n" not in str(exc.value)


def test_a_misspelt_columns_table_no_longer_drops_the_unit_conversion(tmp_path):
    # "[colums]" was accepted and the rad/s column read as deg/s, without a word
    csv = tmp_path / "x.csv"
    csv.write_text("t;GyroZ;mag_x;mag_y;mag_z\n0;0.5;0.2;0;0.4\n0.01;0.5;0.2;0;0.4\n")
    good = _toml(tmp_path, '[columns]\n"GyroZ" = { name = "gyro_z", unit = "rad/s" }\n')
    assert read_i8quatplay(csv, good).array("gyro_z")[0] == pytest.approx(28.6478897565)
    bad = _toml(tmp_path, '[colums]\n"GyroZ" = { name = "gyro_z", unit = "rad/s" }\n')
    with pytest.raises(YawtuneError, match=r"did you mean \[columns\]"):
        read_i8quatplay(csv, bad)


def test_the_options_other_parts_of_yawtune_read_are_known(tmp_path):
    # the truth's quaternion order and frame are read by the scoring of the truth; known here
    assert {"quaternion", "truth_frame"} <= set(OPTIONS)
    m = load_mapping(_toml(tmp_path, '[options]\nquaternion = "xyzw"\ntruth_frame = "north"\ntime = "strict"\n'))
    assert m.options == {"quaternion": "xyzw", "truth_frame": "north", "time": "strict"} and m.time == "strict"
