"""The canonical log: one row per sample, the columns and units of the spec.

Every importer produces a :class:`Log`; everything downstream (replay, scoring,
optimisation, report) reads only this. Units inside yawtune are fixed: time s,
angles deg, rates deg/s, acceleration g, magnetic field gauss (1 G = 100 µT).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from .calibration import Calibration
from .errors import YawtuneError
from .tilt import tilt_from_accelerometer

# canonical column -> (quantity, unit)
COLUMNS: dict[str, tuple[str, str]] = {
    "t": ("time", "s"),
    "gyro_x": ("rate", "deg/s"), "gyro_y": ("rate", "deg/s"), "gyro_z": ("rate", "deg/s"),
    "mag_x": ("field", "G"), "mag_y": ("field", "G"), "mag_z": ("field", "G"),
    "acc_x": ("accel", "g"), "acc_y": ("accel", "g"), "acc_z": ("accel", "g"),
    "roll": ("angle", "deg"), "pitch": ("angle", "deg"),
    "yaw_unfiltered": ("angle", "deg"), "yaw_filtered": ("angle", "deg"), "mag_angle": ("angle", "deg"),
    "filter_mode": ("none", "-"), "trust": ("none", "-"),
    "truth_yaw": ("angle", "deg"), "truth_pitch": ("angle", "deg"), "truth_roll": ("angle", "deg"),
    "truth_disturbed": ("none", "-"),
    # an orientation truth, body → reference frame (z down), scalar first (docs/logs.md §5)
    "truth_qw": ("none", "-"), "truth_qx": ("none", "-"), "truth_qy": ("none", "-"), "truth_qz": ("none", "-"),
}
GYRO = ("gyro_x", "gyro_y", "gyro_z")
MAG = ("mag_x", "mag_y", "mag_z")
ACC = ("acc_x", "acc_y", "acc_z")

# Physical bounds at import, in canonical units: 100 × the full scale of the thesis's
# MinIMU-9 (L3GD20 gyro ±2000 °/s, LSM303 field ±8.1 G → 8 G, accelerometer ±16 g). A
# real sensor cannot report more; a cell beyond it is a unit mix-up or a corrupt cell,
# which would otherwise overflow the filter silently (1e308 °/s → a 300-digit drift).
FULL_SCALE = {"rate": 2000.0, "field": 8.0, "accel": 16.0}  # deg/s, G, g
BOUND_FACTOR = 100.0
SENSOR_BOUNDS: dict[str, float] = {c: BOUND_FACTOR * FULL_SCALE[q] for c, (q, _u) in COLUMNS.items()
                                   if q in FULL_SCALE}

# filter_mode codes written by the emulated firmware ("Modi" of Abb. 37/39)
MODE_NOT_READY = 0
MODE_FAILED = 1
MODE_PASSED = 2


def unit_of(column: str) -> str:
    return COLUMNS[column][1] if column in COLUMNS else ""


@dataclass
class Log:
    """A validated telemetry log.

    data    DataFrame, one row per sample; canonical columns in canonical units plus
            any extra columns the file had (kept as read)
    source  file the log came from (for messages), or a label
    meta    free metadata: ``calibration`` (dict), ``firmware_params`` (dict),
            ``scenario``, ``seed``, ``warnings`` (list of str), ``first_line`` (the file
            line of row 0, so messages can name lines) …
    """

    data: pd.DataFrame
    source: str = "<log>"
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.meta.setdefault("warnings", [])
        self.validate()

    # -- validation -------------------------------------------------------------------
    def line_of(self, row: int) -> int | None:
        first = self.meta.get("first_line")
        return None if first is None else int(first) + int(row)

    def where(self, row: int) -> str:
        line = self.line_of(row)
        return f"line {line}" if line is not None else f"row {row}"

    def _source_name(self, col: str) -> str:
        """The header text a canonical column was read from (for messages), else its name."""
        for c in self.meta.get("columns") or []:
            if isinstance(c, dict) and c.get("name") == col and c.get("how") not in ("framing", "ignored"):
                return str(c.get("source") or col)
        return col

    def validate(self) -> None:
        df = self.data
        if len(df) == 0:
            raise YawtuneError(f"{self.source}: the log has no samples")
        if "t" not in df.columns:
            raise YawtuneError(f"{self.source}: no time column 't'; give the sample rate with {{rate}} HZ",
                               also=("rate",))
        for col in df.columns:
            if col in COLUMNS and not pd.api.types.is_numeric_dtype(df[col]):
                raise YawtuneError(f"{self.source}: column {col!r} is not numeric")
        # ground truth may have gaps (optical dropouts): scoring leaves them out
        for col in [c for c in df.columns if c in COLUMNS and not c.startswith("truth_")]:
            values = df[col].to_numpy(dtype=np.float64)
            # a NaN or an infinity makes the sum so (no array of flags for a long log's every
            # column); a finite sum proves every cell finite, an overflow is looked at closely
            with np.errstate(over="ignore", invalid="ignore"):
                if math.isfinite(np.add.reduce(values)):
                    continue
            bad = ~np.isfinite(values)
            if bad.any():
                rows = np.flatnonzero(bad)
                where = ", ".join(self.where(r) for r in rows[:3]) + (", …" if len(rows) > 3 else "")
                n_nan = int(np.isnan(values).sum())
                what = ("empty or NaN" if n_nan == len(rows) else "infinite" if n_nan == 0
                        else "empty, NaN or infinite")
                hint = "; use --fix-gaps to interpolate short gaps" if n_nan else ""  # pinned by test_i8quatplay
                raise YawtuneError(
                    f"{self.source}: column {self._source_name(col)!r} has {len(rows)} {what} cell(s), "
                    f"at {where}{hint}"
                )
        t = df["t"].to_numpy(dtype=np.float64)
        dt = np.diff(t)
        if (dt <= 0).any():
            i = int(np.flatnonzero(dt <= 0)[0]) + 1
            what = "repeats" if dt[i - 1] == 0 else "goes backwards"
            raise YawtuneError(
                f"{self.source}: time {what} at {self.where(i)} (t = {float(t[i])!r} s after {float(t[i - 1])!r} s); "
                "time stamps must increase"
            )
        if dt.size:
            med = float(np.median(dt))
            jumps = np.flatnonzero(dt > 1.5 * med)
            if jumps.size:
                msg = (f"time jumps by more than 1.5× the median step ({med:g} s) at {jumps.size} place(s), "
                       f"first at {self.where(int(jumps[0]) + 1)}: samples may be missing")
                if msg not in self.meta["warnings"]:
                    self.meta["warnings"].append(msg)

    def check_sensor_bounds(self) -> Log:
        """Refuse a sensor cell beyond :data:`SENSOR_BOUNDS` (100 × the MinIMU-9's full
        scale, in canonical units) as a one-line error naming its line and column. The
        importers call it: a file can hold anything, a log built in memory is trusted."""
        df = self.data
        for col, bound in SENSOR_BOUNDS.items():
            if col not in df.columns:
                continue
            values = df[col].to_numpy(dtype=np.float64)
            if values.size == 0 or -bound <= values.min() and values.max() <= bound:
                continue  # within bounds, without a long log's |values| (a NaN gets the close look)
            bad = np.abs(values) > bound
            if bad.any():
                rows = np.flatnonzero(bad)
                r = int(rows[0])
                raise YawtuneError(
                    f"{self.source}: {self.where(r)}, column {self._source_name(col)!r}: {float(values[r])!r} "
                    f"{unit_of(col)} is beyond the physical bound ±{bound:g} {unit_of(col)} (100 × the sensor's "
                    f"full scale; {len(rows)} such cell(s) in this column): check the unit or the cell"
                )
        return self

    # -- access -----------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.data)

    @property
    def columns(self) -> list[str]:
        return list(self.data.columns)

    def has(self, *cols: str) -> bool:
        return all(c in self.data.columns for c in cols)

    def has_truth(self) -> bool:
        """A heading truth: ``truth_yaw``, or an orientation truth ``truth_qw`` … ``truth_qz``."""
        return self.has("truth_yaw") or self.has("truth_qw", "truth_qx", "truth_qy", "truth_qz")

    def array(self, col: str) -> np.ndarray:
        return np.ascontiguousarray(self.data[col].to_numpy(dtype=np.float64))

    def vector(self, cols: tuple[str, str, str], *, required: bool = True, fill: tuple[str, ...] = ()) -> np.ndarray:
        """(n, 3) array of three columns; columns named in ``fill`` may be missing (zeros)."""
        missing = [c for c in cols if c not in self.data.columns and c not in fill]
        if missing and required:
            raise YawtuneError(
                f"{self.source}: missing column(s) {', '.join(missing)}; found {', '.join(self.columns)}. "
                "Map them with {mapping} FILE.toml (see `yawtune columns`)",
                also=("mapping",),
            )
        if all(c in self.data.columns for c in cols):
            shared = _as_columns_of_one_array([self.data[c].to_numpy() for c in cols])
            if shared is not None:
                return shared
        out = np.zeros((len(self), 3), order="F")  # columns contiguous: the filter reads them so
        for j, c in enumerate(cols):
            if c in self.data.columns:
                out[:, j] = self.data[c].to_numpy(dtype=np.float64)
        return out

    @property
    def t(self) -> np.ndarray:
        return self.array("t")

    @property
    def rate(self) -> float:
        t = self.t
        return 1.0 / float(np.median(np.diff(t))) if t.size > 1 else float("nan")

    @property
    def duration(self) -> float:
        t = self.t
        return float(t[-1] - t[0]) if t.size else 0.0

    def gyro(self) -> np.ndarray:
        """(n, 3) deg/s; gyro_x/gyro_y may be absent (zeros), gyro_z is required."""
        return self.vector(GYRO, fill=("gyro_x", "gyro_y"))

    def mag(self) -> np.ndarray:
        """(n, 3) G."""
        return self.vector(MAG)

    def attitude(self) -> tuple[np.ndarray, np.ndarray, str]:
        """(roll, pitch, source): onboard roll/pitch columns, else the accelerometer's
        static tilt, else level (zeros)."""
        if self.has("roll", "pitch"):
            return self.array("roll"), self.array("pitch"), "roll/pitch columns"
        if self.has(*ACC):
            roll, pitch = tilt_from_accelerometer(self.vector(ACC))
            return roll, pitch, "accelerometer"
        z = np.zeros(len(self))
        return z, z.copy(), "none (level assumed)"

    def calibration(self) -> Calibration:
        """The calibration that came with the log (sidecar), else none (bias from the start)."""
        cal = self.meta.get("calibration")
        return Calibration.from_dict(cal, source=f"{self.source} sidecar") if cal else Calibration()

    def slice(self, start: int, stop: int) -> Log:
        meta = dict(self.meta)
        if meta.get("first_line") is not None:
            meta["first_line"] = meta["first_line"] + start
        return Log(self.data.iloc[start:stop].reset_index(drop=True), source=self.source, meta=meta)


def _root(a: np.ndarray):
    while isinstance(a.base, np.ndarray):
        a = a.base
    return a


def _as_columns_of_one_array(arrays: list[np.ndarray]) -> np.ndarray | None:
    """The (n, k) array (columns contiguous) whose columns are ``arrays``, as a read-only
    view without a copy, when they lie one after the other in one buffer (the reader keeps
    a file's columns so: a long log's gyro and field are not copied for the filter); else
    None."""
    n = len(arrays[0])
    if n == 0 or not all(a.dtype == np.float64 and a.ndim == 1 and len(a) == n and a.flags.c_contiguous
                         for a in arrays):
        return None
    start = arrays[0].__array_interface__["data"][0]
    owner = _root(arrays[0])
    if any(a.__array_interface__["data"][0] != start + j * n * 8 or _root(a) is not owner
           for j, a in enumerate(arrays)):
        return None
    return np.lib.stride_tricks.as_strided(arrays[0], shape=(n, len(arrays)), strides=(8, n * 8), writeable=False)


def log_from_arrays(source: str = "<arrays>", meta: dict | None = None, **columns) -> Log:
    """Build a log from canonical columns given as arrays, e.g. ``t=…, gyro_z=…``."""
    unknown = [c for c in columns if c not in COLUMNS]
    if unknown:
        raise YawtuneError(f"unknown canonical column(s) {', '.join(unknown)}")
    df = pd.DataFrame({k: np.asarray(v, dtype=np.float64) for k, v in columns.items()})
    return Log(df, source=source, meta=dict(meta or {}))
