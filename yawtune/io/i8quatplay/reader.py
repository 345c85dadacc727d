"""Reading a file by its plan: the fast regular path (Arrow) and the checked path that
names the line of every bad cell; gaps filled on request."""

from __future__ import annotations

import itertools
import re
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.csv as pa_csv

from ...errors import YawtuneError
from ...log import Log
from .mapping import Mapping
from .plan import NO_HEADER_HINT, ColumnPlan, ReadPlan, check_rate, plan_read, split_fields
from ..timestamps import spread_repeats
from .sidecar import read_sidecar


def read_i8quatplay(path: str | Path, mapping: Mapping | str | Path | None = None,
                    rate: float | None = None, fix_gaps: bool = False, max_gap: int = 10,
                    check_bounds: bool = True, strict_time: bool = False) -> Log:
    """Read an I8QuatPlay CSV export into a :class:`Log` (canonical names and units).

    ``rate`` (Hz) is required when the file has no time column. With ``fix_gaps``,
    runs of up to ``max_gap`` empty or NaN cells are linearly interpolated (reported in
    the log's warnings); longer gaps stay an error. Sensor cells beyond the physical
    bounds (:meth:`Log.check_sensor_bounds`) are refused unless ``check_bounds`` is off
    (for files that hold other data than an IMU's).

    Time stamps that repeat because they were rounded (within one median step) are
    spread evenly between their neighbours, in one warning (:mod:`yawtune.io.timestamps`);
    ``strict_time`` (or ``time = "strict"`` in the mapping's options) refuses them. A cell
    with the other decimal mark, in a file not separated by it, is read and counted in a
    warning (docs/logs.md).
    """
    plan = plan_read(path, mapping, rate)
    path = plan.path
    used = [c for c in plan.columns if c.how not in ("framing", "ignored")]
    if plan.header_line is None and not any(c.canonical for c in used):
        raise YawtuneError(f"{path}: {NO_HEADER_HINT}")
    if not any(c.canonical for c in used):
        found = ", ".join(c.source for c in used) or "none"
        raise YawtuneError(
            f"{path}: no column is recognised (found: {found}); map them with {{mapping}} FILE.toml "
            "(see `yawtune columns`)", also=("mapping",)
        )
    # Every field is named, plus one spare slot: a row with one field more than the
    # header is accepted only when that field is empty (a trailing delimiter); a row
    # with more fields is an error (usecols would silently drop them, and a wrong
    # delimiter or a decimal comma in a ','-separated file would go unnoticed).
    nfields = len(plan.columns)
    skip = {c.index for c in plan.columns if c.how in ("framing", "ignored")}
    first_row = "header" if plan.header_line else "first row"
    mixed = np.zeros(2, dtype=np.int64)  # cells with the other decimal mark, and the row of the first
    columns = _read_regular(path, plan, used, mixed)
    regular = columns is not None  # the columns are rows of one array of the reader's own
    if regular:
        spare = np.zeros(0, dtype=bool)  # every row had the header's number of fields
    else:
        common = dict(sep=plan.delimiter, decimal=plan.decimal, header=None, names=list(range(nfields + 1)),
                      index_col=False, skiprows=plan.first_data_line - 1,
                      skip_blank_lines=False, skipinitialspace=True, engine="c",
                      encoding="utf-8-sig" if _is_utf8(path) else "cp1252", on_bad_lines="error")
        with warnings.catch_warnings():
            # a first row longer than the header: pandas warns; the spare field reports it below
            warnings.simplefilter("ignore", pd.errors.ParserWarning)
            columns, spare = _read_table(path, plan, used, common, nfields, skip, first_row, mixed)
    n = _trim_blank_tail(columns)
    if n == 0:
        raise YawtuneError(f"{path}: the file has a header but no data rows")
    if spare[:n].any():
        line = plan.first_data_line + int(np.flatnonzero(spare[:n])[0])
        raise _too_many_fields(path, plan, line, _count_fields(path, line, plan.delimiter, common['encoding']),
                               int(spare[:n].sum()), first_row)
    data: dict[str, np.ndarray] = {}
    gaps: list[str] = [f"the mapping's column {k!r} matches no column of the file" for k in plan.unused_mapping]
    for c in used:
        values = columns[c.name][:n]
        if values.dtype.kind == "f" and c.scale != 1.0:
            # in place on the reader's array: the columns stay one buffer (the filter's (n, 3) views)
            values = np.multiply(values, c.scale, out=values) if regular else values * c.scale
        if c.canonical and np.isnan(values).any() and fix_gaps:
            values, note = _fill_gaps(values, max_gap, c.source, path, plan.first_data_line, kind=_gap_kind(c.name))
            gaps.append(note)
        data[c.name] = values
    df = pd.DataFrame(data, copy=False)  # the columns as read: a long log is not held twice
    if "t" not in df.columns:
        r = plan.rate
        if r is None:
            raise YawtuneError(f"{path}: no time column; give the sample rate with {{rate}} HZ", also=("rate",))
        df.insert(0, "t", np.arange(len(df)) / check_rate(r))
    elif plan.rate is not None:
        raise YawtuneError(f"{path}: the file has a time column; {{rate}} is only for files without one",
                           also=("rate",))
    if mixed[0]:
        other = "comma" if plan.decimal == "." else "point"
        gaps.append(f"{int(mixed[0])} cell(s) with a decimal {other} in a file of decimal "
                    f"{'points' if plan.decimal == '.' else 'commas'}, first at line "
                    f"{plan.first_data_line + int(mixed[1])}: read as numbers")
    if "t" in df.columns and not (strict_time or plan.time == "strict"):
        t, moved, row = spread_repeats(df["t"].to_numpy(dtype=np.float64))
        if moved:
            df["t"] = t
            gaps.append(f"{moved} repeated time stamp(s) (rounded, within one median step), first at line "
                        f"{plan.first_data_line + row}: spread evenly between their neighbours "
                        "(--strict-time refuses them)")
    if plan.quaternion == "xyzw":
        _scalar_last(df, used, path)
    meta = {"first_line": plan.first_data_line, "dialect": plan.dialect, "warnings": gaps,
            "columns": [c.__dict__ for c in plan.columns]}
    meta.update(read_sidecar(path))
    meta.update(plan.truth_meta)  # the mapping's word on the truth's frame wins over a sidecar's
    log = Log(df, source=str(path), meta=meta)
    return log.check_sensor_bounds() if check_bounds else log


