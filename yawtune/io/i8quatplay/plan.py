"""How a file is read, decided before reading it: the delimiter and decimal mark sniffed,
the header matched against the aliases or a mapping, each column's unit and scale."""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass, field
from pathlib import Path


from ...errors import YawtuneError, reading
from ...log import COLUMNS
from ..units import UNITS, unit_factor
from .aliases import UNIT_RE, alias_of, normalise
from .mapping import Mapping, load_mapping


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
        return self.name in COLUMNS and not self.duplicate

    @property
    def duplicate(self) -> bool:
        """Planned only to be shown: a later column that reads as one an earlier one gives."""
        return self.how.startswith("duplicate of")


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
    header_lines: list[int] = field(default_factory=list)  # 1-based lines of the header (several: flattened)
    preamble: int = 0            # title or comment lines before the header, skipped
    time: str = "repair"         # "strict": a repeated time stamp is an error, not spread
    quaternion: str = "wxyz"     # the truth quaternion's column order (the mapping's [options])
    truth_meta: dict = field(default_factory=dict)  # the mapping's truth_frame, for the log's meta

    @property
    def dialect(self) -> str:
        d = {",": "comma", ";": "semicolon", "\t": "tab"}[self.delimiter]
        return f"{d}-separated, decimal {'comma' if self.decimal == ',' else 'point'}"


# -- mapping files -----------------------------------------------------------------------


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


def split_fields(line: str, delim: str) -> list[str]:
    return [f.strip() for f in next(csv.reader([line], delimiter=delim, skipinitialspace=True))]


@dataclass
class _Sniffed:
    delimiter: str
    decimal: str
    start: int                 # 0-based index of the first line after the leading comments
    header: list[int]          # 0-based indices of the header's lines (empty: no header)
    data: int                  # 0-based index of the first data line


# at most this many lines above the data are taken for the header without [options] header_lines
_MAX_HEADER_LINES = 3


def _is_number_any(tok: str) -> bool:
    """A number with a decimal point or a decimal comma (which of them the file uses is
    settled by the rows as a whole)."""
    return bool(_NUM_POINT.match(tok) or _NUM_COMMA.match(tok)) or tok.lower() in ("nan", "inf", "-inf", "+inf")


def _is_data_row(fields: list[str], width: int) -> bool:
    """A line of samples: about the data's number of fields (a title line has fewer), at
    least half of its cells numbers (a bad cell is the reader's to name, not a header)."""
    cells = [t for t in fields if t and t not in _FRAMING]
    return len(fields) >= width - 1 and bool(cells) and 2 * sum(_is_number_any(t) for t in cells) >= len(cells)


