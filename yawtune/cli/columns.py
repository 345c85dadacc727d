"""``yawtune columns``: how each column of a file would be read."""

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from .common import (InstanceOpt, LogArg, MappingOpt, RateOpt, StrictTimeOpt, _check_outputs, _listing, _print_table,
                     app, emit, flag_of, say)


@app.command()
def columns(
    log_path: LogArg,
    mapping: MappingOpt = None,
    rate: RateOpt = None,
    instance: InstanceOpt = None,
    strict_time: StrictTimeOpt = False,
    write_mapping: Annotated[
        Path | None,
        typer.Option("--write-mapping", metavar="FILE",
                     help="Write a mapping TOML of what was recognised, unmapped columns as comments to fill in."),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Show how each column of a file would be read (header lines, name, unit, scale, repairs).

    Example: yawtune columns export.csv --mapping map.toml
    """
    from ..io.columns import describe, write_mapping_template

    _check_outputs({"write_mapping": write_mapping}, [log_path, mapping])
    info = describe(log_path, mapping=mapping, rate=rate, instance=instance, strict_time=strict_time,
                    flag_of=flag_of)
    if write_mapping:
        info["mapping_written"] = str(write_mapping_template(log_path, write_mapping, mapping=mapping, rate=rate,
                                                            strict_time=strict_time))
    emit(info, as_json, _render_columns)


def _render_columns(info: dict) -> None:
    say(f"{info['file']}: {info['format']}")
    table = _listing()
    for c in ("#", "source", "read as", "unit", "scale", "how"):
        table.add_column(c, no_wrap=c != "how")
    for c in info["columns"]:
        table.add_row(
            *[
                escape(x)
                for x in (
                    str(c["index"] + 1),
                    c["source"],
                    c["name"] or "–",
                    c["unit"] or "–",
                    f"{c['scale']:g}",
                    c["how"],
                )
            ]
        )
    _print_table(table)
    for line in info.get("repairs", []):
        say(f"repaired: {line}" if not line.startswith("the rows cannot") else line)
    for line in info.get("notes", []):
        say(line)
    if info.get("mapping_written"):
        say(f"wrote {info['mapping_written']} (fill in the commented columns, then pass it with --mapping)")
