"""Logs with an orientation truth in a frame turned away from north, made from an emulated
log (its own truth is north-aligned), for the tests of docs/logs.md §5."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

#: deg: how far the test truth frame is turned from north about the vertical
TURN = 130.0
SENSORS = ("t", "gyro_x", "gyro_y", "gyro_z", "mag_x", "mag_y", "mag_z", "acc_x", "acc_y", "acc_z", "roll", "pitch")


def emulated():
    from yawtune.emulator import emulate

    return emulate("rotations", seed=1, duration=30.0)


def truth_quaternion(log, turn: float = 0.0) -> np.ndarray:
    """The emulator's truth (n, 4) body → NED, turned by ``turn`` deg about the vertical."""
    from yawtune.attitude import quat_about_z, quat_from_euler, quat_mul

    q = quat_from_euler(log.array("truth_yaw"), log.array("truth_pitch"), log.array("truth_roll"))
    return quat_mul(quat_about_z(np.full(len(q), turn)), q)


def write_csv(log, path: Path, q: np.ndarray, columns=SENSORS, order: str = "wxyz", names=None) -> Path:
    """A plain CSV (one header line, canonical names or ``names``) of ``columns`` and the truth
    quaternion ``q`` in ``order``, with a sidecar that carries the emulator's calibration and
    firmware set but not its word on the truth's frame."""
    cols = {c: log.array(c) for c in columns}
    for c in order:
        cols[f"truth_q{c}"] = q[:, "wxyz".index(c)]
    header = [names.get(c, c) if names else c for c in cols]
    rows = np.column_stack(list(cols.values()))
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(repr(float(v)) for v in r) for r in rows) + "\n")
    side = {"format": "yawtune-sidecar", "calibration": log.meta["calibration"],
            "firmware_params": log.meta["firmware_params"]}
    path.with_suffix(".yawtune.json").write_text(json.dumps(side))
    return path