def _scalar_last(df: pd.DataFrame, used: list[ColumnPlan], path: Path) -> None:
    """``quaternion = "xyzw"``: the four truth quaternion columns, in the order the file has
    them, are x, y, z, w (scipy, ROS); renamed in place to scalar first."""
    names = ("truth_qw", "truth_qx", "truth_qy", "truth_qz")
    quat = sorted((c for c in used if c.name in names), key=lambda c: c.index)
    if len(quat) != 4:
        raise YawtuneError(f"{path}: the mapping says quaternion = \"xyzw\", but the file has "
                           f"{len(quat)} of the four columns truth_qw, truth_qx, truth_qy, truth_qz; map all four")
    values = [df[c.name].to_numpy() for c in quat]
    for name, v in zip(("truth_qx", "truth_qy", "truth_qz", "truth_qw"), values, strict=True):
        df[name] = v


# the cells pandas reads as NaN (its default na_values), so that both paths read a file alike
_NA_TEXTS = sorted({"", "#N/A", "#N/A N/A", "#NA", "-1.#IND", "-1.#QNAN", "-NaN", "-nan", "1.#IND", "1.#QNAN", "<NA>",
                    "N/A", "NA", "NULL", "NaN", "None", "n/a", "nan", "null"})


def _read_regular(path: Path, plan: ReadPlan, used: list[ColumnPlan],
                  mixed: np.ndarray | None = None) -> dict[str, np.ndarray] | None:
    """The body of a regular file, the usual case: every row has the header's number of
    fields and every used cell is a number or empty. A plain export (``_numbers``: the
    writer's layout, a sensor's few digits per cell) is parsed in one pass over its bytes,
    block by block, into one float64 row per column of one exactly sized array; any other
    regular file is streamed by pyarrow's CSV reader into such an array (sized from its
    first block). So a long log is never held as text or as a table beside its arrays
    (pandas' reader peaks at about 2.7 × the arrays: benchmarks/bench_import.py), and three
    adjacent columns (gyro_x … gyro_z) are one (n, 3) array for the filter without a copy.
    All parsers round correctly, so every value is the one ``repr()`` wrote. None:
    anything else (a trailing delimiter, a short row, a text cell, a lone CR as line
    break, a cell with the other decimal mark for Arrow), which the checked path reads and
    names. ``mixed`` gets the count of cells with the other decimal mark, and the row of the
    first."""
    try:
        offset = _body_offset(path, plan.first_data_line)
        if offset is None:
            return None
        # the plain layout of an export, parsed in one pass (faster than Arrow and pandas)
        from ._numbers import read_numbers

        col_of_field = np.full(len(plan.columns), -1, dtype=np.int64)
        col_of_field[[c.index for c in used]] = np.arange(len(used))
        table = read_numbers(path, offset, col_of_field, len(used), plan.delimiter, plan.decimal, mixed)
        if table is not None:
            return {c.name: table[i] for i, c in enumerate(used)}
    except OSError:
        return None
    names = [str(i) for i in range(len(plan.columns))]
    wanted = [str(c.index) for c in used]
    block = 1 << 20
    try:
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
                first_row: str, mixed: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Parse the body: the fast all-numeric path, else the checked path that names bad cells."""
    try:
        try:
            # fast path: every used column numeric (the C parser reads repr() floats exactly)
            frame = pd.read_csv(path, dtype={i: (str if i in skip else np.float64) for i in range(nfields + 1)},
                                **common)
            columns = {c.name: frame[c.index].to_numpy(dtype=np.float64) for c in used}
            return columns, frame[nfields].notna().to_numpy()
        except ValueError:
            return _read_checked(path, plan, used, common, mixed)
    except pd.errors.ParserError as exc:
        m = re.search(r"line (\d+), saw (\d+)", str(exc))
        if not m:
            raise YawtuneError(f"{path}: a row has more fields than the {nfields} of the {first_row}; "
                               "check the delimiter") from None
        count = _count_long_lines(path, plan, nfields, common["encoding"])
        raise _too_many_fields(path, plan, int(m.group(1)), int(m.group(2)), count, first_row) from None
    except pd.errors.EmptyDataError:
        raise YawtuneError(f"{path}: the file has a header but no data rows") from None


def _count_fields(path: Path, line: int, delim: str, encoding: str) -> int:
    """Number of fields on (1-based) ``line`` of the file, for messages."""
    with open(path, encoding=encoding, newline="") as fh:
        text = next(itertools.islice(fh, line - 1, None), "")
    return len(split_fields(text.rstrip("\r\n"), delim))


def _too_many_fields(path: Path, plan: ReadPlan, line: int, fields: int, count: int, first_row: str) -> YawtuneError:
    """A line with more fields than the header: in a ','-separated file most likely a decimal
    comma, which splits its cell in two and cannot be read."""
    more = f" ({count} such lines)" if count > 1 else ""
    what = "; check the delimiter" + ("; a decimal comma in a ','-separated file splits its cell in two: export "
                                       "with decimal points or with ';' between the fields" if plan.delimiter == ","
                                       else "")
    return YawtuneError(f"{path}: line {line} has {fields} fields, more than the {len(plan.columns)} of the "
                        f"{first_row}{more}{what}")


def _count_long_lines(path: Path, plan: ReadPlan, nfields: int, encoding: str) -> int:
    """The number of body lines with more fields than the header's (a trailing empty one
    aside), for the message only."""
    import csv

    with open(path, encoding=encoding, newline="") as fh:
        body = itertools.islice(fh, plan.first_data_line - 1, None)
        return sum(len(row) > nfields and any(f.strip() for f in row[nfields:])
                   for row in csv.reader(body, delimiter=plan.delimiter))


def _read_checked(path: Path, plan: ReadPlan, used: list[ColumnPlan],
                  common: dict, mixed: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Slow path: read as text to name the first cell that is not a number. Returns the
    columns and, per row, whether the spare field after the last column is filled."""
    raw = pd.read_csv(path, dtype=str, keep_default_na=False, **common)
    spare = (raw[len(plan.columns)].str.strip() != "").to_numpy()
    out: dict[str, np.ndarray] = {}
    for c in used:
        s = raw[c.index]
        # either decimal mark (unless the comma is the delimiter): the other one is counted below
        text = s.str.replace(",", ".", regex=False) if plan.delimiter != "," else s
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
        if plan.delimiter != ",":
            other = ~np.isnan(values) & s.str.contains("." if plan.decimal == "," else ",", regex=False).to_numpy()
            if other.any():
                first = int(np.flatnonzero(other)[0])
                mixed[1] = first if not mixed[0] else min(int(mixed[1]), first)
                mixed[0] += int(other.sum())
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


