"""`yawtune columns`: how a file would be read, column by column."""

from __future__ import annotations

from pathlib import Path

from ..errors import YawtuneError
from ..log import COLUMNS


def describe(path: str | Path, mapping=None, rate: float | None = None, instance: int | None = None) -> dict:
    """A JSON-able description: format, each column's source → canonical name, unit,
    scale and how it was recognised, and notes on what is missing. A pipe is read once
    (see :func:`yawtune.io.readable_file`)."""
    from . import _named_as, readable_file

    path = Path(path)
    with readable_file(path) as readable:
        try:
            out = _describe(readable, mapping, rate, instance)
        except YawtuneError as exc:
            raise (exc if readable == path else _named_as(exc, readable, path)) from None
    out["file"] = str(path)
    return out


def _describe(path: Path, mapping, rate, instance=None) -> dict:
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

    plan = plan_read(path, mapping, rate)
    cols = [{"index": c.index, "source": c.source, "name": c.name if c.how not in ("framing",) else "",
             "unit": c.unit, "scale": c.scale, "how": c.how} for c in plan.columns]
    found = {c.name for c in plan.columns if c.how not in ("framing", "ignored", "extra")}
    notes = []
    header = f"header at line {plan.header_line}" if plan.header_line else "no header row"
    fmt = f"I8QuatPlay CSV, {plan.dialect}, {header}, data from line {plan.first_data_line}"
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
    extra = [c.source for c in plan.columns if c.how == "extra"]
    if extra:
        notes.append(f"kept as extra columns (not used by the filters): {', '.join(extra)}")
    known = [c for c in COLUMNS if c in found]
    return {"file": str(path), "format": fmt, "columns": cols, "canonical": known, "notes": notes}
