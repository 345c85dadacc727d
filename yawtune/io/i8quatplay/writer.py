"""The writer: the reader's layout with firmware names and units in the header, every
float in its shortest exact form, so write → read round-trips bit for bit."""

from __future__ import annotations

import io
import json
import re
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pa_csv

from ...errors import YawtuneError
from ...fileio import json_default, old_sidecar_path, sidecar_path, write_atomic
from ...log import COLUMNS, Log
from .aliases import FIRMWARE_NAMES, HEADER_UNITS
from .sidecar import is_own_sidecar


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
        elif sp.exists() and is_own_sidecar(sp):
            sp.unlink()  # a sidecar of an earlier log would otherwise be read with this one
        old = old_sidecar_path(path)
        if old != path and old.is_file() and is_own_sidecar(old):
            old.unlink()  # an old-name sidecar of an earlier log: superseded
    return path



DIALECTS = ("de", "en")


def check_dialect(dialect: str) -> str:
    """``dialect`` if it is one this CSV layout has: ``de`` (``;`` and decimal comma) or
    ``en`` (``,`` and point). The CLI calls it before emulating, the writer before writing."""
    if dialect not in DIALECTS:
        raise YawtuneError("choose de (';' and decimal comma) or en (',' and point)", param="dialect",
                           value=repr(dialect))
    return dialect
