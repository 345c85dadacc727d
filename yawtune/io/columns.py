"""`yawtune columns`: how a file would be read, column by column."""

from __future__ import annotations

from pathlib import Path

from ..errors import YawtuneError
from ..log import COLUMNS


def describe(path: str | Path, mapping=None, rate: float | None = None, instance: int | None = None,
             strict_time: bool = False, flag_of=None) -> dict:
    """A JSON-able description: format, the header's lines (several: the names flattened),
    each column's source → canonical name, unit, scale and how it was recognised, what
    reading the rows repaired, and notes on what is missing. A pipe is read once (see
    :func:`yawtune.io.readable_file`). ``flag_of`` names an option in the line that
    refuses the rows (the CLI's flags; see :meth:`YawtuneError.render`)."""
    from . import _named_as, readable_file

    path = Path(path)
    with readable_file(path) as readable:
        try:
            out = _describe(readable, mapping, rate, instance, strict_time, flag_of)
        except YawtuneError as exc:
            raise (exc if readable == path else _named_as(exc, readable, path)) from None
    out["file"] = str(path)
    return out


def _describe(path: Path, mapping, rate, instance=None, strict_time: bool = False, flag_of=None) -> dict:
    from . import is_ulog

    ulog = path.suffix.lower() not in (".hdf5", ".h5") and is_ulog(path)
    if ulog or instance is not None:
        from . import _load
        from .ulog import describe_ulog

        if not ulog or mapping or rate:
            _load(path, mapping=mapping, rate=rate, fix_gaps=False, instance=instance)  # its one-line refusal
        return describe_ulog(path, instance=instance)
    if path.suffix.lower() in (".hdf5", ".h5"):
        from .broad import describe_broad

        return describe_broad(path)
    from .i8quatplay import plan_read

    plan = plan_read(path, mapping, rate, duplicates="keep")
    cols = [{"index": c.index, "source": c.source, "name": c.name if c.how not in ("framing",) else "",
             "unit": c.unit, "scale": c.scale, "how": c.how} for c in plan.columns]
    found = {c.name for c in plan.columns if c.how not in ("framing", "ignored", "extra") and not c.duplicate}
    notes = []
    lines = plan.header_lines
    header = ("no header row" if not lines else f"header at line {lines[0]}" if len(lines) == 1
              else f"header of {len(lines)} lines ({lines[0]}–{lines[-1]}), names flattened")
    preamble = f", {plan.preamble} line(s) of preamble skipped" if plan.preamble else ""
    fmt = f"I8QuatPlay CSV, {plan.dialect}, {header}{preamble}, data from line {plan.first_data_line}"
    for k in plan.unused_mapping:
        notes.append(f"the mapping's column {k!r} matches no column of the file")
    if plan.header_line is None and not found:
        from .i8quatplay import NO_HEADER_HINT

        notes.append(NO_HEADER_HINT)
    if "t" not in found:
        notes.append("no time column: pass --rate HZ" + (f" (given: {plan.rate:g} Hz)" if plan.rate else ""))
    need = {"replay": ["gyro_z", "mag_x", "mag_y", "mag_z"]}
    missing = [c for c in need["replay"] if c not in found]
    if missing:
        notes.append(f"replay needs {', '.join(missing)}: map them with --mapping FILE.toml")
    if not ({"roll", "pitch"} <= found) and not ({"acc_x", "acc_y", "acc_z"} <= found):
        notes.append("no roll/pitch or accelerometer columns: the heading is computed as if level")
    twins = [f"#{c.index + 1}" for c in plan.columns if c.duplicate]
    if twins:
        notes.append(f"{', '.join(twins)} read as a column an earlier one gives (several sensors?): choose by "
                     "position in a mapping (--write-mapping writes one that keeps the first)")
    extra = [c.source for c in plan.columns if c.how == "extra"]
    if extra:
        notes.append(f"kept as extra columns (not used by the filters): {', '.join(extra)}")
    known = [c for c in COLUMNS if c in found]
    return {"file": str(path), "format": fmt, "header_lines": lines, "preamble": plan.preamble, "columns": cols,
            "canonical": known, "repairs": _repairs(path, mapping, rate, strict_time, flag_of), "notes": notes}


def _repairs(path: Path, mapping, rate, strict_time: bool, flag_of) -> list[str]:
    """What reading the rows repaired or would refuse (time stamps spread, cells of the
    other decimal mark, gaps): the log's warnings, or the one line that refuses it."""
    from .i8quatplay import read_i8quatplay

    try:
        log = read_i8quatplay(path, mapping, rate, strict_time=strict_time)
    except YawtuneError as exc:
        return [f"the rows cannot be read as they are: {exc.render(flag_of)}"]
    return [w for w in log.meta["warnings"] if "matches no column" not in w]  # (those are notes already)


def write_mapping_template(path: str | Path, out: str | Path, *, mapping=None, rate: float | None = None,
                           strict_time: bool = False) -> Path:
    """Write the mapping template of what the reader recognises in ``path`` (see
    :func:`yawtune.io.i8quatplay.template.mapping_template`) to ``out``; the caller has
    checked ``out`` (:func:`yawtune.fileio.check_outputs`: never an input)."""
    from ..fileio import write_atomic
    from . import _named_as, readable_file

    path = Path(path)
    if path.suffix.lower() in (".hdf5", ".h5"):
        raise YawtuneError(f"{path}: a BROAD .hdf5 file needs no mapping; {{write_mapping}} is for CSV exports",
                           also=("write_mapping",))
    from .i8quatplay import plan_read
    from .i8quatplay.template import mapping_template

    with readable_file(path) as readable:
        try:
            plan = plan_read(readable, mapping, rate, duplicates="keep")
        except YawtuneError as exc:
            raise (exc if readable == path else _named_as(exc, readable, path)) from None
    plan.path = path
    if strict_time:
        plan.time = "strict"
    return write_atomic(out, mapping_template(plan), param="write_mapping")
