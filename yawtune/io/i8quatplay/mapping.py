"""Mapping files: a TOML file naming the columns of any other layout."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path


from ...errors import YawtuneError, read_toml
from ...log import COLUMNS
from .aliases import normalise


@dataclass
class Mapping:
    columns: dict[str, dict] = field(default_factory=dict)   # key: normalised header or '#N'
    delimiter: str | None = None
    decimal: str | None = None
    header: bool | None = None
    rate: float | None = None
    #: the order of the truth quaternion's four columns in the file: "wxyz" or "xyzw" (scalar last)
    quaternion: str = "wxyz"
    #: "north": the truth's reference frame is aligned with north (else its heading offset is
    #: estimated per run, docs/logs-frames.md)
    truth_frame: str | None = None

    def truth_meta(self) -> dict:
        """What the log's meta records of the truth's frame (only what the mapping says)."""
        return {"truth_frame": self.truth_frame} if self.truth_frame is not None else {}


QUATERNION_ORDERS = ("wxyz", "xyzw")
TRUTH_FRAMES = ("north", "unknown")


def load_mapping(path: str | Path) -> Mapping:
    """Read a column-mapping TOML::

        [options]                 # all optional
        delimiter = ";"           # "," ";" or "\\t"
        decimal = ","             # "." or ","
        header = true             # false: name columns by position "#1", "#2", …
        rate = 100                # Hz, for files without a time column
        quaternion = "xyzw"       # the truth quaternion's columns hold x, y, z, w (default wxyz)
        truth_frame = "north"     # the truth's frame is aligned with north ("unknown": estimate the offset)

        [columns]
        "Zeit" = "t"                                  # rename, unit from the header or canonical
        "GyroZ" = { name = "gyro_z", unit = "rad/s" } # unit conversion
        "#5" = { name = "mag_x", scale = 0.0025 }     # raw counts × scale → canonical unit
        "Temp" = "ignore"                             # drop a column
    """
    path = Path(path)
    data = read_toml(path, "mapping")
    m = Mapping()
    opts = data.get("options", {})
    if not isinstance(opts, dict):
        raise YawtuneError(f"{path}: [options] must be a table")
    unknown = set(opts) - {"delimiter", "decimal", "header", "rate", "quaternion", "truth_frame"}
    if unknown:
        raise YawtuneError(f"{path}: unknown option {sorted(unknown)[0]!r} in [options]")
    if "delimiter" in opts:
        if opts["delimiter"] not in (",", ";", "\t"):
            raise YawtuneError(f"{path}: delimiter must be ',', ';' or '\\t'")
        m.delimiter = opts["delimiter"]
    if "decimal" in opts:
        if opts["decimal"] not in (".", ","):
            raise YawtuneError(f"{path}: decimal must be '.' or ','")
        m.decimal = opts["decimal"]
    m.header = opts.get("header")
    if m.header is not None and not isinstance(m.header, bool):
        raise YawtuneError(f"{path}: header must be true or false")
    m.rate = opts.get("rate")
    if m.rate is not None and (isinstance(m.rate, bool) or not isinstance(m.rate, (int, float))
                               or not (0 < m.rate < math.inf)):
        raise YawtuneError(f"{path}: rate must be a positive number of Hz")
    if "quaternion" in opts:
        if opts["quaternion"] not in QUATERNION_ORDERS:
            raise YawtuneError(f"{path}: quaternion must be \"wxyz\" (scalar first) or \"xyzw\" (scalar last), "
                               f"got {opts['quaternion']!r}")
        m.quaternion = opts["quaternion"]
    if "truth_frame" in opts:
        if opts["truth_frame"] not in TRUTH_FRAMES:
            raise YawtuneError(f"{path}: truth_frame must be \"north\" (aligned with north) or \"unknown\" "
                               f"(its heading offset is estimated per run), got {opts['truth_frame']!r}")
        m.truth_frame = opts["truth_frame"]
    cols = data.get("columns", {})
    if not isinstance(cols, dict):
        raise YawtuneError(f"{path}: [columns] must be a table")
    for key, spec in cols.items():
        if isinstance(spec, str):
            spec = {"name": spec}
        if not isinstance(spec, dict) or "name" not in spec:
            raise YawtuneError(f"{path}: column {key!r}: give a name, e.g. {key!r} = \"gyro_z\"")
        bad = set(spec) - {"name", "unit", "scale"}
        if bad:
            raise YawtuneError(f"{path}: column {key!r}: unknown key {sorted(bad)[0]!r} (name, unit, scale)")
        if spec["name"] != "ignore" and spec["name"] not in COLUMNS:
            raise YawtuneError(
                f"{path}: column {key!r}: {spec['name']!r} is not a yawtune column; "
                f"use one of {', '.join(COLUMNS)} or \"ignore\""
            )
        if "scale" in spec and not isinstance(spec["scale"], (int, float)):
            raise YawtuneError(f"{path}: column {key!r}: scale must be a number")
        if "scale" in spec and not (math.isfinite(spec["scale"]) and spec["scale"] != 0):
            # TOML has inf and nan: a scale of inf (or 0) would turn every cell into nonsense
            raise YawtuneError(f"{path}: column {key!r}: scale must be a finite number other than 0, "
                               f"got {spec['scale']!r}")
        k = key.strip()
        m.columns[k if re.fullmatch(r"#\d+", k) else normalise(k)] = spec
    return m


# -- sniffing ----------------------------------------------------------------------------
