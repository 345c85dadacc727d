"""docs/logs.md's complete mapping example is a valid mapping, and reads the export it
describes."""

from __future__ import annotations

import re
from pathlib import Path

from yawtune.io.i8quatplay import load_mapping, read_i8quatplay
from yawtune.log import COLUMNS

DOC = Path(__file__).resolve().parents[2] / "docs" / "logs.md"


def test_the_complete_mapping_example_reads_a_two_line_header(tmp_path):
    text = DOC.read_text(encoding="utf-8")
    example = re.search(r"```toml\n(# rig\.toml.*?)```", text, re.S).group(1)
    if "truth_qw" not in COLUMNS:  # the truth quaternion columns come with the scoring of orientation truth
        example = re.sub(r'"truth_q[wxyz]"', '"ignore"', example)
    m = tmp_path / "rig.toml"
    m.write_text(example, encoding="utf-8")
    mapping = load_mapping(m)
    assert mapping.header_lines == 2 and mapping.options["quaternion"] == "wxyz"
    header = re.search(r"```\n(Time;Body;.*?)```", text, re.S).group(1)
    row = header.splitlines()[-1]
    csv = tmp_path / "rig.csv"
    cells = row.split(";") + ["0"] * 9
    csv.write_text("\n".join(header.splitlines()[:2]) + ";IMU 2;;;;;;;;\n" + ";".join(cells) + "\n"
                   + ";".join(["0.011", *cells[1:]]) + "\n", encoding="utf-8")
    log = read_i8quatplay(csv, m)
    assert log.array("gyro_z")[0] == 0.003 * 180 / 3.141592653589793
    assert log.array("mag_z")[0] == -0.401
    assert log.array("acc_z")[0] == 9.79 / 9.80665
