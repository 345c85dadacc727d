"""BROAD benchmark trials (Laidig et al., Data 6(7):72, 2021) read as logs.

The HDF5 file holds ``imu_gyr`` rad/s, ``imu_acc`` m/s², ``imu_mag`` µT in the sensor
frame (z up: a level sensor reads +9.81 m/s² on z), ``opt_quat`` [w, x, y, z]
sensor → ENU (y = magnetic north; rows may be NaN during optical dropouts),
``movement`` (bool) and the attribute ``sampling_rate``; no time vector.

Conversion to yawtune's conventions (body x forward, y right, z down; NED):
the body frame is the sensor frame with y and z reversed, and NED = (E→N, N→E, −U),
so R_ned_body = T · R_enu_sensor · diag(1, −1, −1) with T = [[0,1,0],[1,0,0],[0,0,−1]].
The ground truth's Euler angles (Ψ → Θ → Φ) go into ``truth_yaw``/``truth_pitch``/
``truth_roll``; ``movement`` is kept as a 0/1 column and restricts scoring, as the
benchmark's own metric does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import YawtuneError, reading
from ..geometry import G_STD as G
from ..geometry import Q_ENU_TO_NED, Q_ZUP_TO_ZDOWN, euler_from_matrix, quat_mul, quat_to_matrix
from ..log import Log

_FLIP = np.array([1.0, -1.0, -1.0])
_ENU_TO_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def _open(path: Path):
    import h5py

    with reading(path, "log"), open(path, "rb"):
        pass  # the same one-line errors as every other file a user names
    try:
        return h5py.File(path, "r")
    except OSError as exc:
        raise YawtuneError(f"{path}: not a readable HDF5 file ({exc})") from None


def read_broad(path: str | Path) -> Log:
    path = Path(path)
    with _open(path) as h:
        missing = [k for k in ("imu_gyr", "imu_acc", "imu_mag") if k not in h]
        if missing or "sampling_rate" not in h.attrs:
            raise YawtuneError(f"{path}: not a BROAD trial (missing {', '.join(missing) or 'sampling_rate'})")
        rate = float(h.attrs["sampling_rate"])
        gyr = np.asarray(h["imu_gyr"], dtype=np.float64)
        acc = np.asarray(h["imu_acc"], dtype=np.float64)
        mag = np.asarray(h["imu_mag"], dtype=np.float64)
        quat = np.asarray(h["opt_quat"], dtype=np.float64) if "opt_quat" in h else None
        movement = np.asarray(h["movement"], dtype=bool) if "movement" in h else None
        info = h.attrs.get("info", "")
        info = info.decode("utf-8", "replace") if isinstance(info, bytes) else str(info)
    n = len(gyr)
    cols = {"t": np.arange(n) / rate}
    for j, ax in enumerate("xyz"):
        cols[f"gyro_{ax}"] = np.degrees(gyr[:, j]) * _FLIP[j]
        cols[f"acc_{ax}"] = acc[:, j] / G * _FLIP[j]
        cols[f"mag_{ax}"] = mag[:, j] / 100.0 * _FLIP[j]  # µT → G
    if quat is not None:
        ok = np.all(np.isfinite(quat), axis=1)
        yaw = np.full(n, np.nan)
        pitch = np.full(n, np.nan)
        roll = np.full(n, np.nan)
        r = _ENU_TO_NED @ quat_to_matrix(quat[ok]) * _FLIP  # right-multiplying by diag(1,−1,−1)
        yaw[ok], pitch[ok], roll[ok] = euler_from_matrix(r)
        cols.update(truth_yaw=yaw, truth_pitch=pitch, truth_roll=roll)
        for j, c in enumerate("wxyz"):
            cols[f"truth_q{c}"] = quat[:, j]
    if movement is not None:
        cols["movement"] = movement.astype(np.float64)
    meta = {"format": "BROAD", "sampling_rate": rate, "frames": "sensor z-up → body FRD, ENU → NED",
            "score_mask": "movement" if movement is not None else None, "info": info}
    return Log(pd.DataFrame(cols), source=str(path), meta=meta).check_sensor_bounds()


def describe_broad(path: str | Path) -> dict:
    log = read_broad(path)
    cols = []
    for i, c in enumerate(log.columns):
        src = {"t": "index / sampling_rate"}.get(c, "")
        if c.startswith(("gyro", "acc", "mag")):
            ax = "xyz".index(c[-1])
            kind = {"gyro": "imu_gyr", "acc": "imu_acc", "mag": "imu_mag"}[c.split("_")[0]]
            src = f"{kind}[{ax}]"
        elif c.startswith("truth"):
            src = "opt_quat"
        elif c == "movement":
            src = "movement"
        unit = {"t": "s"}.get(c, "")
        cols.append({"index": i, "source": src, "name": c, "unit": unit, "scale": 1.0, "how": "BROAD"})
    return {"file": str(path), "format": f"BROAD HDF5 trial, {log.meta['sampling_rate']:.3f} Hz, {len(log)} samples",
            "columns": cols, "canonical": log.columns, "notes": [log.meta["frames"]]}


# sensor (z up) → body (z down): 180° about x, v_sensor = diag(1, −1, −1)·v_body
_Q_SENSOR_BODY = Q_ZUP_TO_ZDOWN


def truth_quaternion(log: Log) -> np.ndarray:
    """The optical truth (n, 4) [w, x, y, z] as body → NED (yawtune's frames), NaN rows
    kept: q = q(ENU→NED) ⊗ q_opt ⊗ q(body→sensor), with q_opt the file's sensor → ENU."""
    cols = [f"truth_q{c}" for c in "wxyz"]
    if not log.has(*cols):
        raise YawtuneError(f"{log.source}: no optical truth (opt_quat) to score orientations against")
    q = np.stack([log.array(c) for c in cols], axis=1)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    return quat_mul(quat_mul(Q_ENU_TO_NED, q), _Q_SENSOR_BODY)
