"""I8QuatPlay CSV exports: a tolerant, explicit reader and an exact writer.

The reader (SPEC §2.1 **Decision**) sniffs the delimiter (``,`` ``;`` or tab) and the
decimal mark (point or comma, as German Windows exports write), drops ``$``/``#``
framing fields, matches header names case-insensitively against English, German and
firmware aliases, honours units in headers (``gyro_z [dps]``, ``mag_x (uT)``), and
accepts a TOML mapping file for any other layout. It never modifies the file, and every
problem is a one-line :class:`~yawtune.errors.YawtuneError` naming the file and line.

The writer produces the same layout (firmware names with units in the header, ``;``
and decimal comma by default, ``dialect="en"`` for ``,`` and a point), with every float
written in its shortest exact form so that write → read round-trips bit for bit. A JSON
sidecar ``<name>.yawtune.json`` (formerly ``<name>.json``, still read) beside the CSV
carries calibration and firmware parameters.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import math
import re
import unicodedata
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pa_csv

from ..errors import YawtuneError, read_toml, reading
from ..fileio import SIDECAR_SUFFIX, json_default, old_sidecar_path, sidecar_path, sidecar_paths, write_atomic  # noqa: F401
from ..log import COLUMNS, Log
from .units import unit_factor

# firmware / export names the writer uses, with the unit spelled in the header
FIRMWARE_NAMES: dict[str, str] = {
    "t": "Zeit", "roll": "roll", "pitch": "pitch",
    "yaw_unfiltered": "yaw_unfiltered", "yaw_filtered": "yaw_filtered", "mag_angle": "winkel_z_mag",
    "filter_mode": "yaw_filter_modi", "trust": "yaw_filter_mag_trust_value",
}
HEADER_UNITS = {"s": "s", "deg/s": "dps", "G": "G", "g": "g", "deg": "deg", "-": "-"}

_AXES = ("x", "y", "z")


def _aliases() -> dict[str, str]:
    a: dict[str, str] = {}

    def add(canonical: str, *names: str) -> None:
        for n in names:
            a[normalise(n)] = canonical

    add("t", "t", "time", "zeit", "timestamp", "time_s", "zeitstempel", "sekunden", "seconds", "sec")
    for ax in _AXES:
        add(f"gyro_{ax}", f"gyro_{ax}", f"gyr_{ax}", f"g{ax}", f"gyroscope_{ax}", f"gyroscope {ax}",
            f"gyro{ax}", f"drehrate_{ax}", f"drehrate {ax}", f"gyro_raw_{ax}", f"omega_{ax}")
        add(f"mag_{ax}", f"mag_{ax}", f"magn_{ax}", f"m{ax}", f"magnetometer_{ax}", f"magnetometer {ax}",
            f"mag{ax}", f"magnet_{ax}", f"magnetfeld_{ax}", f"compass_{ax}", f"mag_raw_{ax}")
        add(f"acc_{ax}", f"acc_{ax}", f"accel_{ax}", f"a{ax}", f"accelerometer_{ax}", f"accelerometer {ax}",
            f"acc{ax}", f"beschleunigung_{ax}", f"beschleunigung {ax}", f"acc_raw_{ax}")
    add("roll", "roll", "roll_angle", "rollwinkel", "winkel_x", "phi", "angle_x", "roll_winkel")
    add("pitch", "pitch", "pitch_angle", "nick", "nickwinkel", "nick_winkel", "winkel_y", "theta", "angle_y")
    add("yaw_unfiltered", "yaw_unfiltered", "yaw_gyro", "gier_ungefiltert", "gierwinkel_ungefiltert",
        "yaw_raw", "unfiltered_yaw")
    add("yaw_filtered", "yaw_filtered", "gier_gefiltert", "gierwinkel_gefiltert", "filtered_yaw", "yaw")
    add("mag_angle", "winkel_z_mag", "mag_angle", "magnetfeld_winkel", "magnetfeldwinkel", "mag_heading",
        "magnetic_heading", "heading_mag")
    add("filter_mode", "yaw_filter_modi", "filter_mode", "modi", "mode", "filter_status", "filterstatus")
    add("trust", "yaw_filter_mag_trust_value", "trust", "vertrauen", "vertrauensfaktor")
    add("truth_yaw", "truth_yaw", "true_yaw", "gt_yaw", "ground_truth_yaw")
    add("truth_pitch", "truth_pitch", "true_pitch", "gt_pitch")
    add("truth_roll", "truth_roll", "true_roll", "gt_roll")
    add("truth_disturbed", "truth_disturbed", "disturbed", "gt_disturbed")
    return a


def normalise(name: str) -> str:
    """Lower case, umlauts spelled out, anything else than letters and digits as '_'."""
    s = name.strip().lower()
    for k, v in (("ä", "ae"), ("ö", "oe"), ("ü", "ue"), ("ß", "ss")):
        s = s.replace(k, v)
    s = unicodedata.normalize("NFKD", s)
    s = re.sub(r"[^a-z0-9]+", "_", s)
    return s.strip("_")


ALIASES = _aliases()
_UNIT_RE = re.compile(r"^(?P<name>.*?)\s*[\[(](?P<unit>[^\])]*)[\])]\s*$")


@dataclass
class ColumnPlan:
    """How one column of a file is read."""

    index: int          # 0-based position among the file's fields
    source: str         # header text (or #N)
    name: str           # canonical name, or the normalised source name for extra columns
    unit: str           # unit as read ('' when none was given)
    scale: float        # factor to the canonical unit
    how: str            # 'header', 'alias', 'mapping', 'assumed', 'extra', 'framing'

    @property
    def canonical(self) -> bool:
        return self.name in COLUMNS


@dataclass
class ReadPlan:
    path: Path
    delimiter: str
    decimal: str
    header_line: int | None      # 1-based line of the header row, None without header
    first_data_line: int         # 1-based line of the first sample
    columns: list[ColumnPlan] = field(default_factory=list)
    rate: float | None = None
    unused_mapping: list[str] = field(default_factory=list)  # mapping keys that match no column

    @property
    def dialect(self) -> str:
        d = {",": "comma", ";": "semicolon", "\t": "tab"}[self.delimiter]
        return f"{d}-separated, decimal {'comma' if self.decimal == ',' else 'point'}"


# -- mapping files -----------------------------------------------------------------------
@dataclass
class Mapping:
    columns: dict[str, dict] = field(default_factory=dict)   # key: normalised header or '#N'
    delimiter: str | None = None
    decimal: str | None = None
    header: bool | None = None
    rate: float | None = None


def load_mapping(path: str | Path) -> Mapping:
    """Read a column-mapping TOML::

        [options]                 # all optional
        delimiter = ";"           # "," ";" or "\\t"
        decimal = ","             # "." or ","
        header = true             # false: name columns by position "#1", "#2", …
        rate = 100                # Hz, for files without a time column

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
    unknown = set(opts) - {"delimiter", "decimal", "header", "rate"}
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
_NUM_POINT = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")
_NUM_COMMA = re.compile(r"^[+-]?(\d+,?\d*|,\d+)([eE][+-]?\d+)?$")
_FRAMING = {"$", "#"}


