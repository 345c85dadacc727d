"""Write the small I8QuatPlay-style test logs in this directory.

    python tests/data/make_data.py

The files are committed; the tests read them and never regenerate them (so a change in
numpy's random streams cannot change a golden output behind anyone's back). They are
written with plain Python string formatting, not with yawtune's writer, so the importer
is tested against text that yawtune did not produce itself.

small_de.csv       German export: ';' and decimal comma, German/firmware header names
                   with units, ground truth (truth_yaw, truth_disturbed). 5 s at 100 Hz:
                   rest, a 90° turn at 60°/s (1–2.5 s), a magnet near the sensor
                   (3.5–4 s, +0.08 G on x), rest. Gyro bias 0.5 °/s plus noise.
small_de.json      its sidecar: the gyro bias from a calibration at rest (the log is
                   too short for the 2000-sample start-up calibration)
framed_en.csv      firmware debug lines framed by '$' … '#', ',' and decimal point, units
                   in ms, rad/s and µT; no ground truth. 3 s at 100 Hz, a slow turn.
headerless.csv     the same debug lines without a header row (needs a mapping)
headerless.toml    the mapping for it: positions, a raw-count scale and an ignored column
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
H, Z = 0.202, 0.442  # G: Würzburg horizontal and vertical field (design §8)


def _field(yaw_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Body-frame field of a level sensor at heading ``yaw_deg`` (heading = atan2(-my, mx))."""
    psi = np.radians(yaw_deg)
    return H * np.cos(psi), -H * np.sin(psi), np.full(len(psi), Z)


def small_de(path: Path) -> None:
    rate, n = 100.0, 500
    rng = np.random.default_rng(20140101)
    t = np.arange(n) / rate
    yaw = np.clip((t - 1.0) * 60.0, 0.0, 90.0)
    yaw_rate = np.where((t >= 1.0) & (t < 2.5), 60.0, 0.0)
    gz = yaw_rate + 0.5 + rng.normal(0.0, 0.05, n)
    gx = rng.normal(0.0, 0.05, n)
    gy = rng.normal(0.0, 0.05, n)
    mx, my, mz = _field(yaw)
    disturbed = ((t >= 3.5) & (t < 4.0)).astype(int)
    mx = mx + 0.08 * disturbed + rng.normal(0.0, 0.001, n)
    my = my + rng.normal(0.0, 0.001, n)
    mz = mz + rng.normal(0.0, 0.001, n)
    header = ["Zeit [s]", "Drehrate_x [°/s]", "Drehrate_y [°/s]", "Drehrate_z [°/s]",
              "mag_x [G]", "mag_y [G]", "mag_z [G]", "Rollwinkel [deg]", "Nickwinkel [deg]",
              "truth_yaw [deg]", "truth_disturbed"]

    def de(x: float, digits: int) -> str:
        return f"{x:.{digits}f}".replace(".", ",")

    lines = [";".join(header)]
    for i in range(n):
        lines.append(";".join([de(t[i], 2), de(gx[i], 4), de(gy[i], 4), de(gz[i], 4),
                               de(mx[i], 5), de(my[i], 5), de(mz[i], 5), "0", "0",
                               de(yaw[i], 3), str(disturbed[i])]))
    path.write_bytes(("\n".join(lines) + "\n").encode("utf-8"))
    path.with_suffix(".json").write_text(json.dumps(
        {"format": "yawtune-sidecar", "calibration": {"gyro_bias": [0.0, 0.0, 0.5]}}, indent=2) + "\n",
        encoding="utf-8")


def _debug_lines(n: int) -> list[tuple[float, ...]]:
    rng = np.random.default_rng(2014)
    t_ms = np.arange(n) * 10.0
    yaw = 20.0 * np.sin(2 * math.pi * t_ms / 3000.0)                 # deg
    rate = np.radians(20.0 * 2 * math.pi / 3000.0 * 1000.0 * np.cos(2 * math.pi * t_ms / 3000.0))  # rad/s
    mx, my, mz = _field(yaw)
    rows = []
    for i in range(n):
        rows.append((t_ms[i], rate[i] + 0.01 + rng.normal(0.0, 0.001),
                     100 * mx[i], 100 * my[i], 100 * mz[i],         # µT
                     yaw[i], 2.0 if i >= 100 else 0.0, min(1.0, 0.2 * max(0, (i - 100) // 10))))
    return rows


def framed_en(path: Path) -> None:
    rows = _debug_lines(300)
    header = "$,Zeit [ms],gyro_z [rad/s],mag_x (uT),mag_y (uT),mag_z (uT),winkel_z_mag,yaw_filter_modi," \
             "yaw_filter_mag_trust_value,#"
    lines = [header] + ["$, " + ", ".join(f"{v:.6g}" for v in r) + ", #" for r in rows]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def headerless(path: Path, mapping: Path) -> None:
    rows = _debug_lines(300)
    # raw magnetometer counts as the LSM303DLHC gives them (400 LSB/G x/y, 355 LSB/G z)
    lines = ["$, " + ", ".join([f"{r[0]:.6g}", f"{r[1]:.6g}", str(round(r[2] / 100 * 400)),
                                str(round(r[3] / 100 * 400)), str(round(r[4] / 100 * 355)), "17"]) + ", #"
             for r in rows]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    mapping.write_text(
        "# column mapping for headerless.csv: positions count every field, '$' is #1\n"
        "[options]\n"
        "header = false\n\n"
        "[columns]\n"
        '"#2" = { name = "t", unit = "ms" }\n'
        '"#3" = { name = "gyro_z", unit = "rad/s" }\n'
        '"#4" = { name = "mag_x", scale = 0.0025 }        # 1/400 G per count\n'
        '"#5" = { name = "mag_y", scale = 0.0025 }\n'
        '"#6" = { name = "mag_z", scale = 0.0028169014084507044 }  # 1/355\n'
        '"#7" = "ignore"                                 # temperature\n',
        encoding="utf-8")


def main() -> None:
    small_de(HERE / "small_de.csv")
    framed_en(HERE / "framed_en.csv")
    headerless(HERE / "headerless.csv", HERE / "headerless.toml")
    for p in sorted(HERE.glob("*.csv")) + sorted(HERE.glob("*.json")) + sorted(HERE.glob("*.toml")):
        print(f"wrote {p.relative_to(HERE.parents[1])} ({p.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