def _sniff(path: Path, lines: list[str], mapping: Mapping) -> _Sniffed:
    """The delimiter, the decimal mark, and where the header and the data start: title or
    comment lines (a preamble) may come before a header of one to three lines (a group
    line above a component line, a line of units beneath the names)."""
    start = 0
    while start < len(lines) and _is_comment(lines[start]):
        start += 1
    if start >= len(lines):
        raise YawtuneError(f"{path}: no data rows (only comments or blank lines)")
    content = [ln for ln in lines[start:start + 60] if ln.strip()]
    # the rows at the end of the head are data: a preamble's title lines have other fields
    tail = content[-max(1, min(20, len(content) // 2)):]
    if mapping.delimiter:
        delim = mapping.delimiter
    else:
        counts = {d: min(ln.count(d) for ln in tail) for d in (";", "\t", ",")}
        delim = next((d for d in (";", "\t") if counts[d] > 0), ",")
        if counts[delim] == 0:
            raise YawtuneError(
                f"{path}: not a CSV file (no ',', ';' or tab separates the fields of line {start + 1})"
            )
    # the data's fields: the lower median over the lines of numbers (a long row is an error to name)
    widths = sorted(len(f) for f in (split_fields(ln, delim) for ln in content) if _is_data_row(f, 0))
    width = widths[(len(widths) - 1) // 2] if widths else 0
    want = mapping.header_lines
    if mapping.header is False:
        want = 0
    first = start + (want or 0)
    data = next((i for i in range(first, min(len(lines), start + 200))
                 if lines[i].strip() and _is_data_row(split_fields(lines[i], delim), width)), None)
    if want is None and mapping.header and data == start:
        data = start + 1  # header = true: the first line is the header, whatever it holds
    if data is None and want:
        raise YawtuneError(f"{path}: header_lines = {want}, but no line of numbers follows the header's "
                           f"{want} lines (from line {start + 1}); check [options] header_lines")
    if data is None:  # no line of numbers: a header without data (the reader says so)
        data = min(len(lines), start + max(1, want or 0)) if want != 0 else start
    body = [split_fields(ln, delim) for ln in lines[data:data + 20] if ln.strip()]
    if mapping.decimal:
        decimal = mapping.decimal
    else:
        toks = [t for row in body for t in row if t and t not in _FRAMING]
        comma = sum(bool(_NUM_COMMA.match(t)) and "," in t for t in toks)
        point = sum(bool(_NUM_POINT.match(t)) and "." in t for t in toks)
        # the mark of most cells: a stray cell of the other mark is read and counted
        decimal = "," if (delim != "," and comma > point) else "."
    above = [i for i in range(start, data) if lines[i].strip()]
    if want is not None:
        if len(above) < want:
            raise YawtuneError(f"{path}: header_lines = {want}, but only {len(above)} line(s) come before "
                               f"the first line of numbers (line {data + 1}); check [options] header_lines")
        header = above[len(above) - want:] if want else []
    else:
        header = []
        for i in reversed(above):  # the header's lines have about the data's fields; a title has one or two
            if len(header) == _MAX_HEADER_LINES or len(split_fields(lines[i], delim)) < max(2, (width + 1) // 2):
                break
            header.insert(0, i)
    return _Sniffed(delim, decimal, start, header, data)


def _unit_cell(cell: str) -> str | None:
    """The unit a header cell below the names spells (``s``, ``[deg/s]``, ``(µT)``), else None.
    The axis letters are never units, whatever a table of units holds."""
    text = cell.strip()
    if len(text) > 2 and text[0] + text[-1] in ("[]", "()"):
        text = text[1:-1].strip()
    key = text.lower().replace(" ", "")
    if not key or key in ("x", "y", "z", "w", "1") or not any(key in table for table in UNITS.values()):
        return None
    return text


def flatten_header(rows: list[list[str]], width: int) -> list[str]:
    """One name per column from a header of several lines: a group name spans the blank
    cells after it (``IMU Gyroscope;;`` over ``X;Y;Z`` gives ``IMU Gyroscope X`` …), and a
    unit beneath the names (``s``, ``[deg/s]``), in a line of units or in a component line,
    is the column's unit (written ``name [unit]``, as a one-line header spells it)."""
    rows = [r + [""] * (width - len(r)) for r in rows]
    names: list[list[str]] = [[] for _ in range(width)]
    units = [""] * width
    kinds = []  # per line: "names", "units" or "mixed" (a component line: units where a cell is one)
    for k, row in enumerate(rows):
        cells = [c for c in row if c]
        unitlike = sum(_unit_cell(c) is not None for c in cells)
        kinds.append("names" if k == 0 else "units" if cells and 2 * unitlike >= len(cells) else "mixed")
    name_lines = [k for k, kind in enumerate(kinds) if kind != "units"]
    for k, row in enumerate(rows):
        group = ""
        for j, cell in enumerate(row):
            if kinds[k] == "units" or (kinds[k] == "mixed" and _unit_cell(cell) is not None):
                if cell:
                    units[j] = _unit_cell(cell) or cell
                continue
            if k != name_lines[-1]:  # a group line: its names span the blank cells after them
                group = cell or group
                cell = group
            m = UNIT_RE.match(cell)
            if m:
                cell, units[j] = m.group("name").strip(), m.group("unit").strip()
            if cell:
                names[j].append(cell)
    return [" ".join(n) + (f" [{u}]" if u else "") for n, u in zip(names, units, strict=True)]


def _plan_column(path: Path, index: int, text: str, mapping: Mapping,
                 taken: dict[str, tuple[str, int]], keep_duplicates: bool = False) -> ColumnPlan:
    m = UNIT_RE.match(text)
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
    elif alias_of(key) is not None:
        name = alias_of(key)
        if unit:
            scale, how = unit_factor(COLUMNS[name][0], unit, where=where), "header unit"
        else:
            scale, how = 1.0, "assumed unit"
    else:
        return ColumnPlan(index, text, key or f"col{index + 1}", unit, 1.0, "extra")
    if name in taken:
        first, at = taken[name]
        if keep_duplicates:
            return ColumnPlan(index, text, key or f"col{index + 1}", unit, 1.0, f"duplicate of #{at + 1} ({name})")
        raise YawtuneError(
            f"{path}: columns {first!r} and {text!r} both read as {name!r}; "
            f"map one of them to \"ignore\" in a mapping file (e.g. \"#{index + 1}\" = \"ignore\"; "
            f"they are #{at + 1} and #{index + 1})"
        )
    taken[name] = (text, index)
    return ColumnPlan(index, text, name, unit or COLUMNS[name][1], scale, how)


def plan_read(path: str | Path, mapping: Mapping | str | Path | None = None,
              rate: float | None = None, *, duplicates: str = "error") -> ReadPlan:
    """Work out how a file would be read, without reading its body. Two columns that read as
    one canonical column (the three IMUs of one rig) are an error, unless ``duplicates`` is
    ``"keep"``: then the later ones are planned as ``how = "duplicate of #N"`` (what
    ``yawtune columns`` shows, and its template maps to "ignore")."""
    path = Path(path)
    mapping = mapping if isinstance(mapping, Mapping) else (load_mapping(mapping) if mapping else Mapping())
    if rate is not None:
        check_rate(rate)
    lines = _read_head(path)
    sniffed = _sniff(path, lines, mapping)
    delim, data_start = sniffed.delimiter, sniffed.data
    sample = split_fields(lines[data_start], delim) if data_start < len(lines) else []
    rows = [split_fields(lines[i], delim) for i in sniffed.header]
    if len(rows) > 1:
        fields = flatten_header(rows, max(len(r) for r in rows))
    elif rows:
        fields = rows[0]
    else:
        fields = [f"#{i + 1}" for i in range(len(sample))]
    header = fields if rows else None
    plan = ReadPlan(path, delim, sniffed.decimal, header_line=sniffed.header[0] + 1 if rows else None,
                    first_data_line=data_start + 1, rate=rate if rate is not None else mapping.rate,
                    header_lines=[i + 1 for i in sniffed.header],
                    preamble=sum(1 for ln in lines[:sniffed.header[0] if rows else data_start] if ln.strip()),
                    time=mapping.time, quaternion=mapping.quaternion, truth_meta=mapping.truth_meta())
    _check_positions(path, mapping, len(fields))
    taken: dict[str, tuple[str, int]] = {}
    for i, text in enumerate(fields):
        val = sample[i] if i < len(sample) else ""
        if text in _FRAMING or (val in _FRAMING and (i == 0 or i == len(fields) - 1)):
            plan.columns.append(ColumnPlan(i, text if header is not None else val, "", "", 1.0, "framing"))
            continue
        plan.columns.append(_plan_column(path, i, text, mapping, taken, duplicates == "keep"))
    # a mapping entry that matches nothing is most likely a typo: say so (not an error, as
    # one mapping may serve several variants of an export)
    def keys(i: int, text: str) -> set[str]:
        m = UNIT_RE.match(text)
        return {f"#{i + 1}", normalise(m.group("name") if m else text), normalise(text)}

    matched = set().union(*(keys(i, text) for i, text in enumerate(fields))) if fields else set()
    plan.unused_mapping = [k for k in mapping.columns if k not in matched]
    # extra columns keep their (normalised) names; two of the same name must not collide
    names = {c.name for c in plan.columns if c.how not in ("framing", "extra", "ignored") and not c.duplicate}
    for c in plan.columns:
        if c.how in ("extra", "ignored") or c.duplicate:
            if header is None:
                c.name = f"col{c.index + 1}"
            base, k = c.name, 2
            while c.name in names:
                c.name, k = f"{base}_{k}", k + 1
            names.add(c.name)
    return plan


def check_rate(rate) -> float:
    """A sample rate given by the user: a positive, finite number of Hz."""
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not (rate > 0 and math.isfinite(rate)):
        raise YawtuneError("the sample rate must be a positive number of Hz", param="rate", value=repr(rate))
    return float(rate)


def _check_positions(path: Path, mapping: Mapping, nfields: int) -> None:
    """A mapping's ``#N`` beyond the file's last column names nothing: refused, as a typo in
    a position would otherwise drop the column it meant."""
    beyond = sorted(int(k[1:]) for k in mapping.columns if re.fullmatch(r"#\d+", k) and not
                    1 <= int(k[1:]) <= nfields)
    if beyond:
        raise YawtuneError(f"{path}: the mapping names column #{beyond[0]}, but the file has {nfields} column(s) "
                           f"(#1 … #{nfields}); check the mapping's [columns] (`yawtune columns` shows the positions)")


NO_HEADER_HINT = ("no header row; name the columns by position in a mapping file "
                  "([columns] \"#1\" = \"t\", …; `yawtune columns` shows the positions) and pass it with --mapping")
