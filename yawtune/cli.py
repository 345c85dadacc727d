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
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from . import __version__
from .errors import YawtuneError

app = typer.Typer(
    name="yawtune",
    help="Replay, score, tune and emulate the AQopter18 magnetic yaw-drift compensation filter.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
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


def _thesis_numbers(numbers: dict) -> str:
    return "; ".join(f"{k.replace('_', ' ')}: {v}" for k, v in numbers.items())


@app.command()
def scenarios(
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")] = False,
) -> None:
    """List the emulated experiments of the thesis (one scenario per figure)."""
    from .emulator import list_scenarios

    emit([s.summary() for s in list_scenarios()], as_json, _render_scenarios)


def _render_scenarios(items: list[dict]) -> None:
    table = Table(title="Emulated experiments of the thesis — yawtune emulate NAME [--seed S]", show_lines=True)
    table.add_column("name", no_wrap=True, style="bold")
    table.add_column("figure", no_wrap=True)
    table.add_column("duration", justify="right", no_wrap=True)
    table.add_column("what happens")
    table.add_column("thesis reports")
    for s in items:
        table.add_row(
            s["name"],
            f"{s['figure']}\n{s['section']}\n{s['preset']}",
            f"{s['duration']:g} s",
            escape(s["description"]),
            escape(_thesis_numbers(s["thesis"])),
        )
    console.print(table)


@app.command()
def emulate(
    name: Annotated[str | None, typer.Argument(help="Scenario (see `yawtune scenarios`).", show_default=False)] = None,
    seed: Annotated[int, typer.Option("--seed", help="Random seed: the same seed gives the same file.")] = 0,
    duration: Annotated[
        float | None, typer.Option("--duration", help="Seconds (default: the scenario's own, as in the thesis).")
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="CSV to write (default: NAME.csv); the JSON sidecar goes beside it."),
    ] = None,
    dialect: Annotated[
        str, typer.Option("--dialect", help="de: ';' and decimal comma; en: ',' and decimal point.")
    ] = "de",
    all_dir: Annotated[
        Path | None,
        typer.Option("--all", help="Write every scenario into this directory (the short durations of logs/)."),
    ] = None,
    full: Annotated[bool, typer.Option("--full", help="With --all: each scenario's full thesis duration.")] = False,
) -> None:
    """Emulate an experiment of the thesis: an I8QuatPlay CSV with ground truth and a sidecar."""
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
        console.print(f"wrote {len(paths)} logs (CSV + JSON sidecar) to {all_dir}", markup=False, highlight=False)
        return
    if full:
        raise YawtuneError("--full goes with --all DIR; for one scenario use --duration")
    if name is None:
        raise YawtuneError("give a scenario NAME (see `yawtune scenarios`) or --all DIR")
    sc = get_scenario(name)
    out = out if out is not None else Path(f"{name}.csv")
    if out.is_dir():
        raise YawtuneError(f"--out {out}: is a directory; give a file name such as {out / (name + '.csv')}")
    log = run_emulation(name, seed=seed, duration=duration)
    path = write_log(log, out, dialect=dialect)
    console.print(
        f"wrote {path} and {path.with_suffix('.json').name}: {sc.name} ({sc.figure}, {sc.section}), "
        f"seed {seed}, {len(log) / log.rate:g} s, {len(log)} samples",
        markup=False,
        highlight=False,
    )


def _fmt(v, digits: int = 3) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)


