"""``yawtune benchmark broad``: score filters on BROAD with its own metric."""

import math
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from .common import _fmt, _listing, _print_table, app, console, err_console, print_json, say


benchmark_app = typer.Typer(help="Score filters on benchmark data with the benchmark's own metric.",
                            no_args_is_help=True)
app.add_typer(benchmark_app, name="benchmark")


#: the options both benchmarks take: the rows to score, one more thesis set, JSON
RowsOpt = Annotated[
    list[str] | None,
    typer.Option("--filter", "-f", metavar="NAME",
                 help="Row to score (repeatable): thesis (tab4, tab6), gyro, dcm, vqf, fusion, madgwick. "
                      "Default: all."),
]
ParamsRowOpt = Annotated[
    Path | None, typer.Option("--params", metavar="FILE", help="Parameter TOML: one more thesis row.")
]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object instead of tables.")]


@benchmark_app.command("broad")
def benchmark_broad_cmd(
    directory: Annotated[
        Path, typer.Argument(metavar="DIR", help="Directory of BROAD .hdf5 trials.", show_default=False)
    ],
    filter: RowsOpt = None,
    params: ParamsRowOpt = None,
    calibration: Annotated[
        Path | None, typer.Option("--calibration", metavar="FILE",
                                  help="Calibration TOML (yawtune calibrate; hard + soft iron) for every trial "
                                       "and filter.")
    ] = None,
    as_json: JsonOpt = False,
    wide: Annotated[bool, typer.Option("--wide", help="One table per group, a column per trial, at its natural "
                                                      "width (for a wide terminal or a pager).")] = False,
) -> None:
    """Heading, inclination and total RMSE per trial and group (BROAD metric, movement phase).

    Example: yawtune benchmark broad data/broad -f vqf -f thesis
    """
    from ..benchmark import benchmark_broad, broad_trials, select_rows
    from ..tuning.progress import Reporter, stage
    from ..filters.params import FilterParams

    from ..calibration import Calibration

    p = FilterParams.from_toml(params) if params else None
    cal = Calibration.from_toml(calibration) if calibration else None
    n = len(broad_trials(directory))  # a bad DIR fails here, before the bar is drawn
    select_rows(filter, p)
    with stage(None if as_json else Reporter(err_console), "BROAD trials", n) as bar:
        result = benchmark_broad(directory, filter, p, calibration=cal, progress=lambda k, total, trial: bar.update(k))
    if as_json:
        print_json(result.to_json())
        return
    if wide:
        _print_wide(result)
    else:
        _print_summary(result)
        for group in result.group_names:
            _print_group_trials(result, group)
    say("metric: q_err = q_est ⊗ q_true⁻¹ (earth frame), movement samples, no heading offset removed; "
        "best = lowest mean heading RMSE" + ("" if wide else "; inclination and total per trial: --json"))
    for w in result.warnings:  # (with --json they are in its "warnings")
        say(f"warning: {w}", err=True)


