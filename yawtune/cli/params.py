"""``yawtune params`` and ``params export``: the parameter catalogue, presets, firmware #defines (issues 12, 9)."""

import sys
from pathlib import Path
from typing import Annotated

import typer

from ..errors import YawtuneError
from .common import app, console, emit, say


# its help: params_show's docstring; `params` alone lists, `params export FILE` exports
params_app = typer.Typer(invoke_without_command=True, subcommand_metavar="[export FILE]")
app.add_typer(params_app, name="params")


@params_app.callback()
def params_show(
    ctx: typer.Context,
    preset: Annotated[
        str | None,
        typer.Option("--preset", "-p", metavar="NAME", help="A thesis preset (tab3…tab6): show its values."),
    ] = None,
    params: Annotated[
        Path | None, typer.Option("--params", metavar="FILE", help="A parameter TOML: show its values.")
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", metavar="FILE",
                     help="Write the set (the preset, the file's or the defaults) as an annotated TOML to edit."),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
) -> None:
    """The filter's parameters: unit, default, valid values, meaning, thesis section.

    --preset NAME or --params FILE shows a set's values beside the defaults.

    --out FILE writes the set as a TOML to edit; replay --params FILE reads it.

    For the firmware: yawtune params export FILE --format c (a yaw_filter.h).

    Example: yawtune params --preset tab6 --out mine.toml
    """
    if ctx.invoked_subcommand is not None:
        if preset or params or out or as_json:
            raise YawtuneError(f"--preset, --params, --out and --json go with `yawtune params` alone; "
                               f"see yawtune params {ctx.invoked_subcommand} --help")
        return
    from ..fileio import check_outputs, write_atomic
    from ..filters.params import PARAMETERS, PRESET_SOURCES, SECONDS_PARAMETERS, FilterParams

    if preset and params:
        raise YawtuneError("give either --preset or --params, not both")
    check_outputs({"out": out}, [params])
    chosen = FilterParams.preset(preset) if preset else FilterParams.from_toml(params) if params else None
    if out is not None:
        write_atomic(out, (chosen or FilterParams(name="defaults")).to_toml(annotated=True), param="out")
    default = FilterParams()
    # both timings' units: "unit" is the default (samples) one, "unit_seconds" that of a set in
    # seconds; a chosen set's values are in its own timing (and its valid ranges are that timing's)
    in_seconds = default.in_seconds()  # the defaults as a set in seconds (their 100 Hz meaning)
    rows = [{"name": k, "unit": spec.unit, "unit_seconds": SECONDS_PARAMETERS[k].unit, "default": getattr(default, k),
             "default_seconds": getattr(in_seconds, k), "valid": spec.valid,
             "valid_seconds": SECONDS_PARAMETERS[k].valid, "meaning": spec.meaning,
             "section": spec.section}
            | ({} if chosen is None else {"value": getattr(chosen, k)}) for k, spec in PARAMETERS.items()]
    obj = {"set": None if chosen is None else chosen.name,
           "timing": None if chosen is None else chosen.timing, "parameters": rows,
           "presets": [{"name": k, "source": v} for k, v in PRESET_SOURCES.items()]}
    if out is not None:
        obj["written"] = str(out)
    emit(obj, as_json, lambda o: _render_params(o, None if chosen is None else PRESET_SOURCES.get(chosen.name)))