def _print_table(table: Table) -> None:
    """Print ``table`` at least at its natural width: a narrow console (80 columns when the
    output is piped) would otherwise cut numbers short ("-10.…")."""
    import io

    from rich.cells import cell_len

    probe = Console(width=10_000, file=io.StringIO(), color_system=None)
    probe.print(table)
    natural = max((cell_len(line.rstrip()) for line in probe.file.getvalue().splitlines()), default=0)
    if natural <= console.width:
        console.print(table)
    else:  # Console.print(width=…) cannot go beyond the console's own width
        Console(
            width=natural,
            file=console.file,
            color_system=console.color_system,
            force_terminal=console.is_terminal,
            no_color=console.no_color,
        ).print(table)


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
            "--set", metavar="NAME=VALUE", help="Override a parameter: name=value (repeatable, applies to every set)."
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
    attitude: Annotated[
        str,
        typer.Option("--attitude", metavar="SOURCE",
                     help="Tilt: auto (onboard roll/pitch, else VQF 6D), onboard, or vqf6d."),
    ] = "auto",
    mapping: MappingOpt = None,
    rate: RateOpt = None,
    fix_gaps: FixGapsOpt = False,
) -> None:
    """Re-run filters over a logged flight and score the heading drift."""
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
    emit(result, as_json, lambda r: _render_replay(r, out, plot))


def _render_replay(result, out, plot) -> None:
    log = result.log
    table = Table(
        title=escape(f"{log.source} — {len(log)} samples, {log.duration:.1f} s, reference: {result.reference.label}"),
        title_justify="left",
    )
    table.add_column("filter")
    for col, unit in (
        ("drift", "deg"),
        ("drift_rate", "deg/min"),
        ("rmse", "deg"),
        ("max_abs", "deg"),
        ("rmse_abs", "deg"),
    ):
        table.add_column(escape(f"{col}\n[{unit}]"), justify="right")
    detection = any("precision" in r.scores for r in result.runs)
    if detection:
        for col in ("detections", "precision", "recall", "not ready"):
            table.add_column(col, justify="right")
    onboard = any("max_diff_onboard" in r.scores for r in result.runs)
    if onboard:
        table.add_column(escape("vs onboard\n[deg]"), justify="right")
    for r in result.runs:
        s = r.scores
        row = [r.label] + [_fmt(s.get(k)) for k in ("drift", "drift_rate", "rmse", "max_abs", "rmse_abs")]
        if detection:
            nr = s.get("not_ready")
            row += [
                _fmt(s.get("detections")),
                _fmt(s.get("precision"), 2),
                _fmt(s.get("recall"), 2),
                "–" if nr is None else f"{100 * nr:.1f} %",
            ]
        if onboard:
            md = s.get("max_diff_onboard")
            row.append("–" if md is None else f"{md:.1e}")
        table.add_row(*[escape(c) for c in row])
    _print_table(table)
    for w in log.meta.get("warnings", []):
        err_console.print(f"warning: {w}", markup=False, highlight=False, soft_wrap=True)
    if not result.reference.validated:
        err_console.print(
            "note: scored against the magnetometer over the whole log; restrict with --clean or "
            "--checkpoint where you know the field was undisturbed",
            markup=False,
            highlight=False,
            soft_wrap=True,
        )
    if out:
        console.print(f"wrote {out}", markup=False, highlight=False, soft_wrap=True)
    if plot:
        console.print(f"wrote {plot}", markup=False, highlight=False, soft_wrap=True)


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
    mapping: MappingOpt = None,
    rate: RateOpt = None,
) -> None:
    """Magnetometer hard/soft iron (min/max and ellipsoid) and gyro bias from a rotation log."""
    from .calibration import calibrate as run_calibration, check_method

    check_method(method)
    log = _load(log_path, mapping, rate, False)
    res = run_calibration(log.mag(), log.gyro(), source=str(log_path))
    chosen = res.choose(method)
    if out:
        chosen.write(out, comment=f"yawtune calibration from {log_path} ({method})", param="out")
    if as_json:
        print_json(res.to_json(written=out))
        return
    _render_calibration(res, len(log), method, out)


