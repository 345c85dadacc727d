"""``yawtune columns FILE --write-mapping map.toml`` (yawtune/io/i8quatplay/template.py):
the template read back gives the same reading; unmapped columns are comments to fill in."""

from __future__ import annotations

from pathlib import Path

import pytest

from rig_export import write_rig_export

from yawtune import load_log
from yawtune.io.columns import write_mapping_template
from yawtune.io.i8quatplay import plan_read, read_i8quatplay

REPO = Path(__file__).resolve().parents[2]


def _reading(path, mapping=None):
    plan = plan_read(path, mapping)
    return [(c.index, c.name, c.scale, c.how in ("framing", "ignored")) for c in plan.columns], plan.first_data_line


def test_the_template_read_back_gives_the_same_reading(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("Title of the trial\nTime;Body;;;IMU Gyroscope [rad/s];;;IMU Magnetometer;;;Temp\n"
                 "ms;W;X;Y;X;Y;Z;X;Y;Z;°C\n"
                 + "".join(f"{i * 10};1;0;0;0.1;0.2;0.{i};0.2;0;0.4;21\n" for i in range(20)))
    out = write_mapping_template(p, tmp_path / "m.toml")
    text = out.read_text()
    assert '"#1"  = { name = "t", unit = "ms" }  # Time [ms]' in text
    assert '"#7"  = { name = "gyro_z", unit = "rad/s" }  # IMU Gyroscope Z [rad/s]' in text
    assert '# "#2"  = { name = "?", unit = "?" }  # not read (Body W)' in text
    assert "header_lines = 2" in text and 'delimiter = ";"' in text
    assert _reading(p, out) == _reading(p)
    a, b = read_i8quatplay(p), read_i8quatplay(p, out)
    assert a.data.equals(b.data)


def test_the_rig_export_template_with_its_units_filled_in(tmp_path):
    path = tmp_path / "rig.csv"
    log = load_log(REPO / "logs" / "static_magnet.csv")
    write_rig_export(log.slice(0, 1000), path)
    text = write_mapping_template(path, tmp_path / "m.toml").read_text()
    assert "(the unit was assumed: check it)" in text  # the SI columns' units are not in the header
    filled = text.replace('name = "gyro_x", unit = "deg/s"', 'name = "gyro_x", unit = "rad/s"')
    (tmp_path / "m.toml").write_text(filled)
    log = read_i8quatplay(path, tmp_path / "m.toml")
    assert log.array("gyro_x")[0] == read_i8quatplay(path).array("gyro_x")[0] * 180 / 3.141592653589793


def test_three_imus_are_shown_and_the_template_keeps_the_first(tmp_path):
    from yawtune.errors import YawtuneError
    from yawtune.io.columns import describe

    p = tmp_path / "rig.csv"
    groups = ["Time"] + [g for _ in range(3) for g in ("IMU Gyroscope", "", "", "IMU Magnetometer", "", "")]
    comps = ["s"] + ["X", "Y", "Z"] * 6
    rows = [";".join([f"{i / 90:.2f}"] + [f"{k + 1}.{i}" for k in range(18)]) for i in range(10)]
    p.write_text("\n".join([";".join(groups), ";".join(comps), *rows]) + "\n")
    with pytest.raises(YawtuneError, match=r"both read as 'gyro_x'.*\"#8\" = \"ignore\"; they are #2 and #8"):
        read_i8quatplay(p)
    info = describe(p)
    assert [c["how"] for c in info["columns"]][7] == "duplicate of #2 (gyro_x)"
    assert any("#8, #9" in n for n in info["notes"])
    m = write_mapping_template(p, tmp_path / "m.toml")
    log = read_i8quatplay(p, m)
    assert log.array("gyro_x")[3] == 1.3 and log.array("mag_z")[3] == 6.3  # the first IMU's columns