def _wide_encoding(raw: bytes) -> str | None:
    """"UTF-16LE"/"UTF-16BE"/"UTF-32LE"/"UTF-32BE" when ``raw`` (a file's first bytes) is text
    in that encoding: by its byte-order mark, or, without one, by the NUL byte beside each
    ASCII character (every other byte NUL, on the same side)."""
    for bom, name in ((b"\xff\xfe\x00\x00", "UTF-32LE"), (b"\x00\x00\xfe\xff", "UTF-32BE"),
                      (b"\xff\xfe", "UTF-16LE"), (b"\xfe\xff", "UTF-16BE")):
        if raw.startswith(bom):
            return name
    head = raw[: 512 - 512 % 4]
    if len(head) < 8:
        return None
    for name, step, at in (("UTF-32LE", 4, 0), ("UTF-32BE", 4, 3), ("UTF-16LE", 2, 0), ("UTF-16BE", 2, 1)):
        chars, rest = head[at::step], bytes(b for i, b in enumerate(head) if i % step != at)
        if not rest.strip(b"\x00") and all(32 <= c < 127 or c in b"\t\r\n" for c in chars):
            return name
    return None


def _read_head(path: Path, nbytes: int = 65536) -> list[str]:
    with reading(path, "log"), open(path, "rb") as fh:
        raw = fh.read(nbytes)
    if not raw.strip():
        raise YawtuneError(f"{path}: the file is empty")
    if b"\x00" in raw:
        encoding = _wide_encoding(raw)
        if encoding is not None:
            import shlex

            excel = " (what Excel's \"Unicode Text\" writes)" if encoding.startswith("UTF-16") else ""
            raise YawtuneError(f"{path}: the file is {encoding} text{excel}; yawtune "
                               f"reads UTF-8: save it as \"CSV UTF-8\", or convert it with iconv -f {encoding} -t "
                               f"UTF-8 {shlex.quote(str(path))} > {shlex.quote(path.stem + '-utf8.csv')}")
        raise YawtuneError(f"{path}: not a CSV text file (it contains binary data)")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        if exc.start < len(raw) - 4:  # not just a multi-byte character cut at the buffer end
            try:
                text = raw.decode("cp1252")
            except UnicodeDecodeError:
                raise YawtuneError(f"{path}: not a CSV text file (not UTF-8 or Windows-1252 text)") from None
        else:
            text = raw[: exc.start].decode("utf-8-sig")
    lines = text.splitlines()
    if len(raw) == nbytes and len(lines) > 1:
        lines = lines[:-1]  # the last line may be cut
    return lines