def _render_calibration(res, samples: int, method: str, out: Path | None) -> None:
    mm, ell = res.minmax, res.ellipsoid
    table = Table(title=escape(f"{res.source}: {samples} samples"), title_justify="left")
    table.add_column("")
    for c in ("x", "y", "z", "|B| spread [G]"):
        table.add_column(escape(c), justify="right")
    v = lambda a: [f"{x:+.4f}" for x in a]  # noqa: E731
    table.add_row("gyro bias [deg/s]", *v(mm.gyro_bias), "")
    table.add_row("raw field", "", "", "", f"{res.spread_raw:.4f}")
    table.add_row("hard iron, min/max (Max+Min)/2 [G]", *v(mm.hard_iron), f"{res.spread_minmax:.4f}")
    table.add_row("thesis Glg. 14 (Max−Min)/2 [G] (erratum: a scale)", *v(res.half_range), "")
    if ell is not None:
        table.add_row("hard iron, ellipsoid [G]", *v(ell.hard_iron), f"{res.spread_ellipsoid:.4f}")
        for i, row in enumerate(ell.soft_iron):
            table.add_row("soft iron, ellipsoid" if i == 0 else "", *[f"{x:.4f}" for x in row], "")
    console.print(table)
    if ell is None:
        err_console.print(f"note: no ellipsoid fit: {res.ellipsoid_error}", markup=False, highlight=False)
    if out:
        console.print(f"wrote {out} ({method})", markup=False, highlight=False)


