"""``yawtune replay``: re-run filters over a log and score the heading drift."""

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from .common import (FixGapsOpt, InstanceOpt, LogArg, MappingOpt, RateOpt, StrictTimeOpt, _check_outputs, _fmt, _load,
                     _print_table, app, emit, say)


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
    instance: InstanceOpt = None,
    strict_time: StrictTimeOpt = False,
) -> None:
    """Re-run filters over a logged flight and score the heading drift.

    Example: yawtune replay logs/static_magnet.csv -f gyro -f thesis -p tab4 -p tab6
    """
    from ..calibration import Calibration
    from ..filters import DEFAULT_FILTERS
    from ..filters.params import FilterParams
    from ..replay import check_replay_path, default_params, replay as run_replay, write_replay
    from ..scoring import parse_checkpoints, parse_windows

    # check output names before the work, so a bad one does not leave the other written
    if out:
        check_replay_path(out, param="out")
    if plot:
        from ..report.figures import check_figure_path

        check_figure_path(plot, param="plot")
    _check_outputs({"out": out, "plot": plot}, [log_path, mapping, calibration, *(params or [])])
    log = _load(log_path, mapping, rate, fix_gaps, instance, strict_time)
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
        keep_outputs=bool(out or plot),  # the per-sample outputs only for --out and --plot: a long log's memory
    )
    if out:
        write_replay(result, out, param="out")
    if plot:
        from ..report.figures import replay_figure, save_figure

        save_figure(replay_figure(result), plot, param="plot")
    emit(result, as_json, lambda r: _render_replay(r, out, plot, wide))


#: replay's score columns: (key in the scores, header, unit, digits, in the compact default)
_REPLAY_COLUMNS = (
    ("drift", "drift", "deg", 3, True),
    ("drift_rate", "drift_rate", "deg/min", 3, False),
    ("rmse", "rmse", "deg", 3, True),
    ("max_abs", "max_abs", "deg", 3, True),
    ("rmse_abs", "rmse_abs", "deg", 3, False),
    ("heading_offset", "offset", "deg", 2, False),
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
    detections, not ready; rmse_abs against a north-aligned truth); ``wide`` adds
    drift_rate, rmse_abs, precision, recall and the largest difference to the logged
    onboard heading."""
    log = result.log
    ref = result.reference
    frame = "; truth frame: offset estimated per run (rmse_abs after removing it)" if ref.find_offset else ""
    say(f"{log.source} — {len(log)} samples, {log.duration:.1f} s, reference: {ref.label}{frame}")
    scored = [set(r.scores) for r in result.runs]
    columns = []
    # against a north-aligned truth (BROAD) the error with no offset removed is the benchmark's
    # heading RMSE and what optimise minimises there (objective auto): in the compact table too
    # (an orientation truth whose frame's heading is unknown: rmse_abs after removing the
    # offset estimated per run, and the offset)
    for key, header, unit, digits, compact in _REPLAY_COLUMNS:
        if not (compact or wide or (key in ("rmse_abs", "heading_offset") and ref.wrap_abs)):
            continue
        if key == "heading_offset" and not ref.find_offset:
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
    more = "--wide; every number: --json"
    if not _print_table(table, natural=wide, more=more) and not wide:
        say(f"more columns: {more}")
    for w in result.warnings:
        say(f"warning: {w}", err=True)
    if not result.reference.validated:
        say("note: scored against the magnetometer over the whole log; restrict with --clean or "
            "--checkpoint where you know the field was undisturbed", err=True)
    if out:
        say(f"wrote {out}")
    if plot:
        say(f"wrote {plot}")