def _is_comment(line: str) -> bool:
    s = line.strip()
    return not s or s.startswith("//") or s.startswith("%") or (s.startswith("#") and not s.startswith("#,"))


def _split(line: str, delim: str) -> list[str]:
    return [f.strip() for f in next(csv.reader([line], delimiter=delim, skipinitialspace=True))]


def _is_number(tok: str, decimal: str) -> bool:
    return bool((_NUM_COMMA if decimal == "," else _NUM_POINT).match(tok)) or tok.lower() in ("nan", "inf", "-inf")


def _sniff(path: Path, lines: list[str], mapping: Mapping) -> tuple[str, str, int, list[str] | None, int]:
    """Return (delimiter, decimal, index of first content line, header fields or None,
    index of the first data line)."""
    start = 0
    while start < len(lines) and _is_comment(lines[start]):
        start += 1
    if start >= len(lines):
        raise YawtuneError(f"{path}: no data rows (only comments or blank lines)")
    content = [ln for ln in lines[start:start + 50] if ln.strip()]
    if mapping.delimiter:
        delim = mapping.delimiter
    else:
        counts = {d: min(ln.count(d) for ln in content) for d in (";", "\t", ",")}
        delim = next((d for d in (";", "\t") if counts[d] > 0), ",")
        if counts[delim] == 0:
            raise YawtuneError(
                f"{path}: not a CSV file (no ',', ';' or tab separates the fields of line {start + 1})"
            )
    first = _split(lines[start], delim)
    body = [_split(ln, delim) for ln in content[1:20]] or [first]
    if mapping.decimal:
        decimal = mapping.decimal
    else:
        toks = [t for row in body for t in row if t and t not in _FRAMING]
        comma = sum(bool(_NUM_COMMA.match(t)) and "," in t for t in toks)
        decimal = "," if (delim != "," and comma > 0) else "."
    tokens = [t for t in first if t not in _FRAMING]
    has_header = mapping.header
    if has_header is None:
        has_header = not all(_is_number(t, decimal) for t in tokens if t)
    if has_header:
        return delim, decimal, start, first, start + 1
    return delim, decimal, start, None, start


