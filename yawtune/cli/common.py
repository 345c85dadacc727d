"""The Typer app, its two consoles, the helpers the commands share (errors, JSON, text, tables) and main()."""

import atexit
import gc
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer
from rich import box
from rich.console import Console
from rich.table import Table

from .. import __version__, signals
from .._aot import announce_compiles
from ..errors import InternalError, Interrupted, YawtuneError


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
    from ..fileio import dumps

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


#: the narrowest a label column is made before whole columns are dropped (a label folds below it)
_LABEL_FLOOR = 10


def _print_table(table: Table, *, natural: bool = False, more: str | None = None) -> list[str]:
    """Print ``table`` to fit the terminal (80 columns when the output is piped), never cutting
    a number short: a right-justified column (a number) is never wrapped or cut, the first
    (label) column wraps at word boundaries and, where a word is longer than the column, folds;
    other text wraps as its column allows. A table still too wide loses whole columns from the
    right (never the leading label columns), which a "more columns:" line then names, with
    ``more`` (default "every number: --json") after them; when nothing was dropped, ``more`` is the caller's to print.
    ``natural``: at least the table's natural width (``replay --wide``, for a wide terminal
    or a pager), nothing dropped. Returns the names of the dropped columns."""
    import io

    from rich.cells import cell_len

    columns = table.columns
    labels = next((i for i, c in enumerate(columns) if c.justify == "right"), len(columns)) or 1
    for i, col in enumerate(columns):
        if col.justify == "right":
            col.no_wrap = True  # a number shows all its digits or is not shown
        elif i == 0:
            col.no_wrap, col.overflow = False, "fold"
        elif col.overflow == "ellipsis":
            col.overflow = "fold"
    dropped: list[str] = []
    if not natural:
        while len(columns) > labels and _least_width(table) > console.width:
            dropped.append(_column_name(columns.pop()))
        for i, col in enumerate(columns):
            col._index = i
        _print_trimmed(console, table)
        if dropped:
            say("more columns: " + ", ".join(reversed(dropped)) + f" (not shown at {console.width} columns); "
                + (more or "every number: --json"))
        return dropped[::-1]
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
    return dropped


def _least_width(table: Table) -> int:
    """The narrowest ``table`` can be drawn without cutting a cell: every unwrapped column
    as wide as its widest cell, the first column down to :data:`_LABEL_FLOOR` (it folds),
    other text to its longest word."""
    from rich.measure import Measurement

    options = console.options
    total = table._extra_width
    for i, col in enumerate(table.columns):
        col._index = i
        least = 1
        for cell in table._get_cells(console, i, col):
            m = Measurement.get(console, options, cell.renderable)
            pad = table._get_padding_width(i)
            if col.no_wrap:
                least = max(least, m.maximum)
            elif i == 0:
                least = max(least, min(m.minimum, _LABEL_FLOOR + pad))
            else:
                least = max(least, m.minimum)
        total += least
    return total


def _column_name(col) -> str:
    """A column's header as words ("drift [deg]"), for the "more columns:" line."""
    from rich.text import Text

    def words(cell) -> str:
        text = cell if isinstance(cell, str) else getattr(cell, "plain", str(cell))
        return " ".join(Text.from_markup(text).plain.split())

    # a column without a header (benchmark's "best" marks) is named by what it shows
    shown = next((words(c) for c in col._cells if words(c)), "")
    return words(col.header) or (f"the {shown!r} column" if shown else "an empty column")


def _check_outputs(outputs: dict[str, Path | None], inputs: list, more: dict[str, Path | None] | None = None) -> None:
    """Refuse, before any work, what :func:`yawtune.fileio.check_outputs` refuses: an output
    that is an input (or a log's sidecar), a study storage in ``more``, another output, not
    a regular file, or not writable; and a storage that is an input."""
    from ..fileio import check_outputs

    check_outputs(outputs, inputs, storages=more)


def _load(path: Path, mapping: Path | None, rate: float | None, fix_gaps: bool, instance: int | None = None,
          strict_time: bool = False):
    from ..io import load_log

    return load_log(path, mapping=mapping, rate=rate, fix_gaps=fix_gaps, instance=instance, strict_time=strict_time)


