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


def _not_broad(path: Path, what: str) -> YawtuneError:
    return YawtuneError(f"{path}: not a BROAD trial: {what}")


def _sampling_rate(h, path: Path) -> float:
    """The ``sampling_rate`` attribute as a finite rate > 0 in Hz."""
    raw = h.attrs["sampling_rate"]
    value = np.asarray(raw)
    if value.size != 1 or value.dtype.kind not in "iuf":
        shown = raw.decode("utf-8", "replace") if isinstance(raw, bytes) else raw
        raise _not_broad(path, f"the sampling_rate attribute is {shown!r}, not a number (Hz)")
    rate = float(value.reshape(()))
    if not (np.isfinite(rate) and rate > 0):
        raise _not_broad(path, f"the sampling_rate attribute is {rate:g} Hz; it must be a finite rate > 0")
    return rate


def _dataset(h, name: str, path: Path, columns: int | None) -> np.ndarray:
    """Dataset ``name`` as float64, checked to be numeric and (n, ``columns``), or (n,)
    with ``columns`` None; a malformed one is a one-line error naming it and its shape."""
    import h5py

    ds = h[name]
    if not isinstance(ds, h5py.Dataset):
        raise _not_broad(path, f"{name} is a group, not a dataset")
    if ds.dtype.kind not in "biuf":
        raise _not_broad(path, f"{name} holds {ds.dtype} values, not numbers")
    shape = tuple(ds.shape)
    want = "N" if columns is None else f"N×{columns}"
    if columns is None and len(shape) == 2 and shape[1] == 1:
        shape = shape[:1]
    ok = len(shape) == 1 if columns is None else (len(shape) == 2 and shape[1] == columns)
    if not ok:
        flipped = columns is not None and len(shape) == 2 and shape[0] == columns
        hint = " (transposed? BROAD stores one row per sample)" if flipped else ""
        raise _not_broad(path, f"{name} has shape {'×'.join(map(str, shape)) or 'scalar'}, expected {want}{hint}")
    try:
        return np.asarray(ds, dtype=np.float64).reshape(shape)
    except OSError as exc:  # a truncated or damaged file fails only when the data is read
        raise YawtuneError(f"{path}: cannot read {name} ({str(exc).splitlines()[0]}); the file may be "
                           "truncated or damaged") from None


def read_broad(path: str | Path) -> Log:
    path = Path(path)
    with _open(path) as h:
        missing = [k for k in ("imu_gyr", "imu_acc", "imu_mag") if k not in h]
        if missing or "sampling_rate" not in h.attrs:
            raise YawtuneError(f"{path}: not a BROAD trial (missing {', '.join(missing) or 'sampling_rate'})")
        rate = _sampling_rate(h, path)
        gyr = _dataset(h, "imu_gyr", path, 3)
        acc = _dataset(h, "imu_acc", path, 3)
        mag = _dataset(h, "imu_mag", path, 3)
        quat = _dataset(h, "opt_quat", path, 4) if "opt_quat" in h else None
        movement = _dataset(h, "movement", path, None) if "movement" in h else None
        info = h.attrs.get("info", "")
        info = info.decode("utf-8", "replace") if isinstance(info, bytes) else str(info)
    lengths = {"imu_gyr": len(gyr), "imu_acc": len(acc), "imu_mag": len(mag)}
    lengths |= {} if quat is None else {"opt_quat": len(quat)}
    lengths |= {} if movement is None else {"movement": len(movement)}
    if len(set(lengths.values())) > 1:
        raise _not_broad(path, "the datasets differ in length (" + ", ".join(f"{k} {v}" for k, v in lengths.items())
                         + " rows); every one has a row per sample")
    if not len(gyr):
        raise _not_broad(path, "its datasets have no rows")
    for name, values in (("imu_gyr", gyr), ("imu_acc", acc), ("imu_mag", mag)):
        bad = ~np.isfinite(values)
        if bad.any():  # (a CSV's gaps can be interpolated with --fix-gaps; a BROAD trial is replayed as recorded)
            row, col = (int(i) for i in np.argwhere(bad)[0])
            raise YawtuneError(f"{path}: {name} has {int(bad.sum())} NaN or infinite value(s), the first at row "
                               f"{row}, column {'xyz'[col]}; a BROAD trial's sensor data must be finite (only "
                               "opt_quat may have gaps)")
    if quat is not None:
        # a row of zeros is no rotation: a dropout, like a NaN row (normalising it divided by 0)
        norm = np.linalg.norm(np.where(np.isfinite(quat), quat, 0.0), axis=1)
        quat[~(np.all(np.isfinite(quat), axis=1) & (norm > 1e-6))] = np.nan
    if movement is not None and not np.all((movement == 0) | (movement == 1)):
        bad = int(np.flatnonzero((movement != 0) & (movement != 1))[0])
        raise _not_broad(path, f"movement row {bad} is {movement[bad]:g}; it must be 0 or 1 (false or true)")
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
            "score_mask": "movement" if movement is not None else None, "info": info,
            # opt_quat is sensor → ENU with y = magnetic north: no heading offset to estimate
            "truth_frame": "north"}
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


