"""Mapping files: a TOML file naming the columns of any other layout (docs/logs.md)."""

from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass, field
from pathlib import Path


from ...errors import YawtuneError, read_toml
from ...log import COLUMNS
from .aliases import normalise

#: The tables a mapping file may hold.
TABLES = ("options", "columns")

#: Every key ``[options]`` knows, with what it takes (for the error that names them). One
#: table, so that an option another part of yawtune reads (the truth's quaternion order and
#: frame) is known here too and a misspelt one is refused, not silently dropped.
OPTIONS: dict[str, str] = {
    "delimiter": "',', ';' or '\\t'",
    "decimal": "'.' or ','",
    "header": "true or false",
    "header_lines": "a whole number of lines, 0 or more",
    "rate": "a positive number of Hz",
    "time": "'repair' or 'strict'",
    "quaternion": "'wxyz' or 'xyzw'",
    "truth_frame": "'north' or 'unknown'",
}

#: The keys of a column's inline table.
COLUMN_KEYS = ("name", "unit", "scale")

TIME_MODES = ("repair", "strict")


@dataclass
class Mapping:
    columns: dict[str, dict] = field(default_factory=dict)   # key: normalised header or '#N'
    delimiter: str | None = None
    decimal: str | None = None
    header: bool | None = None
    rate: float | None = None
    header_lines: int | None = None  # lines of the header; None: sniffed
    time: str = "repair"             # "strict": a repeated time stamp is refused
    options: dict = field(default_factory=dict)  # [options] as written, for the options read elsewhere

    #: the order of the truth quaternion's four columns in the file: "wxyz" or "xyzw" (scalar last)
    quaternion: str = "wxyz"
    #: "north": the truth's reference frame is aligned with north (else its heading offset is
    #: estimated per run, docs/logs.md §5)
    truth_frame: str | None = None

    def truth_meta(self) -> dict:
        """What the log's meta records of the truth's frame (only what the mapping says)."""
        return {"truth_frame": self.truth_frame} if self.truth_frame is not None else {}


QUATERNION_ORDERS = ("wxyz", "xyzw")
TRUTH_FRAMES = ("north", "unknown")


def _closest(word: str, known) -> str:
    """`` (did you mean 'x'?)`` for the known word closest to a misspelt one, else ''."""
    close = difflib.get_close_matches(str(word), list(known), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def load_mapping(path: str | Path) -> Mapping:
    """Read a column-mapping TOML (the format: docs/logs.md)::

        [options]                 # all optional
        delimiter = ";"           # "," ";" or "\\t"
        decimal = ","             # "." or ","
        header = true             # false: name columns by position "#1", "#2", …
        header_lines = 2          # the header's lines (a group line above a component line)
        rate = 100                # Hz, for files without a time column
        time = "strict"           # refuse a repeated time stamp instead of spreading it
        quaternion = "xyzw"       # the truth quaternion's columns hold x, y, z, w (default wxyz)
        truth_frame = "north"     # the truth's frame is aligned with north ("unknown": estimate the offset)

        [columns]
        "Zeit" = "t"                                  # rename, unit from the header or canonical
        "GyroZ" = { name = "gyro_z", unit = "rad/s" } # unit conversion
        "#5" = { name = "mag_x", scale = 0.0025 }     # the 5th column (1-based), whatever its header
        "Temp" = "ignore"                             # drop a column

    Any other table or key is refused, naming the known ones: a misspelt ``[colums]``
    would otherwise drop every conversion without a word.
    """
    path = Path(path)
    data = read_toml(path, "mapping")
    for table in data:
        if table not in TABLES:
            close = difflib.get_close_matches(table, TABLES, n=1, cutoff=0.6)
            hint = f" (did you mean [{close[0]}]?)" if close else ""
            raise YawtuneError(f"{path}: unknown table [{table}] in the mapping{hint}; known: "
                               f"{', '.join(f'[{t}]' for t in TABLES)}")
    m = Mapping()
    opts = data.get("options", {})
    if not isinstance(opts, dict):
        raise YawtuneError(f"{path}: [options] must be a table")
    for key in opts:
        if key not in OPTIONS:
            raise YawtuneError(f"{path}: unknown option {key!r} in [options]{_closest(key, OPTIONS)}; "
                               f"known: {', '.join(OPTIONS)}")
    m.options = dict(opts)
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
    if "header_lines" in opts:
        n = opts["header_lines"]
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise YawtuneError(f"{path}: header_lines must be {OPTIONS['header_lines']}, got {n!r}")
        if m.header is not None and m.header != (n > 0):
            raise YawtuneError(f"{path}: header = {str(m.header).lower()} contradicts header_lines = {n}; "
                               "give one of them")
        m.header_lines = n
    if "time" in opts:
        if opts["time"] not in TIME_MODES:
            raise YawtuneError(f"{path}: time must be {OPTIONS['time']}, got {opts['time']!r}")
        m.time = opts["time"]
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
        bad = set(spec) - set(COLUMN_KEYS)
        if bad:
            first = sorted(bad)[0]
            raise YawtuneError(f"{path}: column {key!r}: unknown key {first!r} ({', '.join(COLUMN_KEYS)})"
                               f"{_closest(first, COLUMN_KEYS).replace(' (', '; ').replace(')', '')}")
        if spec["name"] != "ignore" and spec["name"] not in COLUMNS:
            raise YawtuneError(
                f"{path}: column {key!r}: {spec['name']!r} is not a yawtune column; "
                f"use one of {', '.join(COLUMNS)} or \"ignore\"{_closest(spec['name'], COLUMNS)}"
            )
        if "scale" in spec and not isinstance(spec["scale"], (int, float)):
            raise YawtuneError(f"{path}: column {key!r}: scale must be a number")
        if "scale" in spec and not (math.isfinite(spec["scale"]) and spec["scale"] != 0):
            # TOML has inf and nan: a scale of inf (or 0) would turn every cell into nonsense
            raise YawtuneError(f"{path}: column {key!r}: scale must be a finite number other than 0, "
                               f"got {spec['scale']!r}")
        if "unit" in spec and not isinstance(spec["unit"], str):
            raise YawtuneError(f"{path}: column {key!r}: unit must be text, e.g. unit = \"rad/s\"")
        k = key.strip()
        m.columns[k if re.fullmatch(r"#\d+", k) else normalise(k)] = spec
    return m

