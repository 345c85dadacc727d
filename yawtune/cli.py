"""The ``yawtune`` command line: parse options, call the library, render results.

Every command lives here as a thin function; the work is done in the library
modules. Bad input raises :class:`~yawtune.errors.YawtuneError`, shown as one line on
stderr with exit status 2.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer
from rich import box
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from . import __version__
from .errors import Interrupted, YawtuneError



def _help_without_type_names() -> None:
    """Help that a person reads: typer's rich help prints a type column (``<bool>`` beside a
    flag that takes no value, ``<list[Path]>`` beside an argument). Flags get no value column;
    an argument is shown by its name (its metavar, e.g. ``LOG``) only; every option that takes
    a value has a metavar (``FILE``, ``N``, ``NAME``), which typer shows instead of its type. The
    usage line writes arguments as man pages do (``LOG``, ``[NAME]``, ``[LOGS]...``)."""
    from typer.core import TyperArgument, TyperOption

    if getattr(TyperOption, "_yawtune_plain", False):
        return
    typed = TyperOption.display_type_rich

    def option_type(self, ctx):
        return None if (self.is_flag or self.count) else typed(self, ctx)

    def usage_name(self) -> str:
        # the usage line of man pages: LOG required, [NAME] optional, LOGS... repeatable
        # (typer writes {LOG} for a required argument)
        name = self.display_name_raw if self.required else f"[{self.display_name_raw}]"
        return name + ("..." if self.nargs != 1 else "")

    TyperOption.display_type_rich = option_type
    TyperArgument.display_type_rich = lambda self, ctx: None
    TyperArgument._usage_display_name = usage_name
    TyperOption._yawtune_plain = True


_help_without_type_names()

app = typer.Typer(
    name="yawtune",
    help="Replay, score, tune and emulate the AQopter18 magnetic yaw-drift compensation filter.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=True,
)
console = Console()
err_console = Console(stderr=True)


def fail(message: str) -> None:
    """Print a one-line error and exit with status 2."""
    err_console.print(f"yawtune: error: {message}", markup=False, highlight=False, soft_wrap=True)
    raise typer.Exit(2)


def print_json(obj) -> None:
    """``obj`` as strict JSON on stdout (results through their ``to_json()``)."""
    from .fileio import dumps

    sys.stdout.write(dumps(obj) + "\n")


def emit(obj, as_json: bool, render: Callable[[Any], None]) -> None:
    """The one "table or JSON" of every command: ``--json`` prints ``obj`` as JSON (a
    result through its ``to_json()``), otherwise ``render(obj)`` draws it."""
    if as_json:
        print_json(obj)
    else:
        render(obj)


def version_callback(value: bool) -> None:
    if value:
        console.print(f"yawtune {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", callback=version_callback, is_eager=True, help="Show the version and exit.")
    ] = False,
) -> None:
    """Replay, score, tune and emulate the AQopter18 magnetic yaw-drift compensation filter."""


# ---- commands: each parses, calls the library, renders ------------------------------------
# (command functions are added below; keep each one thin)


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
    from .emulator import get_scenario, list_scenarios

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


@app.command()
def emulate(
    name: Annotated[
        str | None,
        typer.Argument(metavar="NAME", help="Scenario (see `yawtune scenarios`).", show_default=False),
    ] = None,
    seed: Annotated[
        int,
        typer.Option("--seed", metavar="N", help="Random seed: the same seed gives the same file."),
    ] = 0,
    duration: Annotated[
        float | None,
        typer.Option(
            "--duration", metavar="S", help="Seconds (default: the scenario's own, as in the thesis).",
        )
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out", "-o", metavar="FILE", help="CSV to write (default: NAME.csv); the JSON sidecar goes beside it.",
        ),
    ] = None,
    dialect: Annotated[
        str, typer.Option("--dialect", metavar="de|en", help="de: ';' and decimal comma; en: ',' and decimal point.")
    ] = "de",
    all_dir: Annotated[
        Path | None,
        typer.Option(
            "--all", metavar="DIR", help="Write every scenario into this directory (the short durations of logs/).",
        ),
    ] = None,
    full: Annotated[bool, typer.Option("--full", help="With --all: each scenario's full thesis duration.")] = False,
) -> None:
    """Emulate an experiment of the thesis: an I8QuatPlay CSV with ground truth and a sidecar.

    Example: yawtune emulate quad_tools --seed 7 --out quad_tools.csv
    """
    from .emulator import get_scenario, write_all, write_log
    from .emulator import emulate as run_emulation
    from .io.i8quatplay import check_dialect

    check_dialect(dialect)
    if all_dir is not None:
        if name is not None or out is not None or duration is not None:
            raise YawtuneError(
                "--all DIR writes every scenario with its own duration; give no NAME, --out or --duration"
            )
        paths = write_all(all_dir, seed=seed, dialect=dialect, short=not full)
        say(f"wrote {len(paths)} logs (CSV + JSON sidecar) to {all_dir}")
        return
    if full:
        raise YawtuneError("--full goes with --all DIR; for one scenario use --duration")
    if name is None:
        raise YawtuneError("give a scenario NAME (see `yawtune scenarios`) or --all DIR")
    sc = get_scenario(name)
    out = out if out is not None else Path(f"{name}.csv")
    if out.is_dir():
        raise YawtuneError(f"--out {out}: is a directory; give a file name such as {out / (name + '.csv')}")
    from .io.i8quatplay import check_log_output, sidecar_path

    check_log_output(out, param="out")
    log = run_emulation(name, seed=seed, duration=duration)
    path = write_log(log, out, dialect=dialect)
    say(f"wrote {path} and {sidecar_path(path).name}: {sc.name} ({sc.figure}, {sc.section}), "
        f"seed {seed}, {len(log) / log.rate:g} s, {len(log)} samples")


def _fmt(v, digits: int = 3) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)


def say(text: str, *, err: bool = False) -> None:
    """Plain text (no markup), each line wrapped at word boundaries to the terminal width with
    a hanging indent: every line a person reads fits an 80-column terminal. Words stay
    whole: a path longer than the terminal gets a line of its own rather than being cut."""
    import textwrap

    con = err_console if err else console
    width = max(40, con.width)
    lines = []
    for line in text.splitlines() or [""]:
        indent = " " * (len(line) - len(line.lstrip(" ")))
        lines += textwrap.wrap(line, width=width, subsequent_indent=indent + "  ",
                               break_long_words=False, break_on_hyphens=False) or [""]
    con.file.write("".join(x + "\n" for x in lines))
    con.file.flush()


def say_command(intro: str, words: list[str]) -> None:
    """``intro`` and then a command that can be pasted into a shell: on its own line, broken
    where it is wider than the terminal with `` \\`` continuations (a line that rich wrapped
    would run the first half when pasted)."""
    import shlex

    say(intro)
    width = max(40, console.width)
    lines, line = [], "  "
    for w in (shlex.quote(w) for w in words):
        if line.strip() and len(line) + 1 + len(w) + 2 > width:
            lines.append(line + " \\")
            line = "    " + w
        else:
            line = f"{line} {w}" if line.strip() else line + w
    lines.append(line)
    console.file.write("".join(x + "\n" for x in lines))
    console.file.flush()


def _print_trimmed(con: Console, renderable, **kw) -> None:
    """``con.print(renderable)`` without the blanks rich pads each line with up to the
    table's (or the console's) width."""
    with con.capture() as cap:
        con.print(renderable, **kw)
    text = cap.get()
    con.file.write("".join(line.rstrip() + "\n" for line in text.splitlines()))
    con.file.flush()


def _listing(**kw) -> Table:
    """A table without vertical rules (a header and its underline): the style of the
    listings (scenarios, columns, params, studies), which need every column they can get."""
    return Table(box=box.SIMPLE_HEAD, show_edge=False, pad_edge=False, padding=(0, 1, 0, 0), **kw)


def _print_table(table: Table, *, natural: bool = False) -> None:
    """Print ``table`` to fit the terminal (80 columns when the output is piped): cells wrap at
    word boundaries and, only where a word is longer than its column, fold, so nothing is cut
    short with "…". ``natural``: at least the table's natural width (``replay --wide``, for a
    wide terminal or a pager)."""
    import io

    from rich.cells import cell_len

    for col in table.columns:
        if col.overflow == "ellipsis":
            col.overflow = "fold"
    if not natural:
        _print_trimmed(console, table)
        return
    probe = Console(width=10_000, file=io.StringIO(), color_system=None)
    probe.print(table)
    widest = max((cell_len(line.rstrip()) for line in probe.file.getvalue().splitlines()), default=0)
    # Console.print(width=…) cannot go beyond the console's own width
    wide = console if widest <= console.width else Console(
        width=widest,
        file=console.file,
        color_system=console.color_system,
        force_terminal=console.is_terminal,
        no_color=console.no_color,
    )
    _print_trimmed(wide, table)


def _check_outputs(outputs: dict[str, Path | None], inputs: list, more: dict[str, Path | None] | None = None) -> None:
    """Refuse, before any work, an output that is one of the ``inputs`` (or a log's
    sidecar) or that cannot be written, and two outputs that are one file; ``more`` are
    files written that must only not be inputs (a study storage reports its own errors)."""
    from .fileio import check_output, check_not_input
    from .io.i8quatplay import sidecar_paths

    files = [Path(p) for p in inputs if p is not None]
    files += [sc for p in files for sc in sidecar_paths(p) if sc.is_file()]
    for param, path in (more or {}).items():
        if path is not None:
            check_not_input(path, files, param=param)
    named = [(k, v) for k, v in outputs.items() if v is not None]
    for i, (param, path) in enumerate(named):
        check_output(path, files, param=param)
        check_not_input(path, [p for _, p in named[i + 1:]], param=param)


def _load(path: Path, mapping: Path | None, rate: float | None, fix_gaps: bool):
    from .io import load_log

    return load_log(path, mapping=mapping, rate=rate, fix_gaps=fix_gaps)


LogArg = Annotated[
    Path, typer.Argument(metavar="LOG", help="Log file: I8QuatPlay CSV export or BROAD .hdf5.", show_default=False)
]
MappingOpt = Annotated[
    Path | None, typer.Option("--mapping", metavar="FILE", help="Column-mapping TOML for other export layouts.")
]
RateOpt = Annotated[
    float | None, typer.Option("--rate", metavar="HZ", help="Sample rate in Hz, for files without a time column.")
]
FixGapsOpt = Annotated[
    bool, typer.Option("--fix-gaps", help="Interpolate short gaps of empty/NaN cells (≤ 10 samples).")
]


@app.command()
def replay(
    log_path: LogArg,
    filter: Annotated[
        list[str] | None,
        typer.Option(
            "--filter",
            "-f",
            metavar="NAME",
            help="Filter to run (repeatable): gyro, concept1, reject, thesis. Default: all four.",
        ),
    ] = None,
    preset: Annotated[
        list[str] | None,
        typer.Option(
            "--preset", "-p", metavar="NAME", help="Thesis preset tab3…tab6 (repeatable, compared side by side)."
        ),
    ] = None,
    params: Annotated[
        list[Path] | None, typer.Option("--params", metavar="FILE", help="Parameter TOML (repeatable).")
    ] = None,
    set_: Annotated[
        list[str] | None,
        typer.Option(
            "--set", metavar="NAME=VALUE",
            help="Override a parameter, e.g. th_diff=0.3 (repeatable, applies to every set). "
                 "Names, units, ranges: yawtune params.",
        ),
    ] = None,
    reference: Annotated[
        str, typer.Option("--reference", "-r", metavar="KIND", help="auto, truth, mag or checkpoint.")
    ] = "auto",
    clean: Annotated[
        str | None,
        typer.Option("--clean", metavar="WINDOWS", help="Windows known to be undisturbed, e.g. 0:120,200:300 (s)."),
    ] = None,
    checkpoint: Annotated[
        list[str] | None,
        typer.Option("--checkpoint", metavar="T:DEG", help="Known heading change TIME:DEG, e.g. 245:0 (repeatable)."),
    ] = None,
    calibration: Annotated[
        Path | None, typer.Option("--calibration", metavar="FILE", help="Calibration TOML (from `yawtune calibrate`).")
    ] = None,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", metavar="FILE", help="Write per-sample results (.csv or .parquet).")
    ] = None,
    plot: Annotated[
        Path | None, typer.Option("--plot", metavar="FILE", help="Write a figure (.png/.pdf/.svg).")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object instead of a table.")] = False,
    wide: Annotated[
        bool,
        typer.Option("--wide", help="Every score column (drift rate, rmse_abs, precision, recall, vs onboard); "
                                    "wider than 80 columns."),
    ] = False,
    attitude: Annotated[
        str,
        typer.Option("--attitude", metavar="SOURCE",
                     help="Tilt: auto (onboard roll/pitch, else VQF 6D), onboard, or vqf6d."),
    ] = "auto",
    mapping: MappingOpt = None,
    rate: RateOpt = None,
    fix_gaps: FixGapsOpt = False,
) -> None:
    """Re-run filters over a logged flight and score the heading drift.

    Example: yawtune replay logs/static_magnet.csv -f gyro -f thesis -p tab4 -p tab6
    """
    from .calibration import Calibration
    from .filters import DEFAULT_FILTERS
    from .filters.params import FilterParams
    from .replay import check_replay_path, default_params, replay as run_replay, write_replay
    from .scoring import parse_checkpoints, parse_windows

    # check output names before the work, so a bad one does not leave the other written
    if out:
        check_replay_path(out, param="out")
    if plot:
        from .report.figures import check_figure_path

        check_figure_path(plot, param="plot")
    _check_outputs({"out": out, "plot": plot}, [log_path, mapping, calibration, *(params or [])])
    log = _load(log_path, mapping, rate, fix_gaps)
    sets = [FilterParams.preset(p) for p in preset or []] + [FilterParams.from_toml(p) for p in params or []]
    if not sets:
        sets = [default_params(log)]
    sets = [p.with_settings(set_ or []) for p in sets]
    cal = Calibration.from_toml(calibration) if calibration else None
    result = run_replay(
        log,
        filter or DEFAULT_FILTERS,
        sets,
        reference=reference,
        clean=parse_windows(clean),
        checkpoints=parse_checkpoints(checkpoint),
        calibration=cal,
        attitude=attitude,
    )
    if out:
        write_replay(result, out, param="out")
    if plot:
        from .report.figures import replay_figure, save_figure

        save_figure(replay_figure(result), plot, param="plot")
    emit(result, as_json, lambda r: _render_replay(r, out, plot, wide))


#: replay's score columns: (key in the scores, header, unit, digits, in the compact default)
_REPLAY_COLUMNS = (
    ("drift", "drift", "deg", 3, True),
    ("drift_rate", "drift_rate", "deg/min", 3, False),
    ("rmse", "rmse", "deg", 3, True),
    ("max_abs", "max_abs", "deg", 3, True),
    ("rmse_abs", "rmse_abs", "deg", 3, False),
    ("detections", "detections", "", 0, True),
    ("precision", "precision", "", 2, False),
    ("recall", "recall", "", 2, False),
    ("not_ready", "not ready", "", 1, True),
    ("max_diff_onboard", "vs onboard", "deg", 1, False),
)
_DETECTION = ("detections", "precision", "recall", "not_ready")


def _replay_cell(key: str, value, digits: int) -> str:
    if value is None:
        return "–"
    if key == "not_ready":
        return f"{100 * value:.1f} %"
    if key == "max_diff_onboard":
        return f"{value:.1e}"
    return _fmt(value, digits)


def _render_replay(result, out, plot, wide: bool = False) -> None:
    """The replay table: the compact default fits 80 columns (filter, drift, rmse, max_abs,
    detections, not ready); ``wide`` adds drift_rate, rmse_abs, precision, recall and the
    largest difference to the logged onboard heading."""
    log = result.log
    say(f"{log.source} — {len(log)} samples, {log.duration:.1f} s, reference: {result.reference.label}")
    scored = [set(r.scores) for r in result.runs]
    columns = []
    for key, header, unit, digits, compact in _REPLAY_COLUMNS:
        if not (compact or wide):
            continue
        if key in _DETECTION and not any("precision" in s for s in scored):
            continue
        if key == "max_diff_onboard" and not any(key in s for s in scored):
            continue
        columns.append((key, header, unit, digits))
    table = Table()
    table.add_column("filter", no_wrap=True)
    for _key, header, unit, _digits in columns:
        table.add_column(escape(f"{header}\n[{unit}]" if unit else header), justify="right", no_wrap=True)
    for r in result.runs:
        cells = [_replay_cell(key, r.scores.get(key), digits) for key, _h, _u, digits in columns]
        table.add_row(*[escape(c) for c in [r.label, *cells]])
    _print_table(table, natural=wide)
    if not wide:
        say("more columns: --wide; every number: --json")
    for w in result.warnings:
        say(f"warning: {w}", err=True)
    if not result.reference.validated:
        say("note: scored against the magnetometer over the whole log; restrict with --clean or "
            "--checkpoint where you know the field was undisturbed", err=True)
    if out:
        say(f"wrote {out}")
    if plot:
        say(f"wrote {plot}")


@app.command()
def calibrate(
    log_path: LogArg,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out", "-o", metavar="FILE", help="Write the calibration TOML that `replay --calibration` reads."
        ),
    ] = None,
    method: Annotated[
        str, typer.Option("--method", metavar="NAME", help="Which one goes into the TOML: ellipsoid or minmax.")
    ] = "ellipsoid",
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
    gyro_bias: Annotated[
        str | None,
        typer.Option("--gyro-bias", metavar="X,Y,Z",
                     help="Gyro bias in deg/s, for a log without a still segment to measure it in."),
    ] = None,
    mapping: MappingOpt = None,
    rate: RateOpt = None,
) -> None:
    """Magnetometer hard/soft iron (min/max and ellipsoid) and gyro bias from a rotation log.

    Example: yawtune calibrate rotation.csv --out calibration.toml
    """
    from .calibration import calibrate as run_calibration, check_method, parse_bias

    check_method(method)
    bias = parse_bias(gyro_bias)
    _check_outputs({"out": out}, [log_path, mapping])
    log = _load(log_path, mapping, rate, False)
    res = run_calibration(log.mag(), log.gyro(), source=str(log_path), rate=log.rate, gyro_bias=bias)
    chosen = res.choose(method)
    if out:
        chosen.write(out, comment=f"yawtune calibration from {log_path} ({method})", param="out")
    if as_json:
        print_json(res.to_json(written=out))
        return
    _render_calibration(res, len(log), method, out)


def _render_calibration(res, samples: int, method: str, out: Path | None) -> None:
    mm, ell = res.minmax, res.ellipsoid
    say(f"{res.source}: {samples} samples")
    table = Table()
    table.add_column("")
    for c in ("x", "y", "z", "|B| spread [G]"):
        table.add_column(escape(c), justify="right")
    v = lambda a: [f"{x:+.4f}" for x in a]  # noqa: E731
    table.add_row(escape("gyro bias [deg/s]"), *v(mm.gyro_bias), "")
    table.add_row("raw field", "", "", "", f"{res.spread_raw:.4f}")
    table.add_row(escape("hard iron, min/max (Max+Min)/2 [G]"), *v(mm.hard_iron), f"{res.spread_minmax:.4f}")
    table.add_row(escape("thesis Glg. 14 (Max−Min)/2 [G] (erratum: a scale)"), *v(res.half_range), "")
    if ell is not None:
        table.add_row(escape("hard iron, ellipsoid [G]"), *v(ell.hard_iron), f"{res.spread_ellipsoid:.4f}")
        for i, row in enumerate(ell.soft_iron):
            table.add_row("soft iron, ellipsoid" if i == 0 else "", *[f"{x:.4f}" for x in row], "")
    _print_table(table)
    if ell is None:
        say(f"note: no ellipsoid fit: {res.ellipsoid_error}", err=True)
    if out:
        say(f"wrote {out} ({method})")


@app.command()
def columns(
    log_path: LogArg,
    mapping: MappingOpt = None,
    rate: RateOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Show how each column of a file would be read (name, unit, scale).

    Example: yawtune columns export.csv --mapping map.toml
    """
    from .io.columns import describe

    emit(describe(log_path, mapping=mapping, rate=rate), as_json, _render_columns)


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