def _plan_column(path: Path, index: int, text: str, mapping: Mapping, taken: dict[str, str]) -> ColumnPlan:
    m = _UNIT_RE.match(text)
    base, unit = (m.group("name"), m.group("unit").strip()) if m else (text, "")
    key = normalise(base)
    spec = (mapping.columns.get(f"#{index + 1}") or mapping.columns.get(key)
            or mapping.columns.get(normalise(text)))  # the key may be the header with its unit
    where = f"{path}: column {text!r}"
    if spec is not None:
        name = spec["name"]
        if name == "ignore":
            return ColumnPlan(index, text, key or f"col{index + 1}", unit, 1.0, "ignored")
        unit = spec.get("unit", unit)
        if "scale" in spec:
            scale, how = float(spec["scale"]), "mapping (scale)"
        else:
            scale, how = (unit_factor(COLUMNS[name][0], unit, where=where) if unit else 1.0), "mapping"
    elif key in ALIASES:
        name = ALIASES[key]
        if unit:
            scale, how = unit_factor(COLUMNS[name][0], unit, where=where), "header unit"
        else:
            scale, how = 1.0, "assumed unit"
    else:
        return ColumnPlan(index, text, key or f"col{index + 1}", unit, 1.0, "extra")
    if name in taken:
        raise YawtuneError(
            f"{path}: columns {taken[name]!r} and {text!r} both read as {name!r}; "
            "map one of them to \"ignore\" in a mapping file"
        )
    taken[name] = text
    return ColumnPlan(index, text, name, unit or COLUMNS[name][1], scale, how)


def plan_read(path: str | Path, mapping: Mapping | str | Path | None = None,
              rate: float | None = None) -> ReadPlan:
    """Work out how a file would be read, without reading its body."""
    path = Path(path)
    mapping = mapping if isinstance(mapping, Mapping) else (load_mapping(mapping) if mapping else Mapping())
    lines = _read_head(path)
    delim, decimal, start, header, data_start = _sniff(path, lines, mapping)
    sample = _split(lines[data_start], delim) if data_start < len(lines) else []
    fields = header if header is not None else [f"#{i + 1}" for i in range(len(sample))]
    plan = ReadPlan(path, delim, decimal, header_line=start + 1 if header is not None else None,
                    first_data_line=data_start + 1, rate=rate if rate is not None else mapping.rate)
    taken: dict[str, str] = {}
    for i, text in enumerate(fields):
        val = sample[i] if i < len(sample) else ""
        if text in _FRAMING or (val in _FRAMING and (i == 0 or i == len(fields) - 1)):
            plan.columns.append(ColumnPlan(i, text if header is not None else val, "", "", 1.0, "framing"))
            continue
        plan.columns.append(_plan_column(path, i, text, mapping, taken))
    # a mapping entry that matches nothing is most likely a typo: say so (not an error, as
    # one mapping may serve several variants of an export)
    def keys(i: int, text: str) -> set[str]:
        m = _UNIT_RE.match(text)
        return {f"#{i + 1}", normalise(m.group("name") if m else text), normalise(text)}

    matched = set().union(*(keys(i, text) for i, text in enumerate(fields))) if fields else set()
    plan.unused_mapping = [k for k in mapping.columns if k not in matched]
    # extra columns keep their (normalised) names; two of the same name must not collide
    names = {c.name for c in plan.columns if c.how not in ("framing", "extra", "ignored")}
    for c in plan.columns:
        if c.how in ("extra", "ignored"):
            if header is None:
                c.name = f"col{c.index + 1}"
            base, k = c.name, 2
            while c.name in names:
                c.name, k = f"{base}_{k}", k + 1
            names.add(c.name)
    return plan


NO_HEADER_HINT = ("no header row; name the columns by position in a mapping file "
                  "([columns] \"#1\" = \"t\", …; `yawtune columns` shows the positions) and pass it with --mapping")