@app.command()
def columns(
    log_path: LogArg,
    mapping: MappingOpt = None,
    rate: RateOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Show how each column of a file would be read (name, unit, scale)."""
    from .io.columns import describe

    emit(describe(log_path, mapping=mapping, rate=rate), as_json, _render_columns)


def _render_columns(info: dict) -> None:
    console.print(f"{info['file']}: {info['format']}", markup=False, highlight=False, soft_wrap=True)
    table = Table(show_header=True)
    for c in ("#", "source", "read as", "unit", "scale", "how"):
        table.add_column(c)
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
        console.print(line, markup=False, highlight=False, soft_wrap=True)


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
        typer.Argument(help="Training logs (CSV or .hdf5). Default: the thesis suite.", show_default=False),
    ] = None,
    suite: Annotated[
        str | None, typer.Option("--suite", help="Emulated suite to tune on: thesis (the default without LOGS).")
    ] = None,
    trials: Annotated[
        int,
        typer.Option(
            "--trials", "-n", help="Finished trials the study should have (a rerun continues; raise it to extend)."
        ),
    ] = 100,
    objective: Annotated[
        str, typer.Option("--objective", help="rmse, drift (|drift|) or max_abs, mean over the logs.")
    ] = "rmse",
    second_objective: Annotated[
        str | None, typer.Option("--second-objective", help="not_ready or lag: a second objective, for a Pareto front.")
    ] = None,
    param: Annotated[
        list[str] | None,
        typer.Option("--param", help="name=LOW:HIGH to search a range, name=VALUE to fix (repeatable)."),
    ] = None,
    period: Annotated[
        int | None, typer.Option("--period", help="Filter period in samples (fixed; default 10).")
    ] = None,
    filter_name: Annotated[
        str, typer.Option("--filter", help="Filter to tune: thesis, reject or concept1.")
    ] = "thesis",
    holdout: Annotated[
        list[str] | None,
        typer.Option("--holdout", help="Suite: scenario held out entirely. LOGS: a held-out log file (repeatable)."),
    ] = None,
    scenario: Annotated[
        list[str] | None, typer.Option("--scenario", help="Suite: use only these scenarios (repeatable).")
    ] = None,
    train_seeds: Annotated[str | None, typer.Option("--train-seeds", help="Suite: training seeds, e.g. 1,2,3.")] = None,
    heldout_seeds: Annotated[
        str | None, typer.Option("--heldout-seeds", help="Suite: held-out seeds, e.g. 101,102.")
    ] = None,
    duration: Annotated[
        float | None, typer.Option("--duration", help="Suite: seconds per emulated log (default: each scenario's own).")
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
            help="reports/yawtune.db (SQLite, default), a .log/journal:PATH journal file, or a database URL.",
        ),
    ] = None,
    study: Annotated[str | None, typer.Option("--study", help="Study name; an existing study is resumed.")] = None,
    workers: Annotated[int, typer.Option("--workers", "-j", help="Worker processes on the one study.")] = 1,
    sampler: Annotated[str, typer.Option("--sampler", help="tpe, gp, cmaes or random.")] = "tpe",
    seed: Annotated[int | None, typer.Option("--seed", help="Sampler seed (worker i uses seed+i).")] = None,
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Best parameters as TOML (replay --params reads it).")
    ] = Path("reports/best_params.toml"),
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON summary object.")] = False,
    no_progress: Annotated[bool, typer.Option("--no-progress", help="No progress bar.")] = False,
) -> None:
    """Tune the thresholds and the mean-filter size with Optuna, with held-out scores."""
    from . import tuning
    from .scoring import parse_checkpoints, parse_windows

    space = tuning.parse_space(param, period)
    data = tuning.training_set(
        logs,
        suite=suite,
        holdout=holdout,
        scenarios=scenario,
        # with LOGS a seed list is refused whatever it holds: parse it only for a suite
        train_seeds=train_seeds if logs else _seeds(train_seeds, "--train-seeds"),
        heldout_seeds=heldout_seeds if logs else _seeds(heldout_seeds, "--heldout-seeds"),
        duration=duration,
        clean=parse_windows(clean),
        checkpoints=parse_checkpoints(checkpoint),
        announce=None if as_json else _print_suite,
    )
    train, held = data.train, data.heldout
    if not as_json:
        console.print(f"search: {space.describe()}", markup=False, highlight=False, soft_wrap=True)
        console.print(
            f"storage: {tuning.describe_storage(storage)}; {len(train)} training and {len(held)} "
            f"held-out logs; {workers} worker(s), sampler {sampler}",
            markup=False,
            highlight=False,
            soft_wrap=True,
        )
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
        out=out,
        suite=data.suite,
        console=None if (as_json or no_progress) else err_console,
        build=data.source,
    )
    emit(summary, as_json, _render_optimise)
    if summary.interrupted:
        raise typer.Exit(130)


def _print_suite(suite) -> None:
    console.print(suite.describe(), markup=False, highlight=False, soft_wrap=True)


def _render_optimise(s) -> None:
    """The result of ``optimise`` (a :class:`~yawtune.tuning.OptimiseResult`) as a table and notes."""
    unit = s.unit
    obj = s.objective + (" (|drift|)" if s.objective == "drift" else "")
    n = s.trials
    console.print(
        f"study {s.study}: {n.finished} finished trials ({n.this_run} this run"
        + (f", {n.failed} failed" if n.failed else "")
        + ")",
        markup=False,
        highlight=False,
        soft_wrap=True,
    )
    table = Table(
        title=escape(f"{obj} [{unit}], mean over the logs"),
        title_justify="left",
        title_style="bold",
        caption="thresholds per filter period: th_gyro deg, th_norm G, th_diff deg; mean_size in samples; "
        "gap = held-out − train",
        caption_justify="left",
    )
    table.add_column("set", no_wrap=True)
    for c in ("th_gyro", "th_norm", "th_diff", "mean_size"):
        table.add_column(c, justify="right", no_wrap=True)
    splits = [k for k in (s.table[0].by_split if s.table else {}) if k != "train"]
    table.add_column("train", justify="right")
    table.add_column("held-out", justify="right")
    if len(splits) > 1:
        for k in splits:
            table.add_column(escape(k), justify="right")
    table.add_column("gap", justify="right")
    second = s.second_objective
    if second:
        table.add_column(escape(f"{second} train"), justify="right")
    for r in s.table:
        p = r.params
        row = [
            r.name,
            f"{p['th_gyro']:.4g}",
            f"{p['th_norm']:.4g}",
            f"{p['th_diff']:.4g}",
            str(p["mean_size"]),
            _fmt(r.train),
            _fmt(r.heldout),
        ]
        if len(splits) > 1:
            row += [_fmt(r.by_split.get(k)) for k in splits]
        row.append("–" if r.gap is None else f"{r.gap:+.3f}")
        if second:
            row.append(_fmt((r.second_by_split or {}).get("train")))
        table.add_row(*[escape(c) for c in row])
    _print_table(table)
    g = s.heldout_gain
    if g:
        pct = "" if g.gain_pct is None else f" ({g.gain_pct:+.1f} %)"
        console.print(
            f"held-out gain over the best thesis preset ({g.best_preset}): {g.gain:+.3f} {unit}{pct}",
            markup=False,
            highlight=False,
            soft_wrap=True,
        )
    imp = s.importances
    if isinstance(imp, dict):
        console.print(
            "importances: " + ", ".join(f"{k} {v:.2f}" for k, v in imp.items()),
            markup=False,
            highlight=False,
            soft_wrap=True,
        )
    elif imp:
        console.print(f"importances: {imp}", markup=False, highlight=False, soft_wrap=True)
    if s.pareto_front:
        console.print(
            f"Pareto front ({s.objective}, {second}): "
            + "; ".join(f"#{t.trial} {t.values[0]:.3f}/{t.values[1]:.3g}" for t in s.pareto_front[:10]),
            markup=False,
            highlight=False,
            soft_wrap=True,
        )
    if s.params_file:
        console.print(
            f"wrote {s.params_file} (yawtune replay LOG --params {s.params_file})",
            markup=False,
            highlight=False,
            soft_wrap=True,
        )
    if s.trials_per_s:
        console.print(
            f"{n.this_run} trials in {s.elapsed_s:.1f} s ({s.trials_per_s:.1f} trials/s)",
            markup=False,
            highlight=False,
            soft_wrap=True,
        )
    more = (
        f"continue it: yawtune optimise … --study {s.study} --trials {n.target}"
        if s.interrupted
        else f"extend it: yawtune optimise … --study {s.study} --trials N (N > {n.finished})"
    )
    console.print(
        f"to {more}" + ("" if s.storage == "reports/yawtune.db" else f" --storage {s.storage}"),
        markup=False,
        highlight=False,
        soft_wrap=True,
    )
    if s.interrupted:
        err_console.print(
            "interrupted: finished trials are kept in the study", markup=False, highlight=False, soft_wrap=True
        )


study_app = typer.Typer(help="Read optimisation studies back (list, show).", no_args_is_help=True)
app.add_typer(study_app, name="study")
StorageOpt = Annotated[str | None, typer.Option("--storage", help="Study storage (default reports/yawtune.db).")]


@study_app.command("list")
def study_list(
    storage: StorageOpt = None, as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False
) -> None:
    """List the studies in a storage."""
    from .tuning import describe_storage, list_studies

    emit(list_studies(storage), as_json,
         lambda studies: _render_studies(studies, describe_storage(storage)))


def _render_studies(studies, where: str) -> None:
    table = Table(title=escape(f"studies in {where}"), title_justify="left")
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
    name: Annotated[str, typer.Argument(help="Study name.")],
    storage: StorageOpt = None,
    top: Annotated[int, typer.Option("--top", help="How many of the best trials to list.")] = 10,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Show one study: configuration, trial counts, best trials, importances."""
    from .tuning import show_study

    emit(show_study(name, storage, top), as_json, _render_study)


def _render_study(s) -> None:
    """One study (a :class:`~yawtune.tuning.StudyDetail`) as lines and a table."""
    cfg = s.config
    console.print(
        f"study {s.study} in {s.storage}: " + ", ".join(f"{k} {v}" for k, v in s.counts.items()),
        markup=False,
        highlight=False,
        soft_wrap=True,
    )
    if cfg:
        console.print(
            f"filter {cfg.get('filter')}, objective {cfg.get('objective')}"
            + (f" + {cfg['second_objective']}" if cfg.get("second_objective") else "")
            + f", {len(cfg.get('train', []))} training logs"
            + (f", suite {cfg['suite']['name']}" if cfg.get("suite") else ""),
            markup=False,
            highlight=False,
            soft_wrap=True,
        )
    table = Table(title="best trials", title_justify="left")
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
    console.print(
        "importances: " + (", ".join(f"{k} {v:.2f}" for k, v in imp.items()) if isinstance(imp, dict) else imp),
        markup=False,
        highlight=False,
        soft_wrap=True,
    )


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
    """Heading, inclination and total RMSE per trial and group (BROAD metric, movement phase)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from .benchmark import benchmark_broad, broad_trials, select_rows
    from .filters.params import FilterParams

    from .calibration import Calibration

    p = FilterParams.from_toml(params) if params else None
    cal = Calibration.from_toml(calibration) if calibration else None
    n = len(broad_trials(directory))  # a bad DIR fails here, before the bar is drawn
    select_rows(filter, p)
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=err_console, transient=True) as bar:
        task = bar.add_task("BROAD trials", total=n)
        result = benchmark_broad(directory, filter, p, calibration=cal,
                                 progress=lambda k, total, trial: bar.update(task, completed=k, description=trial))
    if as_json:
        print_json(result.to_json())
        return
    trials = list(dict.fromkeys(t.trial for t in result.trials))
    for group in result.group_names:
        names = [tr for tr in trials if any(t.trial == tr and t.group == group for t in result.trials)]
        best = result.best(group)
        table = Table(title=f"{group} ({len(names)} trial{'s' if len(names) != 1 else ''}): RMSE in deg",
                      title_justify="left")
        table.add_column("filter")
        for tr in names:
            table.add_column(escape(f"{tr.split('_', 1)[0]} heading"), justify="right")
        for c in ("heading", "inclination", "total"):
            table.add_column(f"mean {c}", justify="right")
        table.add_column("")
        for g in (g for g in result.groups if g.group == group):
            by_trial = {t.trial: t for t in result.trials if t.group == group and t.filter == g.filter}
            table.add_row(escape(g.filter), *[_fmt(by_trial[tr].heading_rmse, 2) for tr in names],
                          _fmt(g.heading_rmse, 2), _fmt(g.inclination_rmse, 2), _fmt(g.total_rmse, 2),
                          "best" if g.filter == best else "")
        _print_table(table)
    console.print("metric: q_err = q_est ⊗ q_true⁻¹ (earth frame), movement samples, no heading offset removed; "
                  "best = lowest mean heading RMSE", markup=False, highlight=False, soft_wrap=True)


# ---- yawtune report (issue 8): self-contained, appended at the end ---------------------------
@app.command()
def report(
    out: Annotated[Path, typer.Option("--out", "-o", metavar="FILE.pdf",
                                      help="PDF to write (PNGs go to figures/ beside it).")] = Path(
        "reports/evaluation.pdf"),
    study: Annotated[str | None, typer.Option("--study", metavar="NAME",
                                              help="Optimised set from this study (default storage).")] = None,
    params: Annotated[Path | None, typer.Option("--params", metavar="P.toml",
                                                help="Optimised set from this TOML file.")] = None,
    logs: Annotated[list[Path] | None, typer.Option("--logs", metavar="LOG",
                                                    help="A user log: adds a replay page (repeatable).")] = None,
    broad: Annotated[Path | None, typer.Option("--broad", metavar="DIR", help="BROAD data directory.")] = None,
    seed: Annotated[int, typer.Option("--seed", help="First emulator seed (the report uses 5, --quick 2).")] = 1,
    quick: Annotated[bool, typer.Option("--quick", help="Fewer seeds and a shorter study (< 30 s).")] = False,
) -> None:
    """Write the PDF evaluation report: thesis figures, summary table, errata, optimisation."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from .report.document import build_report

    if study is not None and params is not None:
        fail("give either --study NAME or --params P.toml, not both")
    with Progress(TextColumn("{task.description:<16}"), BarColumn(), TimeElapsedColumn(), console=err_console,
                  transient=True) as bar:
        task = bar.add_task("report", total=1.0)

        def progress(stage: str, fraction: float) -> None:
            bar.update(task, completed=fraction, description=stage)

        result = build_report(out, study=study, params=params, logs=tuple(logs or ()), broad=broad, seed=seed,
                              quick=quick, progress=progress)
    console.print(f"wrote {result.pdf} ({len(result.pages)} pages, {len(result.figures)} PNGs in "
                  f"{result.figures[0].parent if result.figures else '-'}) in {result.elapsed_s:.1f} s; seeds "
                  f"{result.seeds[0]}–{result.seeds[-1]}", markup=False, highlight=False, soft_wrap=True)