# ---- optimise / study (SPEC §9; the work is in yawtune.tuning) ------------------------------


def _seeds(text: str | None, option: str) -> list[int] | None:
    if text is None:
        return None
    try:
        return [int(s) for s in text.replace(" ", "").split(",") if s]
    except ValueError:
        fail(f"{option} {text!r}: give integer seeds separated by commas, e.g. 1,2,3")


@app.command()
def optimise(
    logs: Annotated[
        list[Path] | None,
        typer.Argument(
            metavar="LOGS", help="Training logs (CSV or .hdf5). Default: the thesis suite.", show_default=False,
        ),
    ] = None,
    manifest: Annotated[
        Path | None,
        typer.Option("--manifest", metavar="FILE",
                     help="A log manifest (TOML): logs with their split, clean windows, checkpoints, calibration."),
    ] = None,
    suite: Annotated[
        str | None,
        typer.Option(
            "--suite", metavar="NAME", help="Emulated suite to tune on: thesis (the default without LOGS).",
        )
    ] = None,
    trials: Annotated[
        int,
        typer.Option(
            "--trials", "-n", metavar="N",
            help="Finished trials the study should have (a rerun continues; raise it to extend).",
        ),
    ] = 100,
    objective: Annotated[
        str, typer.Option("--objective", metavar="NAME", help="rmse, drift (|drift|) or max_abs, mean over the logs.")
    ] = "rmse",
    second_objective: Annotated[
        str | None,
        typer.Option(
            "--second-objective", metavar="NAME", help="not_ready or lag: a second objective, for a Pareto front.",
        )
    ] = None,
    param: Annotated[
        list[str] | None,
        typer.Option(
            "--param", metavar="NAME=RANGE",
            help="name=LOW:HIGH to search a range, name=VALUE to fix (repeatable). "
                 "Names, units, ranges: yawtune params.",
        ),
    ] = None,
    period: Annotated[
        int | None, typer.Option("--period", metavar="N", help="Filter period in samples (fixed; default 10).")
    ] = None,
    filter_name: Annotated[
        str, typer.Option("--filter", metavar="NAME", help="Filter to tune: thesis, reject or concept1.")
    ] = "thesis",
    holdout: Annotated[
        list[str] | None,
        typer.Option(
            "--holdout", metavar="NAME|FILE",
            help="Suite: scenario held out entirely. LOGS: a held-out log file (repeatable).",
        ),
    ] = None,
    scenario: Annotated[
        list[str] | None,
        typer.Option(
            "--scenario", metavar="NAME", help="Suite: use only these scenarios (repeatable).",
        )
    ] = None,
    train_seeds: Annotated[
        str | None,
        typer.Option("--train-seeds", metavar="SEEDS", help="Suite: training seeds, e.g. 1,2,3."),
    ] = None,
    heldout_seeds: Annotated[
        str | None, typer.Option("--heldout-seeds", metavar="SEEDS", help="Suite: held-out seeds, e.g. 101,102.")
    ] = None,
    duration: Annotated[
        float | None,
        typer.Option(
            "--duration", metavar="S", help="Suite: seconds per emulated log (default: each scenario's own).",
        )
    ] = None,
    clean: Annotated[
        str | None,
        typer.Option(
            "--clean",
            metavar="WINDOWS",
            help="Windows known to be undisturbed, for logs without truth, e.g. 0:120,200:300.",
        ),
    ] = None,
    checkpoint: Annotated[
        list[str] | None,
        typer.Option(
            "--checkpoint", metavar="T:DEG", help="Known heading change TIME:DEG for logs without truth (repeatable)."
        ),
    ] = None,
    storage: Annotated[
        str | None,
        typer.Option(
            "--storage",
            metavar="STORAGE",
            help="reports/yawtune.db (SQLite, default), a .log/journal:PATH journal file, or a database URL.",
        ),
    ] = None,
    study: Annotated[
        str | None,
        typer.Option("--study", metavar="NAME", help="Study name; an existing study is resumed."),
    ] = None,
    workers: Annotated[
        int,
        typer.Option("--workers", "-j", metavar="N", help="Worker processes on the one study."),
    ] = 1,
    sampler: Annotated[str, typer.Option("--sampler", metavar="NAME", help="tpe, gp, cmaes or random.")] = "tpe",
    seed: Annotated[
        int | None,
        typer.Option("--seed", metavar="N", help="Sampler seed (worker i uses seed+i)."),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", metavar="FILE",
                     help="Best parameters as TOML, for replay --params (default: reports/STUDY.toml)."),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON summary object.")] = False,
    no_progress: Annotated[
        bool, typer.Option("--no-progress", help="No progress (a bar on a terminal, else a line every 5 s).")
    ] = False,
) -> None:
    """Tune the thresholds and the mean-filter size with Optuna, with held-out scores.

    Example: yawtune optimise --suite thesis --trials 200 --study mine
    """
    from . import tuning
    from .scoring import parse_checkpoints, parse_windows

    from .tuning.progress import Reporter

    space = tuning.parse_space(param, period)
    _check_outputs({"out": out}, [*(logs or []), *((holdout or []) if logs else [])], more={
        "storage": tuning.storage_file(storage)})  # a journal named like a log would be appended to
    reporter = None if (as_json or no_progress) else Reporter(err_console)
    data = tuning.training_set(
        logs,
        manifest=manifest,
        suite=suite,
        holdout=holdout,
        scenarios=scenario,
        # with LOGS a seed list is refused whatever it holds: parse it only for a suite
        train_seeds=train_seeds if (logs or manifest) else _seeds(train_seeds, "--train-seeds"),
        heldout_seeds=heldout_seeds if (logs or manifest) else _seeds(heldout_seeds, "--heldout-seeds"),
        duration=duration,
        clean=parse_windows(clean),
        checkpoints=parse_checkpoints(checkpoint),
        announce=None if as_json else _print_suite,
        progress=reporter,
    )
    train, held = data.train, data.heldout
    if not as_json:
        say(f"search: {space.describe()}")
        say(f"storage: {tuning.describe_storage(storage)}; {len(train)} training and {len(held)} "
            f"held-out logs; {workers} worker(s), sampler {sampler}")
    summary = tuning.optimise(
        train,
        held,
        trials=trials,
        space=space,
        filter_name=filter_name,
        objective=objective,
        second=second_objective,
        storage=storage,
        study_name=study,
        workers=workers,
        sampler=sampler,
        seed=seed,
        out=out if out is not None else tuning.DEFAULT_OUT,
        suite=data.suite,
        console=reporter,
        build=data.source,
    )
    emit(summary, as_json, _render_optimise)
    if summary.interrupted:
        raise typer.Exit(130)