def read_i8quatplay(path: str | Path, mapping: Mapping | str | Path | None = None,
                    rate: float | None = None, fix_gaps: bool = False, max_gap: int = 10,
                    check_bounds: bool = True) -> Log:
    """Read an I8QuatPlay CSV export into a :class:`Log` (canonical names and units).

    ``rate`` (Hz) is required when the file has no time column. With ``fix_gaps``,
    runs of up to ``max_gap`` empty or NaN cells are linearly interpolated (reported in
    the log's warnings); longer gaps stay an error. Sensor cells beyond the physical
    bounds (:meth:`Log.check_sensor_bounds`) are refused unless ``check_bounds`` is off
    (for files that hold other data than an IMU's).
    """
    plan = plan_read(path, mapping, rate)
    path = plan.path
    used = [c for c in plan.columns if c.how not in ("framing", "ignored")]
    if plan.header_line is None and not any(c.canonical for c in used):
        raise YawtuneError(f"{path}: {NO_HEADER_HINT}")
    if not any(c.canonical for c in used):
        found = ", ".join(c.source for c in used) or "none"
        raise YawtuneError(
            f"{path}: no column is recognised (found: {found}); map them with --mapping FILE.toml "
            "(see `yawtune columns`)"
        )
    # Every field is named, plus one spare slot: a row with one field more than the
    # header is accepted only when that field is empty (a trailing delimiter); a row
    # with more fields is an error (usecols would silently drop them, and a wrong
    # delimiter or a decimal comma in a ','-separated file would go unnoticed).
    nfields = len(plan.columns)
    skip = {c.index for c in plan.columns if c.how in ("framing", "ignored")}
    first_row = "header" if plan.header_line else "first row"
    columns = _read_regular(path, plan, used)
    if columns is not None:
        spare = np.zeros(0, dtype=bool)  # every row had the header's number of fields
    else:
        common = dict(sep=plan.delimiter, decimal=plan.decimal, header=None, names=list(range(nfields + 1)),
                      index_col=False, skiprows=plan.first_data_line - 1,
                      skip_blank_lines=False, skipinitialspace=True, engine="c",
                      encoding="utf-8-sig" if _is_utf8(path) else "cp1252", on_bad_lines="error")
        with warnings.catch_warnings():
            # a first row longer than the header: pandas warns; the spare field reports it below
            warnings.simplefilter("ignore", pd.errors.ParserWarning)
            columns, spare = _read_table(path, plan, used, common, nfields, skip, first_row)
    n = _trim_blank_tail(columns)
    if n == 0:
        raise YawtuneError(f"{path}: the file has a header but no data rows")
    if spare[:n].any():
        line = plan.first_data_line + int(np.flatnonzero(spare[:n])[0])
        raise YawtuneError(f"{path}: line {line} has {_count_fields(path, line, plan.delimiter, common['encoding'])} "
                           f"fields, more than the {nfields} of the {first_row}; check the delimiter")
    data: dict[str, np.ndarray] = {}
    gaps: list[str] = [f"the mapping's column {k!r} matches no column of the file" for k in plan.unused_mapping]
    for c in used:
        values = columns[c.name][:n]
        if values.dtype.kind == "f" and c.scale != 1.0:
            values = values * c.scale
        if c.canonical and np.isnan(values).any() and fix_gaps:
            values, note = _fill_gaps(values, max_gap, c.source, path, plan.first_data_line)
            gaps.append(note)
        data[c.name] = values
    df = pd.DataFrame(data, copy=False)  # the columns as read: a long log is not held twice
    if "t" not in df.columns:
        r = plan.rate
        if r is None:
            raise YawtuneError(f"{path}: no time column; give the sample rate with --rate HZ")
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not (r > 0 and math.isfinite(r)):
            raise YawtuneError(f"--rate {r!r}: the sample rate must be a positive number of Hz")
        df.insert(0, "t", np.arange(len(df)) / float(r))
    elif plan.rate is not None:
        raise YawtuneError(f"{path}: the file has a time column; --rate is only for files without one")
    meta = {"first_line": plan.first_data_line, "dialect": plan.dialect, "warnings": gaps,
            "columns": [c.__dict__ for c in plan.columns]}
    meta.update(read_sidecar(path))
    log = Log(df, source=str(path), meta=meta)
    return log.check_sensor_bounds() if check_bounds else log


# the cells pandas reads as NaN (its default na_values), so that both paths read a file alike
_NA_TEXTS = sorted({"", "#N/A", "#N/A N/A", "#NA", "-1.#IND", "-1.#QNAN", "-NaN", "-nan", "1.#IND", "1.#QNAN", "<NA>",
                    "N/A", "NA", "NULL", "NaN", "None", "n/a", "nan", "null"})


