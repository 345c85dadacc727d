"""Headers of several lines (yawtune/io/i8quatplay/plan.py): a group line over a component
line, a line of units beneath the names, a preamble before the header, ``header_lines``
and ``#N`` in a mapping."""

from __future__ import annotations

import math

import pytest

from yawtune.errors import YawtuneError
from yawtune.io.i8quatplay import plan_read, read_i8quatplay
from yawtune.io.i8quatplay.plan import flatten_header

ROWS = "0.00;0.1;0.2;1.5;20;5;40\n0.01;0.1;0.2;1.6;20;5;40\n0.02;0.1;0.2;1.7;20;5;40\n"


def _write(tmp_path, text, name="x.csv"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_a_group_line_over_a_component_line_is_one_header(tmp_path):
    # yawtune took the component line for data: "line 2, column 'Time': 's' is not a number"
    p = _write(tmp_path, "Time;IMU Gyroscope;;;IMU Magnetometer [uT];;\ns;X;Y;Z;X;Y;Z\n" + ROWS)
    plan = plan_read(p)
    assert plan.header_lines == [1, 2] and plan.first_data_line == 3
    assert [c.source for c in plan.columns] == [
        "Time [s]", "IMU Gyroscope X", "IMU Gyroscope Y", "IMU Gyroscope Z",
        "IMU Magnetometer X [uT]", "IMU Magnetometer Y [uT]", "IMU Magnetometer Z [uT]"]
    assert [c.name for c in plan.columns] == ["t", "gyro_x", "gyro_y", "gyro_z", "mag_x", "mag_y", "mag_z"]
    log = read_i8quatplay(p)
    assert log.array("gyro_z").tolist() == [1.5, 1.6, 1.7]
    assert log.array("mag_x").tolist() == [0.2, 0.2, 0.2]  # 20 µT = 0.2 G


def test_a_line_of_units_beneath_the_names_is_honoured(tmp_path):
    p = _write(tmp_path, "Time;GyroX;GyroY;GyroZ;MagX;MagY;MagZ\nms;rad/s;rad/s;rad/s;µT;µT;µT\n" + ROWS)
    plan = plan_read(p)
    assert plan.header_lines == [1, 2]
    assert [c.unit for c in plan.columns] == ["ms", "rad/s", "rad/s", "rad/s", "µT", "µT", "µT"]
    log = read_i8quatplay(p)
    assert log.t.tolist() == [0.0, 1e-5, 2e-5]
    assert log.array("gyro_z")[0] == pytest.approx(1.5 * 180 / math.pi)
    assert log.array("mag_z")[0] == pytest.approx(0.4)


def test_a_preamble_of_title_lines_is_skipped(tmp_path):
    text = "Trial 3 of subject 2\nrecorded 2021-05-04\n\nt;gx;gy;gz;mx;my;mz\n" + ROWS
    plan = plan_read(_write(tmp_path, text))
    assert plan.preamble == 2 and plan.header_lines == [4] and plan.first_data_line == 5
    assert plan.columns[3].name == "gyro_z"


def test_three_header_lines_group_component_unit():
    names = flatten_header([["Time", "Truth", "", "", "Gyro", "", ""],
                            ["", "Yaw", "Pitch", "Roll", "X", "Y", "Z"],
                            ["[s]", "deg", "deg", "deg", "rad/s", "rad/s", "rad/s"]], 7)
    assert names == ["Time [s]", "Truth Yaw [deg]", "Truth Pitch [deg]", "Truth Roll [deg]", "Gyro X [rad/s]",
                     "Gyro Y [rad/s]", "Gyro Z [rad/s]"]


def test_header_lines_settles_what_sniffing_cannot(tmp_path):
    # a second header line of numbers (channel numbers) looks like data
    text = "t;gyro_z;mag_x;mag_y;mag_z\n1;2;3;4;5\n0;1.5;0.2;0.1;0.4\n0.01;1.6;0.2;0.1;0.4\n"
    p = _write(tmp_path, text)
    assert plan_read(p).first_data_line == 2
    m = _write(tmp_path, '[options]\nheader_lines = 2\n[columns]\n"#1" = "t"\n"#2" = "gyro_z"\n', "m.toml")
    plan = plan_read(p, m)
    assert plan.header_lines == [1, 2] and plan.first_data_line == 3
    assert [c.source for c in plan.columns][:2] == ["t 1", "gyro_z 2"]
    assert read_i8quatplay(p, m).array("gyro_z").tolist() == [1.5, 1.6]
    too_many = _write(tmp_path, "[options]\nheader_lines = 5\n", "m5.toml")
    with pytest.raises(YawtuneError, match=r"header_lines = 5, but no line of numbers follows the header's 5 "):
        plan_read(p, too_many)


def test_hash_n_names_the_nth_column_whatever_the_header(tmp_path):
    p = _write(tmp_path, "Time;A;B;C;D;E;F\n" + ROWS)
    m = _write(tmp_path, '[columns]\n"#1" = "t"\n"#4" = { name = "gyro_z", unit = "rad/s" }\n"#5" = "mag_x"\n'
                         '"#6" = "mag_y"\n"#7" = "mag_z"\n"#2" = "ignore"\n', "m.toml")
    log = read_i8quatplay(p, m)
    assert log.array("gyro_z")[1] == pytest.approx(1.6 * 180 / math.pi)
    assert "a" not in log.columns and "b" in log.columns  # #2 ignored, #3 kept as an extra column


def test_hash_n_beyond_the_last_column_is_one_line(tmp_path):
    p = _write(tmp_path, "t;gyro_z\n0;1\n0.01;2\n")
    m = _write(tmp_path, '[columns]\n"#9" = "mag_x"\n', "m.toml")
    with pytest.raises(YawtuneError, match=r"the mapping names column #9, but the file has 2 column\(s\) \(#1 … #2\)"):
        plan_read(p, m)


def test_a_text_cell_in_the_first_row_is_not_taken_for_a_header(tmp_path):
    p = _write(tmp_path, "t;gyro_z;mag_x\n0;1.000,5;1\n1;2;1\n")
    with pytest.raises(YawtuneError, match=r"line 2, column 'gyro_z': '1.000,5' is not a number"):
        read_i8quatplay(p)


def test_a_title_above_headerless_data_is_a_preamble(tmp_path):
    p = _write(tmp_path, "Rig export, no names\n" + ROWS)
    with pytest.raises(YawtuneError, match=r"no header row; name the columns by position"):
        read_i8quatplay(p)
    m = _write(tmp_path, '[columns]\n"#1" = "t"\n"#4" = "gyro_z"\n', "m.toml")
    plan = plan_read(p, m)
    assert plan.preamble == 1 and plan.header_lines == [] and plan.first_data_line == 2
    assert read_i8quatplay(p, m).array("gyro_z").tolist() == [1.5, 1.6, 1.7]
