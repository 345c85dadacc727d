"""An export as public IMU data sets write them, made from an emulated log: a title line,
a two-line header (a group line over a component line: ``Time;Truth;;;IMU Gyroscope;;…``
over ``s;Yaw;Pitch;Roll;X;Y;Z;…``), SI units (rad/s, m/s², µT) the header does not name,
';' between the fields and decimal points, time stamps rounded so that four repeat, a few
runs of missing samples, and one cell with a decimal comma."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np

from yawtune.fileio import sidecar_path
from yawtune.geometry import G_STD
from yawtune.log import Log

GROUPS = [("Time", ["s"]), ("Truth", ["Yaw", "Pitch", "Roll"]), ("Attitude", ["Roll", "Pitch"]),
          ("IMU Acceleration", ["X", "Y", "Z"]), ("IMU Gyroscope", ["X", "Y", "Z"]),
          ("IMU Magnetometer", ["X", "Y", "Z"])]
#: (canonical column, factor from yawtune's unit to the export's, the export's unit), in the file's order
COLUMNS = [("t", 1.0, "s"), ("truth_yaw", 1.0, "deg"), ("truth_pitch", 1.0, "deg"), ("truth_roll", 1.0, "deg"),
           ("roll", 1.0, "deg"), ("pitch", 1.0, "deg"),
           *((f"acc_{a}", G_STD, "m/s^2") for a in "xyz"),
           *((f"gyro_{a}", math.pi / 180.0, "rad/s") for a in "xyz"),
           *((f"mag_{a}", 100.0, "µT") for a in "xyz")]
REPEATS = (500, 9000, 15000, 22000)   # rows whose stamp repeats the one before (rounded)
GAPS = ((3000, 2), (12000, 4), (20000, 3))   # (first row, rows) missing
COMMA_ROW = 7000   # the row whose gyro_z cell is written with a decimal comma


def mapping_text() -> str:
    """The mapping that reads the export by position (``#N``), with the units it uses."""
    rows = ["[options]", "header_lines = 2", "", "[columns]"]
    for i, (name, _factor, unit) in enumerate(COLUMNS):
        rows.append(f'"#{i + 1}" = {{ name = "{name}", unit = "{unit}" }}')
    return "\n".join(rows) + "\n"


def write_rig_export(log: Log, path: Path, sidecar: Path | None = None) -> dict:
    """Write ``log`` as such an export to ``path`` (and ``sidecar`` beside it, so that the
    calibration and firmware parameters are the log's). Returns the rows kept, and the file
    lines of the first repeated stamp and of the decimal-comma cell."""
    n = len(log)
    keep = np.ones(n, dtype=bool)
    for start, count in GAPS:
        keep[start:start + count] = False
    t = log.t.copy()
    for r in (r for r in REPEATS if r < n):  # (a short log has fewer)
        t[r] = t[r - 1]  # a stamp rounded down onto the one before
    header = [";".join(g + ";" * (len(parts) - 1) for g, parts in GROUPS),
              ";".join(p for _g, parts in GROUPS for p in parts)]
    columns = [t * f if c == "t" else log.array(c) * f for c, f, _u in COLUMNS]
    gz = [c for c, _f, _u in COLUMNS].index("gyro_z")
    lines = ["Optical motion capture rig, trial 1 (exported from the rig's software)", *header]
    first_data = len(lines) + 1
    kept = np.flatnonzero(keep)
    where = {}
    for j, r in enumerate(kept):
        cells = [repr(float(col[r])) for col in columns]
        if r == COMMA_ROW:
            cells[gz] = f"{float(columns[gz][r]):.2E}".replace(".", ",")  # as "-8,00E-05"
            where["comma_line"] = first_data + j
        if r == REPEATS[0]:
            where["repeat_line"] = first_data + j
        lines.append(";".join(cells))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    if sidecar is not None:
        shutil.copyfile(sidecar, sidecar_path(path))
    return {"rows": kept, **where}