def _read_regular(path: Path, plan: ReadPlan, used: list[ColumnPlan]) -> dict[str, np.ndarray] | None:
    """The body of a regular file, the usual case: every row has the header's number of
    fields and every used cell is a number or empty. pyarrow's CSV reader streams it block
    by block into one float64 row per column of one array (sized from the first block),
    so a long log is never held as text or as a table beside its arrays (pandas' reader
    peaks at about 2.7 × the arrays: benchmarks/bench_import.py), and three adjacent
    columns (gyro_x … gyro_z) are one (n, 3) array for the filter without a copy.
    Both parsers round correctly, so every value is the one ``repr()`` wrote. None:
    anything else (a trailing delimiter, a short row, a text cell, a lone CR as line
    break), which the checked path reads and names."""
    names = [str(i) for i in range(len(plan.columns))]
    wanted = [str(c.index) for c in used]
    block = 1 << 20
    try:
        offset = _body_offset(path, plan.first_data_line)
        if offset is None:
            return None
        body = path.stat().st_size - offset
        n = 0
        with pa.OSFile(str(path)) as fh:
            fh.seek(offset)
            reader = pa_csv.open_csv(
                fh, read_options=pa_csv.ReadOptions(column_names=names, block_size=block),
                parse_options=pa_csv.ParseOptions(delimiter=plan.delimiter, ignore_empty_lines=False),
                convert_options=pa_csv.ConvertOptions(column_types=dict.fromkeys(wanted, pa.float64()),
                                                      include_columns=wanted, null_values=_NA_TEXTS,
                                                      decimal_point=plan.decimal))
            table = None  # (columns, rows): one block, so that adjacent columns can be read as (n, 3)
            for batch in reader:
                m = batch.num_rows
                if table is None:  # the first block is about `block` bytes: the rows it holds give the length
                    table = np.empty((len(used), int(body * m / max(1, min(body, block)) * 1.1) + m + 16))
                elif n + m > table.shape[1]:
                    grown = np.empty((len(used), int((n + m) * 1.5)))
                    grown[:, :n] = table[:, :n]
                    table = grown
                for row, key in zip(table, wanted, strict=True):
                    row[n:n + m] = batch.column(key).to_numpy(zero_copy_only=False)
                n += m
    except (pa.ArrowException, OSError):
        return None
    if table is None:
        return None  # no rows: the checked path says so
    if n < table.shape[1]:
        flat = table.reshape(-1)  # a view
        for i in range(1, len(used)):  # close the gaps: row i moves to i·n, over rows already moved
            flat[i * n:(i + 1) * n] = table[i, :n]
        del flat
        table.resize((len(used), n), refcheck=False)  # realloc: the unused tail goes back
    return {c.name: table[i] for i, c in enumerate(used)}


def _body_offset(path: Path, first_data_line: int) -> int | None:
    """The byte offset of the 1-based ``first_data_line``; None when the lines before it
    do not split as the sniffer split them (a lone CR, a Unicode line break)."""
    with open(path, "rb") as fh:
        head = b"".join(fh.readline() for _ in range(first_data_line - 1))
        if head and (not head.endswith(b"\n") or len(head.decode("utf-8-sig", "replace").splitlines())
                     != first_data_line - 1):
            return None
        return len(head) if head else (3 if fh.read(3) == b"\xef\xbb\xbf" else 0)  # a BOM before headless data


def _read_table(path: Path, plan: ReadPlan, used: list[ColumnPlan], common: dict, nfields: int, skip: set,
                first_row: str) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Parse the body: the fast all-numeric path, else the checked path that names bad cells."""
    try:
        try:
            # fast path: every used column numeric (the C parser reads repr() floats exactly)
            frame = pd.read_csv(path, dtype={i: (str if i in skip else np.float64) for i in range(nfields + 1)},
                                **common)
            columns = {c.name: frame[c.index].to_numpy(dtype=np.float64) for c in used}
            return columns, frame[nfields].notna().to_numpy()
        except ValueError:
            return _read_checked(path, plan, used, common)
    except pd.errors.ParserError as exc:
        m = re.search(r"line (\d+), saw (\d+)", str(exc))
        row = f"line {m.group(1)} has {m.group(2)} fields" if m else "a row has more fields"
        raise YawtuneError(f"{path}: {row}, more than the {nfields} of the {first_row}; check the delimiter") from None
    except pd.errors.EmptyDataError:
        raise YawtuneError(f"{path}: the file has a header but no data rows") from None


def _count_fields(path: Path, line: int, delim: str, encoding: str) -> int:
    """Number of fields on (1-based) ``line`` of the file, for messages."""
    with open(path, encoding=encoding, newline="") as fh:
        text = next(itertools.islice(fh, line - 1, None), "")
    return len(_split(text.rstrip("\r\n"), delim))


def _read_checked(path: Path, plan: ReadPlan, used: list[ColumnPlan],
                  common: dict) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Slow path: read as text to name the first cell that is not a number. Returns the
    columns and, per row, whether the spare field after the last column is filled."""
    raw = pd.read_csv(path, dtype=str, keep_default_na=False, **common)
    spare = (raw[len(plan.columns)].str.strip() != "").to_numpy()
    out: dict[str, np.ndarray] = {}
    for c in used:
        s = raw[c.index]
        text = s.str.replace(",", ".", regex=False) if plan.decimal == "," else s
        values = pd.to_numeric(text, errors="coerce").to_numpy(dtype=np.float64)
        bad = np.isnan(values) & ~s.str.strip().str.lower().isin(["", "nan"]).to_numpy()
        if bad.any():
            if not c.canonical:
                out[c.name] = s.to_numpy()  # an extra text column is kept as text
                continue
            r = int(np.flatnonzero(bad)[0])
            raise YawtuneError(
                f"{path}: line {plan.first_data_line + r}, column {c.source!r}: {s.iloc[r]!r} is not a number "
                f"({int(bad.sum())} such cell(s) in this column)"
            )
        out[c.name] = values
    return out, spare


