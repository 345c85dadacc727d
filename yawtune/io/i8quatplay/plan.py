"""How a file is read, decided before reading it: the delimiter and decimal mark sniffed,
the header matched against the aliases or a mapping, each column's unit and scale."""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass, field
from pathlib import Path


from ...errors import YawtuneError, reading
from ...log import COLUMNS
from ..units import unit_factor
from .aliases import ALIASES, UNIT_RE, normalise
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
    first = split_fields(lines[start], delim)
    body = [split_fields(ln, delim) for ln in content[1:20]] or [first]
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
    sample = split_fields(lines[data_start], delim) if data_start < len(lines) else []
    fields = header if header is not None else [f"#{i + 1}" for i in range(len(sample))]
    plan = ReadPlan(path, delim, decimal, header_line=start + 1 if header is not None else None,
                    first_data_line=data_start + 1, rate=rate if rate is not None else mapping.rate,
                    quaternion=mapping.quaternion, truth_meta=mapping.truth_meta())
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
        m = UNIT_RE.match(text)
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