def _rerun_command(study: str, trials: int, argv: list[str] | None = None) -> list[str]:
    """The command line of this run (``argv``, default ``sys.argv``) as one that can be pasted
    to continue or extend the study: the same options with ``--study`` and ``--trials``
    set, ``--json`` dropped."""
    args = list(sys.argv[1:] if argv is None else argv)
    kept: list[str] = []
    takes_value = {"--study", "--trials", "-n"}
    i = 0
    while i < len(args):
        a = args[i]
        if a in takes_value:
            i += 2
            continue
        if a == "--json" or a.startswith(("--study=", "--trials=")) or (a.startswith("-n") and a[2:].isdigit()):
            i += 1
            continue
        kept.append(a)
        i += 1
    return ["yawtune", *kept, "--study", study, "--trials", str(trials)]


def _print_suite(suite) -> None:
    say(suite.describe())


def _render_optimise(s) -> None:
    """The result of ``optimise`` (a :class:`~yawtune.tuning.OptimiseResult`) as a table and notes."""
    unit = s.unit
    obj = s.objective + (" (|drift|)" if s.objective == "drift" else "")
    n = s.trials
    say(f"study {s.study}: {n.finished} finished trials ({n.this_run} this run"
        + (f", {n.failed} failed" if n.failed else "")
        + ")")
    say("the sets (thresholds per filter period):")
    sets = Table()
    sets.add_column("set", no_wrap=True)
    for c, u in (("th_gyro", "deg"), ("th_norm", "G"), ("th_diff", "deg"), ("mean_size", "samples")):
        sets.add_column(escape(f"{c}\n[{u}]"), justify="right", no_wrap=True)
    for r in s.table:
        p = r.params
        sets.add_row(*[escape(c) for c in (r.name, f"{p['th_gyro']:.4g}", f"{p['th_norm']:.4g}",
                                           f"{p['th_diff']:.4g}", str(p["mean_size"]))])
    _print_table(sets)
    say(f"{obj} [{unit}], mean over the logs (gap = held-out − train):")
    scores = Table()
    scores.add_column("set", no_wrap=True)
    splits = [k for k in (s.table[0].by_split if s.table else {}) if k != "train"]
    scores.add_column("train", justify="right", no_wrap=True)
    scores.add_column("held-out", justify="right", no_wrap=True)
    if len(splits) > 1:
        for k in splits:
            scores.add_column(escape(k.replace(" ", "\n", 1)), justify="right", no_wrap=True)
    scores.add_column("gap", justify="right", no_wrap=True)
    second = s.second_objective
    if second:
        scores.add_column(escape(f"{second}\ntrain"), justify="right", no_wrap=True)
    for r in s.table:
        row = [r.name, _fmt(r.train), _fmt(r.heldout)]
        if len(splits) > 1:
            row += [_fmt(r.by_split.get(k)) for k in splits]
        row.append("–" if r.gap is None else f"{r.gap:+.3f}")
        if second:
            row.append(_fmt((r.second_by_split or {}).get("train")))
        scores.add_row(*[escape(c) for c in row])
    _print_table(scores)
    g = s.heldout_gain
    if g:
        pct = "" if g.gain_pct is None else f" ({g.gain_pct:+.1f} %)"
        say(f"held-out gain over the best thesis preset ({g.best_preset}): {g.gain:+.3f} {unit}{pct}")
    imp = s.importances
    if isinstance(imp, dict):
        say("importances: " + ", ".join(f"{k} {v:.2f}" for k, v in imp.items()))
    elif imp:
        say(f"importances: {imp}")
    if s.pareto_front:
        say(f"Pareto front ({s.objective}, {second}): "
            + "; ".join(f"#{t.trial} {t.values[0]:.3f}/{t.values[1]:.3g}" for t in s.pareto_front[:10]))
    if s.params_file:
        import shlex

        say(f"wrote {s.params_file}; use it: yawtune replay LOG --params {shlex.quote(s.params_file)}")
    if s.trials_per_s:
        say(f"{n.this_run} trials in {s.elapsed_s:.1f} s ({s.trials_per_s:.1f} trials/s)")
    if s.interrupted:
        say_command("to continue it:", _rerun_command(s.study, n.target))
    else:
        say_command(f"to extend it to {2 * n.finished} trials:", _rerun_command(s.study, 2 * n.finished))
    if s.interrupted:
        say("interrupted: finished trials are kept in the study", err=True)


