"""``yawtune columns``: how each column of a file would be read."""

from typing import Annotated

import typer
from rich.markup import escape

from .common import InstanceOpt, LogArg, MappingOpt, RateOpt, _listing, _print_table, app, emit, say


@app.command()
def columns(
    log_path: LogArg,
    mapping: MappingOpt = None,
    rate: RateOpt = None,
    instance: InstanceOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Show how each column of a file would be read (name, unit, scale).

    Example: yawtune columns export.csv --mapping map.toml
    """
    from ..io.columns import describe

    emit(describe(log_path, mapping=mapping, rate=rate, instance=instance), as_json, _render_columns)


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
    for line in info.get("notes", []):
        say(line)