LogArg = Annotated[
    Path, typer.Argument(metavar="LOG", help="Log file: I8QuatPlay CSV export, BROAD .hdf5 or PX4 .ulg.",
                         show_default=False)
]
MappingOpt = Annotated[
    Path | None, typer.Option("--mapping", metavar="FILE", help="Column-mapping TOML for other export layouts.")
]
RateOpt = Annotated[
    float | None, typer.Option("--rate", metavar="HZ", help="Sample rate in Hz, for files without a time column.")
]
InstanceOpt = Annotated[
    int | None, typer.Option("--instance", metavar="N", min=0,
                             help="PX4 .ulg: read instance N of each topic logged in several (default: the one "
                                  "with the most samples).")
]
FixGapsOpt = Annotated[
    bool, typer.Option("--fix-gaps", help="Interpolate short gaps of empty/NaN cells (≤ 10 samples); "
                                          "PX4 .ulg: hold the field across its dropouts.")
]
StrictTimeOpt = Annotated[
    bool, typer.Option("--strict-time", help="Refuse a repeated time stamp instead of spreading it (docs/logs.md).")
]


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


def _caused_by_interrupt(exc: BaseException) -> bool:
    """Whether a KeyboardInterrupt is in ``exc``'s chain of causes and contexts."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _library_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """``warnings.showwarning`` of the CLI: a library's warning (Optuna's, SQLAlchemy's,
    numpy's) as one line of yawtune's own ``warning: …``, not Python's two lines with the
    file, line number and source line of the library."""
    text = " ".join(str(message).split())
    say(f"warning: {text}", err=True)


def main() -> None:
    """Console-script entry point."""
    # At exit, Python collects every object's cycles before it frees the modules: after a
    # report (some 400 000 objects left) that took 1.5 s of the user's wait and decided
    # nothing. Frozen, they are skipped; the memory goes back with the process all the same.
    atexit.unregister(gc.freeze)  # once, however often main() runs in one process (the tests)
    atexit.register(gc.freeze)
    announce_compiles()  # a first run that compiles says so (the one line of yawtune._aot)
    import warnings

    shown, warnings.showwarning = warnings.showwarning, _library_warning
    try:
        with signals.ctrl_c_after_compiles():  # never inside numba's compiler: see yawtune.signals
            app()
    except YawtuneError as exc:
        err_console.print(f"yawtune: error: {exc.render(flag_of)}", markup=False, highlight=False, soft_wrap=True)
        sys.exit(2)
    except Interrupted as exc:
        err_console.print(f"yawtune: {exc}", markup=False, highlight=False, soft_wrap=True)
        sys.exit(130)
    except InternalError as exc:
        err_console.print(f"yawtune: internal error: {exc}", markup=False, highlight=False, soft_wrap=True)
        sys.exit(1)
    except KeyboardInterrupt:
        err_console.print("yawtune: interrupted", markup=False)
        sys.exit(130)
    except SystemExit as done:
        if done.code == 130 and _caused_by_interrupt(done):  # typer's silent exit for a Ctrl-C: say it
            err_console.print("yawtune: interrupted", markup=False)
        raise
    finally:
        warnings.showwarning = shown
        signals.handled()  # the exit status above stands (CPython's exec() quirk: yawtune.signals)


def variants_text(p) -> str:
    """The variant switches (design §10) a :class:`~yawtune.filters.params.FilterParams` sets,
    each with its own parameters, e.g. "blend=time_constant (tau_mag 8.582 s, gate true)":
    what a line of the four thesis parameters does not show ("" for the plain filter)."""
    from ..filters.params import PARAMETERS, VARIANT_PARAMS

    parts = []
    for name in p.variants_on:
        value = getattr(p, name)
        own = []
        for k in VARIANT_PARAMS.get(name, ()):
            v = getattr(p, k)
            unit = PARAMETERS[k].unit
            own.append(f"{k} {v:.4g}{'' if unit in ('–', 'bool') else ' ' + unit}" if isinstance(v, float)
                       else f"{k} {str(v).lower()}")
        parts.append((name if isinstance(value, bool) else f"{name}={value}") + (f" ({', '.join(own)})" if own else ""))
    return "; ".join(parts)