@benchmark_app.command("logs")
def benchmark_logs_cmd(
    paths: Annotated[
        list[Path], typer.Argument(metavar="PATH", help="Log files or directories of logs (*.csv, *.hdf5, *.ulg) "
                                   "with an orientation truth.", show_default=False)
    ],
    mapping: Annotated[
        Path | None, typer.Option("--mapping", metavar="MAP", help="Column-mapping TOML for the CSV logs.")
    ] = None,
    filter: RowsOpt = None,
    params: ParamsRowOpt = None,
    calibration: Annotated[
        Path | None, typer.Option("--calibration", metavar="FILE",
                                  help="Calibration TOML (yawtune calibrate; hard + soft iron) for every log "
                                       "and filter (else each log's own).")
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """Heading, inclination and total RMSE per log (the BROAD metric) on any logs with an orientation truth.

    A truth frame not declared north-aligned has its heading offset estimated per run and removed.

    Example: yawtune benchmark logs mocap/ --mapping mocap.toml -f thesis -f vqf
    """
    from ..benchmark import benchmark_logs, log_files, select_rows
    from ..calibration import Calibration
    from ..filters.params import FilterParams
    from ..io.i8quatplay.mapping import load_mapping
    from ..tuning.progress import Reporter, stage

    p = FilterParams.from_toml(params) if params else None
    m = load_mapping(mapping) if mapping else None
    cal = Calibration.from_toml(calibration) if calibration else None
    n = len(log_files(paths))  # a bad PATH fails here, before the bar is drawn
    select_rows(filter, p)
    with stage(None if as_json else Reporter(err_console), "logs", n) as bar:
        result = benchmark_logs(paths, filter, p, m, progress=lambda k, total, trial: bar.update(k), calibration=cal)
    if as_json:
        print_json(result.to_json())
        return
    _print_summary(result, "logs")
    for group in result.group_names:
        _print_group_trials(result, group)
    offsets = sorted({t.trial for t in result.trials if t.heading_offset is not None})
    say("metric: q_err = q_est ⊗ q_true⁻¹ (earth frame), every sample with a truth (BROAD: movement); "
        + (f"truth frame not north-aligned in {len(offsets)} of {len(set(t.trial for t in result.trials))} logs: "
           "heading offset estimated per run and removed (--json: heading_offset)" if offsets
           else "no heading offset removed") + "; best = lowest mean heading RMSE")
    for w in result.warnings:
        say(f"warning: {w}", err=True)


def _trials_of(result, group: str) -> list[str]:
    """The trial names of ``group``, in the order they were scored (by file name)."""
    return list(dict.fromkeys(t.trial for t in result.trials if t.group == group))


def _trial_number_and_words(trial: str, group: str) -> tuple[str, str]:
    """A BROAD trial name split for a narrow table: ``02_undisturbed_slow_rotation_B`` →
    (``02``, ``slow rotation B``). The group word goes (the table is the group's), and the
    rest is words, so that a narrow terminal wraps it between words instead of cutting one.
    A name without a leading number is kept whole."""
    from ..benchmark import GROUP_DISTURBED, GROUP_UNDISTURBED  # numpy: not for --help

    number, sep, rest = trial.partition("_")
    if not sep or not number.isdigit():
        return trial, ""
    for word in ("undisturbed_", "disturbed_"):
        if rest.startswith(word) and group in (GROUP_UNDISTURBED, GROUP_DISTURBED):
            rest = rest[len(word):]
            break
    return number, rest.replace("_", " ")


def _filter_header(label: str) -> str:
    """``thesis[tab4]`` over two lines (``thesis`` / ``[tab4]``): the trial table's
    columns are as narrow as their numbers."""
    name, bracket, rest = label.partition("[")
    return escape(f"{name}\n[{rest}" if bracket else label)


def _print_summary(result, what: str = "BROAD") -> None:
    """Filters × groups: the mean heading, inclination and total RMSE over each group's trials."""
    say(f"{what}: RMSE in deg, mean over each group's trials")
    table = _listing()
    table.add_column("group")
    table.add_column("filter", no_wrap=True)
    for metric in ("heading", "inclination", "total"):
        table.add_column(metric, justify="right", no_wrap=True)
    table.add_column("", no_wrap=True)
    groups = result.group_names
    for k, group in enumerate(groups):
        best = result.best(group)
        count = len(_trials_of(result, group))
        rows = [g for g in result.groups if g.group == group]
        for j, g in enumerate(rows):
            # the group's name, then its number of trials under it: a column no wider than the name
            label = {0: group, 1: f"({count} trial{'s' if count != 1 else ''})"}.get(j, "")
            table.add_row(escape(label), escape(g.filter), _fmt(g.heading_rmse, 2), _fmt(g.inclination_rmse, 2),
                          _fmt(g.total_rmse, 2), "best" if g.filter == best else "",
                          end_section=j == len(rows) - 1 and k < len(groups) - 1)
    _print_table(table)


def _trial_table(result, group: str, filters: list[str], *, names: bool = True) -> Table:
    """Trials as rows, ``filters`` as columns: the heading RMSE (deg), each trial's lowest in
    bold; ``names``: a last column with the trial's name as words."""
    table = _listing()
    table.add_column("trial", no_wrap=True)
    for f in filters:
        table.add_column(_filter_header(f), justify="right", no_wrap=True)
    if names:
        table.add_column("")  # wrapped between words where narrow
    scores = {(t.trial, t.filter): t.heading_rmse for t in result.trials if t.group == group}
    for trial in _trials_of(result, group):
        number, words = _trial_number_and_words(trial, group)
        values = [scores[trial, f] for f in filters]
        finite = [v for v in values if math.isfinite(v)]
        lowest = min(finite) if finite else None
        cells = [f"[bold]{_fmt(v, 2)}[/]" if v == lowest else _fmt(v, 2) for v in values]
        table.add_row(escape(number), *cells, *([escape(words)] if names else []))
    return table


def _print_group_trials(result, group: str) -> None:
    """The heading RMSE of every trial of ``group``, trials as rows and filters as columns;
    filters that do not fit beside each other at the terminal's width go on to another
    table with the same rows."""
    from rich.measure import Measurement

    longest_word = max((len(w) for tr in _trials_of(result, group)
                        for w in _trial_number_and_words(tr, group)[1].split()), default=0)

    def fits(filters: list[str]) -> bool:
        # the numbers never wrap: their table's natural width, a column gap (rule and padding) and room for
        # the names' longest word
        numbers = _trial_table(result, group, filters, names=False)
        return Measurement.get(console, console.options, numbers).maximum + 2 + longest_word <= console.width

    chunks: list[list[str]] = []
    for f in (g.filter for g in result.groups if g.group == group):
        if chunks and fits([*chunks[-1], f]):
            chunks[-1].append(f)
        else:
            chunks.append([f])
    count = len(_trials_of(result, group))
    say("")
    say(f"{group}: heading RMSE per trial ({count}), deg")
    for chunk in chunks:
        _print_table(_trial_table(result, group, chunk))


def _print_wide(result) -> None:
    """One table per group, a column per trial (heading RMSE) and the group's means, at the
    table's natural width."""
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
        _print_table(table, natural=True)