def _trim_blank_tail(columns: dict[str, np.ndarray]) -> int:
    """Number of rows without the blank lines at the end of the file."""
    arrays = list(columns.values())
    n = len(arrays[0]) if arrays else 0
    while n > 0 and all((a[n - 1] != a[n - 1]) if a.dtype.kind == "f" else (str(a[n - 1]).strip() in ("", "nan"))
                        for a in arrays):
        n -= 1
    return n


def _is_utf8(path: Path) -> bool:
    with open(path, "rb") as fh:
        try:
            fh.read().decode("utf-8")
            return True
        except UnicodeDecodeError:
            return False


def _fill_gaps(values: np.ndarray, max_gap: int, source: str, path: Path, first_line: int):
    nan = np.isnan(values)
    idx = np.flatnonzero(nan)
    # runs of consecutive NaNs
    starts = idx[np.r_[True, np.diff(idx) > 1]]
    ends = idx[np.r_[np.diff(idx) > 1, True]]
    for s, e in zip(starts, ends, strict=True):
        if e - s + 1 > max_gap or s == 0 or e == len(values) - 1:
            raise YawtuneError(
                f"{path}: column {source!r} has a gap of {e - s + 1} empty cell(s) from line {first_line + s}"
                f" that --fix-gaps cannot fill (only interior gaps of up to {max_gap} samples)"
            )
    good = ~nan
    values = values.copy()
    values[nan] = np.interp(np.flatnonzero(nan), np.flatnonzero(good), values[good])
    return values, f"--fix-gaps: interpolated {int(nan.sum())} cell(s) in {len(starts)} gap(s) of column {source!r}"


# -- sidecar -----------------------------------------------------------------------------
def read_sidecar(path: str | Path) -> dict:
    """Calibration, firmware parameters and scenario data from ``<name>.yawtune.json``,
    else from the old ``<name>.json`` when that one is a yawtune sidecar (any other file
    of that name is the user's, and not read)."""
    p = sidecar_path(path)
    if not p.exists():
        old = old_sidecar_path(path)
        return _sidecar_data(old) if old != Path(path) and old.is_file() and _is_own_sidecar(old) else {}
    return _sidecar_data(p)


def _sidecar_data(p: Path) -> dict:
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise YawtuneError(f"{p}: the sidecar is not valid JSON ({exc}); fix or remove it") from None
    except OSError as exc:
        raise YawtuneError(f"{p}: cannot read the sidecar ({exc.strerror or exc})") from None
    if not isinstance(data, dict) or data.get("format") != "yawtune-sidecar":
        return {}
    return {k: v for k, v in data.items() if k != "format"}