#: the largest distance |‖q‖ − 1| of a truth quaternion from unit length (a row further off is
#: no rotation: a unit mix-up, a column mapped to the wrong component)
MAX_NORM_ERROR = 0.1


def truth_quaternion(log: Log) -> np.ndarray:
    """The orientation truth (n, 4) [w, x, y, z] body → reference frame (z down), normalised,
    NaN rows kept (a row of zeros is a dropout, as BROAD's). A BROAD trial's columns hold
    the file's opt_quat (sensor → ENU), turned into body → NED here:
    q = q(ENU→NED) ⊗ q_opt ⊗ q(body→sensor); any other log's are canonical already
    (docs/logs.md §5). A column without one finite value other than 0, or a row
    far from unit length, is refused (one line naming the file, the column or row)."""
    cols = [f"truth_q{c}" for c in "wxyz"]
    if not log.has(*cols):
        raise YawtuneError(f"{log.source}: no optical truth (opt_quat) to score orientations against")
    q = np.stack([log.array(c) for c in cols], axis=1)
    if log.meta.get("format") == "BROAD":  # (its reader has made zero rows NaN already)
        q = q / np.linalg.norm(q, axis=1, keepdims=True)
        return quat_mul(quat_mul(Q_ENU_TO_NED, q), _Q_SENSOR_BODY)
    for j, c in enumerate(cols):
        # (x or y may be 0 throughout for a level motion; w = 0 throughout is a 180° turn at every sample)
        if not np.isfinite(q[:, j]).any() or (c == "truth_qw" and not np.any(q[:, j] != 0.0)):
            raise YawtuneError(f"{log.source}: the truth quaternion column {c} is "
                               f"{'NaN' if not np.isfinite(q[:, j]).any() else 'zero'} throughout; map the "
                               "column that holds it (and for scalar-last files set quaternion = \"xyzw\" in the "
                               "mapping's [options])")
    norm = np.linalg.norm(np.where(np.isfinite(q), q, 0.0), axis=1)
    rows = np.all(np.isfinite(q), axis=1) & (norm > 1e-6)
    far = rows & (np.abs(norm - 1.0) > MAX_NORM_ERROR)
    if far.any():
        i = int(np.flatnonzero(far)[0])
        where = f"line {log.meta['first_line'] + i}" if "first_line" in log.meta else f"sample {i}"
        raise YawtuneError(f"{log.source}: {where}: the truth quaternion (truth_qw, truth_qx, truth_qy, truth_qz) "
                           f"has length {norm[i]:.4g}, not 1 (±{MAX_NORM_ERROR:g}; {int(far.sum())} such rows): "
                           "check the columns' mapping and scale")
    out = np.full_like(q, np.nan)
    out[rows] = q[rows] / norm[rows, None]
    return out
