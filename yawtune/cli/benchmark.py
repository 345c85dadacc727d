"""``yawtune benchmark broad``: score filters on BROAD with its own metric (issue 9)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from .common import _fmt, _print_table, app, err_console, print_json, say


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
    for w in result.warnings:  # (with --json they are in its "warnings")
        say(f"warning: {w}", err=True)