def check_log_output(path: str | Path, *, param: str | None = None) -> Path:
    """Refuse, before the work, a CSV name whose sidecar would be the same file (a link)
    or that cannot be written (see :func:`yawtune.fileio.check_writable`)."""
    from ..fileio import check_not_input, check_writable

    path = Path(path)
    sp = sidecar_path(path)
    try:
        check_not_input(sp, [path])
    except YawtuneError:
        message = f"the CSV and its sidecar {sp} would be one file; give another name"
        raise (YawtuneError(message, param=param, value=path) if param else
               YawtuneError(f"{path}: {message}")) from None
    check_writable(path, param=param)
    check_writable(sp, param=None)  # the sidecar, a FIFO or a device node too, is never replaced
    return path


# -- writer ------------------------------------------------------------------------------
def header_name(column: str) -> str:
    """Header text for a canonical column: firmware name with its unit."""
    name = FIRMWARE_NAMES.get(column, column)
    unit = COLUMNS[column][1] if column in COLUMNS else ""
    return f"{name} [{HEADER_UNITS.get(unit, unit)}]" if unit else name


def write_i8quatplay(log: Log, path: str | Path, dialect: str = "de", *, sidecar: bool = True) -> Path:
    """Write ``log`` as an I8QuatPlay CSV (``de``: ``;`` and decimal comma; ``en``: ``,``
    and point) and, with ``sidecar``, its metadata as ``<name>.yawtune.json``. Floats are written
    in their shortest exact form (``repr``), so reading the file back is exact."""
    check_dialect(dialect)
    path = Path(path)
    delim = ";" if dialect == "de" else ","
    header = delim.join(header_name(c) for c in log.columns)
    # Arrow writes each double in its shortest exact form (like repr), so reading back is
    # exact. Booleans are written as 0/1 (the reader reads numbers only); for the German
    # dialect the point becomes a comma in the numbers only, never inside a text column.
    table = pa.Table.from_pandas(log.data, preserve_index=False)
    text = any(pa.types.is_string(t) or pa.types.is_large_string(t) for t in table.schema.types)
    arrays = []
    for name, col in zip(table.column_names, table.columns, strict=True):
        if pa.types.is_boolean(col.type):
            col = pc.cast(col, pa.int8())
        elif pa.types.is_floating(col.type):
            col = pc.cast(col, pa.float64())  # a float32 keeps its exact value
            if dialect == "de" and text:
                col = pc.replace_substring(pc.cast(col, pa.string()), ".", ",")
        elif pa.types.is_string(col.type) or pa.types.is_large_string(col.type):
            bad = pc.any(pc.match_substring_regex(col, f"[{re.escape(delim)}\"\r\n]")).as_py()
            if bad:
                raise YawtuneError(f"{path}: column {name!r} has text with {delim!r}, a quote or a line break, "
                                   "which this CSV layout cannot hold")
        arrays.append(col)
    buf = io.BytesIO()
    pa_csv.write_csv(pa.table(arrays, names=table.column_names), buf,
                     pa_csv.WriteOptions(include_header=False, delimiter=delim, quoting_style="none"))
    body = buf.getvalue()
    if dialect == "de" and not text:
        body = body.replace(b".", b",")  # numbers only: one pass over the bytes
    write_atomic(path, (header + "\n").encode("utf-8") + body)
    if sidecar:
        meta = {k: v for k, v in log.meta.items() if k not in ("first_line", "dialect", "warnings", "columns")}
        sp = sidecar_path(path)
        if meta:
            write_atomic(sp, json.dumps({"format": "yawtune-sidecar", **meta}, indent=2, default=json_default) + "\n")
        elif sp.exists() and _is_own_sidecar(sp):
            sp.unlink()  # a sidecar of an earlier log would otherwise be read with this one
        old = old_sidecar_path(path)
        if old != path and old.is_file() and _is_own_sidecar(old):
            old.unlink()  # an old-name sidecar of an earlier log: superseded
    return path


def _is_own_sidecar(p: Path) -> bool:
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and data.get("format") == "yawtune-sidecar"


DIALECTS = ("de", "en")


def check_dialect(dialect: str) -> str:
    """``dialect`` if it is one this CSV layout has: ``de`` (``;`` and decimal comma) or
    ``en`` (``,`` and point). The CLI calls it before emulating, the writer before writing."""
    if dialect not in DIALECTS:
        # names the CLI flag: tests/test_i8quatplay.py pins this message on the library call
        raise YawtuneError(f"--dialect {dialect!r}: choose de (';' and decimal comma) or en (',' and point)")
    return dialect
