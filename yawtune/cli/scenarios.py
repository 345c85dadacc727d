"""``yawtune scenarios``: the emulated experiments of the thesis, listed or one in full."""

from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from .common import _listing, _print_table, app, emit, say


@app.command()
def scenarios(
    name: Annotated[
        str | None, typer.Argument(metavar="NAME", help="One scenario, shown in full.", show_default=False)
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
) -> None:
    """List the emulated experiments of the thesis (one scenario per figure).

    Example: yawtune scenarios static_magnet
    """
    from ..emulator import get_scenario, list_scenarios

    if name is not None:
        emit(get_scenario(name).summary(), as_json, _render_scenario)
        return
    emit([s.summary() for s in list_scenarios()], as_json, _render_scenarios)


def _render_scenarios(items: list[dict]) -> None:
    say("Emulated experiments of the thesis. One in full: yawtune scenarios NAME; "
        "write one: yawtune emulate NAME --seed S")
    table = _listing()
    table.add_column("name", no_wrap=True, style="bold")
    table.add_column("figure", no_wrap=True)
    table.add_column("length", justify="right", no_wrap=True)
    table.add_column("what happens")
    for s in items:
        table.add_row(escape(s["name"]), escape(f"{s['figure']}\n{s['section']}"), f"{s['duration']:g} s",
                      escape(s["description"]))
    _print_table(table)


def _render_scenario(s: dict) -> None:
    """One scenario in full: every field, the thesis's reported numbers one per line."""
    table = Table(box=None, show_header=False, pad_edge=False)
    table.add_column("key", no_wrap=True, style="bold")
    table.add_column("value")
    rows = [
        ("name", s["name"]),
        ("figure", f"{s['figure']} (thesis {s['section']})"),
        ("what happens", s["description"]),
        ("duration", f"{s['duration']:g} s (logs/: {s['short_duration']:g} s)"),
        ("preset", s["preset"]),
        ("vehicle", s["vehicle"]),
    ]
    if s.get("control_yaw") is not None:
        rows.append(("yaw control", str(s["control_yaw"])))
    for k, v in s["thesis"].items():
        rows.append((f"thesis: {k.replace('_', ' ')}" if len(rows) else k, str(v)))
    for k, v in rows:
        table.add_row(escape(k), escape(v))
    _print_table(table)
    say(f"write it: yawtune emulate {s['name']} --seed S --out {s['name']}.csv")