study_app = typer.Typer(help="Read optimisation studies back (list, show, export the best set).",
                        no_args_is_help=True)
app.add_typer(study_app, name="study")
StorageOpt = Annotated[
    str | None, typer.Option("--storage", metavar="STORAGE", help="Study storage (default reports/yawtune.db).")
]


@study_app.command("list")
def study_list(
    storage: StorageOpt = None, as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False
) -> None:
    """List the studies in a storage.

    Example: yawtune study list --storage reports/yawtune.db
    """
    from .tuning import describe_storage, list_studies

    emit(list_studies(storage), as_json,
         lambda studies: _render_studies(studies, describe_storage(storage)))


def _render_studies(studies, where: str) -> None:
    say(f"studies in {where}")
    table = Table()
    for c in ("study", "objective", "trials", "best", "started"):
        table.add_column(c)
    for st in studies:
        obj = st.objective or "(not yawtune)"
        if st.second_objective:
            obj += f" + {st.second_objective}"
        best = "–" if not st.best else " / ".join(f"{v:.4g}" for v in st.best)
        table.add_row(*[escape(str(x)) for x in (st.study, obj, st.trials, best, st.started or "–")])
    _print_table(table)


@study_app.command("show")
def study_show(
    name: Annotated[
        str,
        typer.Argument(metavar="NAME", help="Study name (see `yawtune study list`).", show_default=False),
    ],
    storage: StorageOpt = None,
    top: Annotated[int, typer.Option("--top", metavar="N", help="How many of the best trials to list.")] = 10,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Show one study: configuration, trial counts, best trials, importances.

    Example: yawtune study show mine --top 5
    """
    from .tuning import show_study

    emit(show_study(name, storage, top), as_json, _render_study)


def _render_study(s) -> None:
    """One study (a :class:`~yawtune.tuning.StudyDetail`) as lines and a table."""
    cfg = s.config
    say(f"study {s.study} in {s.storage}: " + ", ".join(f"{k} {v}" for k, v in s.counts.items()))
    if cfg:
        say(f"filter {cfg.get('filter')}, objective {cfg.get('objective')}"
            + (f" + {cfg['second_objective']}" if cfg.get("second_objective") else "")
            + f", {len(cfg.get('train', []))} training logs"
            + (f", suite {cfg['suite']['name']}" if cfg.get("suite") else ""))
    say("best trials:")
    table = Table()
    names = list(s.top[0].params) if s.top else []
    for c in ["trial", "value(s)"] + names:
        table.add_column(escape(c), justify="right")
    for t in s.top:
        table.add_row(
            str(t.trial),
            " / ".join(f"{v:.4g}" for v in t.values),
            *[
                f"{t.params[k]:.4g}" if isinstance(t.params.get(k), float) else str(t.params.get(k))
                for k in names
            ],
        )
    _print_table(table)
    imp = s.importances
    say("importances: " + (", ".join(f"{k} {v:.2f}" for k, v in imp.items()) if isinstance(imp, dict) else imp))


@study_app.command("export")
def study_export(
    name: Annotated[str, typer.Argument(metavar="NAME", help="Study name (see `yawtune study list`).",
                                        show_default=False)],
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", metavar="FILE", help="Parameter TOML to write (default: reports/NAME.toml)."),
    ] = None,
    storage: StorageOpt = None,
) -> None:
    """Write the best parameter set of a stored study as TOML (replay --params reads it).

    Example: yawtune study export mine --out best.toml
    """
    import shlex

    from .tuning import export_study
    from .tuning.study import file_name

    path, params = export_study(name, out if out is not None else Path("reports") / f"{file_name(name)}.toml",
                                storage)
    say(f"wrote {path}: th_gyro {params.th_gyro:.4g}, th_norm {params.th_norm:.4g}, "
        f"th_diff {params.th_diff:.4g}, mean_size {params.mean_size}")
    say(f"use it: yawtune replay LOG --params {shlex.quote(str(path))}")


# ---- params: the parameter catalogue, presets, export to the firmware (issues 12, 9) ---------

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
    from .fileio import write_atomic
    from .filters.params import PARAMETERS, PRESET_SOURCES, FilterParams

    if preset and params:
        raise YawtuneError("give either --preset or --params, not both")
    chosen = FilterParams.preset(preset) if preset else FilterParams.from_toml(params) if params else None
    if out is not None:
        write_atomic(out, (chosen or FilterParams(name="defaults")).to_toml(annotated=True), param="out")
    default = FilterParams()
    rows = [{"name": k, "unit": spec.unit, "default": getattr(default, k), "valid": spec.valid,
             "meaning": spec.meaning, "section": spec.section}
            | ({} if chosen is None else {"value": getattr(chosen, k)}) for k, spec in PARAMETERS.items()]
    obj = {"set": None if chosen is None else chosen.name, "parameters": rows,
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
    heads = ["name", "unit", "default"] + ([chosen] if chosen else []) + ["valid"]
    cells = [[r["name"], r["unit"], _value_text(r["default"])] + ([_value_text(r["value"])] if chosen else [])
             + [r["valid"]] for r in rows]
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
    say("per period: accumulated over one filter period (`period` samples); (yawtune): not in the thesis. "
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
    from .fileio import write_atomic
    from .filters.params import FilterParams

    formats = ("c", "toml")
    if fmt not in formats:
        raise YawtuneError(f"choose one of {', '.join(formats)}", param="format", value=repr(fmt))
    if sample_time < 1:
        raise YawtuneError("give the firmware's sample time in ms, at least 1", param="sample_time",
                           value=sample_time)
    p = FilterParams.from_toml(source)
    text = p.to_c_header(sample_time) if fmt == "c" else p.to_toml(annotated=True)
    if out is None:
        sys.stdout.write(text)
        return
    write_atomic(out, text, param="out")
    say(f"wrote {out}: parameter set {p.name!r} from {source} as {'C #defines' if fmt == 'c' else 'TOML'}")


#: Library parameter names (``YawtuneError.param``) whose flag is not ``--`` + the name
#: with ``_`` as ``-``.
FLAGS = {
    "filter_name": "--filter",
    "filters": "--filter",
    "second": "--second-objective",
    "items": "--param",
    "study_name": "--study",
    "scenarios": "--scenario",
    "checkpoints": "--checkpoint",
    "settings": "--set",
    "directory": "--all",
    "paths": "LOGS",  # the positional argument of optimise
}


def flag_of(param: str) -> str:
    """The command-line flag of a library parameter, as error messages name it."""
    return FLAGS.get(param, "--" + param.replace("_", "-"))


def main() -> None:
    """Console-script entry point."""
    try:
        app()
    except YawtuneError as exc:
        err_console.print(f"yawtune: error: {exc.render(flag_of)}", markup=False, highlight=False, soft_wrap=True)
        sys.exit(2)
    except Interrupted as exc:
        err_console.print(f"yawtune: {exc}", markup=False, highlight=False, soft_wrap=True)
        sys.exit(130)
    except KeyboardInterrupt:
        err_console.print("yawtune: interrupted", markup=False)
        sys.exit(130)


if __name__ == "__main__":
    main()


# ---- benchmark (issue 9): self-contained, after main() so the rest of the file can move freely ----------

benchmark_app = typer.Typer(help="Score filters on benchmark data with the benchmark's own metric.",
                            no_args_is_help=True)
app.add_typer(benchmark_app, name="benchmark")


@benchmark_app.command("broad")
def benchmark_broad_cmd(
    directory: Annotated[
        Path, typer.Argument(metavar="DIR", help="Directory of BROAD .hdf5 trials.", show_default=False)
    ],
    filter: Annotated[
        list[str] | None,
        typer.Option("--filter", "-f", metavar="NAME",
                     help="Row to score (repeatable): thesis (tab4, tab6), gyro, dcm, vqf, fusion, madgwick. "
                          "Default: all."),
    ] = None,
    params: Annotated[
        Path | None, typer.Option("--params", metavar="FILE", help="Parameter TOML: one more thesis row.")
    ] = None,
    calibration: Annotated[
        Path | None, typer.Option("--calibration", metavar="FILE",
                                  help="Calibration TOML (yawtune calibrate; hard + soft iron) for every trial "
                                       "and filter.")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object instead of tables.")] = False,
) -> None:
    """Heading, inclination and total RMSE per trial and group (BROAD metric, movement phase).

    Example: yawtune benchmark broad ../shared/data/broad -f vqf -f thesis
    """
    from .benchmark import benchmark_broad, broad_trials, select_rows
    from .tuning.progress import Reporter, stage
    from .filters.params import FilterParams

    from .calibration import Calibration

    p = FilterParams.from_toml(params) if params else None
    cal = Calibration.from_toml(calibration) if calibration else None
    n = len(broad_trials(directory))  # a bad DIR fails here, before the bar is drawn
    select_rows(filter, p)
    with stage(None if as_json else Reporter(err_console), "BROAD trials", n) as bar:
        result = benchmark_broad(directory, filter, p, calibration=cal, progress=lambda k, total, trial: bar.update(k))
    if as_json:
        print_json(result.to_json())
        return
    trials = list(dict.fromkeys(t.trial for t in result.trials))
    for group in result.group_names:
        names = [tr for tr in trials if any(t.trial == tr and t.group == group for t in result.trials)]
        best = result.best(group)
        say(f"{group} ({len(names)} trial{'s' if len(names) != 1 else ''}): RMSE in deg")
        table = Table()
        table.add_column("filter", no_wrap=True)
        for tr in names:  # the trial's number: 02_undisturbed_slow_rotation_B → "02"
            table.add_column(escape(f"{tr.split('_', 1)[0]}\nheading"), justify="right", no_wrap=True)
        for c in ("heading", "inclination", "total"):
            table.add_column(f"mean\n{c}", justify="right", no_wrap=True)
        table.add_column("", no_wrap=True)
        for g in (g for g in result.groups if g.group == group):
            by_trial = {t.trial: t for t in result.trials if t.group == group and t.filter == g.filter}
            table.add_row(escape(g.filter), *[_fmt(by_trial[tr].heading_rmse, 2) for tr in names],
                          _fmt(g.heading_rmse, 2), _fmt(g.inclination_rmse, 2), _fmt(g.total_rmse, 2),
                          "best" if g.filter == best else "")
        _print_table(table)
    say("metric: q_err = q_est ⊗ q_true⁻¹ (earth frame), movement samples, no heading offset removed; "
        "best = lowest mean heading RMSE")


# ---- yawtune report (issue 8): self-contained, appended at the end ---------------------------
@app.command()
def report(
    out: Annotated[Path, typer.Option("--out", "-o", metavar="FILE",
                                      help="PDF to write (PNGs go to figures/ beside it).")] = Path(
        "reports/evaluation.pdf"),
    study: Annotated[str | None, typer.Option("--study", metavar="NAME",
                                              help="Optimised set from this study (default storage).")] = None,
    params: Annotated[Path | None, typer.Option("--params", metavar="FILE",
                                                help="Optimised set from this parameter TOML.")] = None,
    logs: Annotated[list[Path] | None, typer.Option("--logs", metavar="LOG",
                                                    help="A user log: adds a replay page (repeatable).")] = None,
    broad: Annotated[Path | None, typer.Option("--broad", metavar="DIR", help="BROAD data directory.")] = None,
    seed: Annotated[int, typer.Option("--seed", metavar="N",
                                      help="First emulator seed (the report uses 5, --quick 2).")] = 1,
    quick: Annotated[bool, typer.Option("--quick", help="Fewer seeds and a shorter study (< 30 s).")] = False,
) -> None:
    """Write the PDF evaluation report: thesis figures, summary table, errata, optimisation.

    Example: yawtune report --quick --out reports/evaluation.pdf
    """
    from .report.document import build_report
    from .tuning.progress import Reporter, stage

    if study is not None and params is not None:
        fail("give either --study NAME or --params FILE, not both")
    current = ["report"]
    # the report's stages report (name, fraction done): one stage of 100 steps that names the current one
    with stage(Reporter(err_console), "report", 100, describe=lambda: current[0]) as bar:

        def progress(name: str, fraction: float) -> None:
            current[0] = name
            bar.update(round(100 * fraction))

        result = build_report(out, study=study, params=params, logs=tuple(logs or ()), broad=broad, seed=seed,
                              quick=quick, progress=progress)
    say(f"wrote {result.pdf} ({len(result.pages)} pages, {len(result.figures)} PNGs in "
        f"{result.figures[0].parent if result.figures else '-'}) in {result.elapsed_s:.1f} s; seeds "
        f"{result.seeds[0]}–{result.seeds[-1]}")