def _value_text(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return f"{v:g}" if isinstance(v, float) else str(v)


def _render_params(obj: dict, source: str | None) -> None:
    """One line per parameter (name, unit, values, valid), its meaning wrapped beneath it."""
    import textwrap

    from rich.cells import cell_len

    rows = obj["parameters"]
    chosen = obj["set"]
    seconds = obj.get("timing") == "seconds"
    # the listing: the unit of the default (samples) timing, then, where it differs, that of
    # timing = seconds; a set: the unit of its own timing (80 columns hold one more column only)
    if chosen:
        heads = ["name", "unit", "default", chosen, "valid"]
        cells = [[r["name"], r["unit_seconds"] if seconds else r["unit"],
                  _value_text(r["default_seconds"] if seconds else r["default"]),
                  _value_text(r["value"]), r["valid_seconds"] if seconds else r["valid"]] for r in rows]
    else:
        heads = ["name", "unit", "in seconds", "default", "valid"]
        cells = [[r["name"], r["unit"], r["unit_seconds"] if r["unit_seconds"] != r["unit"] else "",
                  _value_text(r["default"]), r["valid"]] for r in rows]
    widths = [max(cell_len(x) for x in col) for col in zip(heads, *cells, strict=True)]

    def line(parts: list[str]) -> str:
        return "   ".join(p + " " * (w - cell_len(p)) for p, w in zip(parts, widths, strict=True)).rstrip()

    width = max(40, console.width)
    text = [line(heads), "─" * min(width, cell_len(line(heads)) + 8)]
    for r, c in zip(rows, cells, strict=True):
        text.append(line(c))
        meaning = f"{r['meaning']} ({'yawtune' if r['section'] == 'yawtune' else r['section']})"
        text += textwrap.wrap(meaning, width=width, initial_indent="    ", subsequent_indent="    ",
                              break_long_words=False, break_on_hyphens=False)
    console.file.write("".join(t + "\n" for t in text))
    console.file.flush()
    if chosen and source:
        say(f"{chosen}: {source}")
    if seconds:
        say(f"{chosen} is in seconds (timing = seconds, and so are the defaults beside it): converted for each "
            "log's sample rate, period and mean_size rounded to samples, the thresholds per period.")
    say("per period: accumulated over one filter period (`period` samples); in seconds: with timing = seconds "
        "(converted for each log's rate; at 100 Hz the same filter); (yawtune): not in the thesis. "
        "Presets: " + ", ".join(p["name"] for p in obj["presets"]) + " (--preset NAME). "
        "For the firmware: yawtune params export FILE.")
    if obj.get("written"):
        import shlex

        say(f"wrote {obj['written']}; edit it, then: yawtune replay LOG --params {shlex.quote(obj['written'])}")


@params_app.command("export")
def params_export(
    source: Annotated[
        Path, typer.Argument(metavar="FILE", help="Parameter TOML (from optimise, study export or params --out).",
                             show_default=False),
    ],
    fmt: Annotated[
        str, typer.Option("--format", "-F", metavar="FORMAT", help="c: the #defines of yaw_filter.h; toml.")
    ] = "c",
    out: Annotated[
        Path | None, typer.Option("--out", "-o", metavar="FILE", help="File to write (default: standard output).")
    ] = None,
    sample_time: Annotated[
        int, typer.Option("--sample-time", metavar="MS", help="c: the firmware's SAMPLE_TIME in ms.")
    ] = 10,
) -> None:
    """Write a tuned parameter set for the firmware: the #defines of yaw_filter.h.

    Units are in the comments; the period and the mean size are in samples.

    Example: yawtune params export reports/mine.toml --format c --out yaw_filter.h
    """
    from ..fileio import check_outputs, write_atomic
    from ..filters.params import FilterParams

    formats = ("c", "toml")
    if fmt not in formats:
        raise YawtuneError(f"choose one of {', '.join(formats)}", param="format", value=repr(fmt))
    if sample_time < 1:
        raise YawtuneError("give the firmware's sample time in ms, at least 1", param="sample_time",
                           value=sample_time)
    check_outputs({"out": out}, [source])
    p = FilterParams.from_toml(source)
    try:
        text = p.to_c_header(sample_time) if fmt == "c" else p.to_toml(annotated=True)
    except YawtuneError as exc:  # a value the firmware's C types cannot hold: name the file it came from
        raise exc if exc.param else YawtuneError(f"{source}: {exc}") from None
    if out is None:
        sys.stdout.write(text)
        return
    write_atomic(out, text, param="out")
    say(f"wrote {out}: parameter set {p.name!r} from {source} as {'C #defines' if fmt == 'c' else 'TOML'}")