#: columns of codes (the firmware's filter mode, the emulator's disturbed flag): a gap is
#: held at the code before it, never a code between two (a mode 1.5 the firmware never has)
_HELD_COLUMNS = ("filter_mode", "truth_disturbed")


def _gap_kind(name: str) -> str:
    return "time" if name == "t" else "held" if name in _HELD_COLUMNS else "interpolated"


def _fill_gaps(values: np.ndarray, max_gap: int, source: str, path: Path, first_line: int,
               kind: str = "interpolated"):
    """``values`` with each interior run of up to ``max_gap`` NaNs filled: ``kind``
    "interpolated" linearly, "held" with the value before the run, "time" on the log's
    step grid (the median step after the sample before the run; a run whose neighbours
    are not that many steps apart is refused: samples are missing there, not cells)."""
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
    if kind == "interpolated":
        values[nan] = np.interp(np.flatnonzero(nan), np.flatnonzero(good), values[good])
        return values, f"--fix-gaps: interpolated {int(nan.sum())} cell(s) in {len(starts)} gap(s) of column {source!r}"
    if kind == "held":
        for s, e in zip(starts, ends, strict=True):
            values[s:e + 1] = values[s - 1]
        return values, (f"--fix-gaps: held the previous value in {int(nan.sum())} cell(s) in {len(starts)} gap(s) "
                        f"of column {source!r}")
    known = values[good]
    step = float(np.median(np.diff(known))) if len(known) > 1 else 0.0
    for s, e in zip(starts, ends, strict=True):
        n = e - s + 1
        if not (step > 0 and abs(values[e + 1] - values[s - 1] - (n + 1) * step) <= 0.5 * step):
            raise YawtuneError(
                f"{path}: column {source!r} (the time) has a gap of {n} empty cell(s) from line {first_line + s} "
                f"that is not {n + 1} steps of {step:g} s between its neighbours: --fix-gaps cannot place the "
                "samples there")
        values[s:e + 1] = values[s - 1] + step * np.arange(1, n + 1)
    return values, (f"--fix-gaps: filled {int(nan.sum())} time cell(s) in {len(starts)} gap(s) of column "
                    f"{source!r} on the {step:g} s step grid")
