"""``yawtune optimise``: tune the filter with Optuna (design §9; the work is in yawtune.tuning)."""

import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from .common import (MappingOpt, StrictTimeOpt, _check_outputs, _fmt, _print_table, app, emit, err_console, fail, say,
                     say_command, variants_text)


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
        str, typer.Option("--objective", metavar="NAME",
                          help="auto, rmse, rmse_abs, drift (|drift|) or max_abs, mean over the logs. auto: "
                               "rmse_abs (the benchmark's heading RMSE) on logs with an orientation truth "
                               "(BROAD), else rmse.")
    ] = "auto",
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
    cv: Annotated[
        int | None,
        typer.Option("--cv", metavar="K",
                     help="Cross-validate first over K folds of whole training logs (K ≥ logs: leave one out); "
                          "the preset is written if the tuned set does not beat it."),
    ] = None,
    aggregate: Annotated[
        str, typer.Option("--aggregate", metavar="NAME",
                          help="How the per-log scores combine: mean, max, or cvar (mean of the worst half).")
    ] = "mean",
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON summary object.")] = False,
    no_progress: Annotated[
        bool, typer.Option("--no-progress", help="No progress (a bar on a terminal, else a line every 5 s).")
    ] = False,
    strict_time: StrictTimeOpt = False,
    mapping: MappingOpt = None,
) -> None:
    """Tune the thresholds and the mean-filter size with Optuna, with held-out scores.

    Example: yawtune optimise --suite thesis --trials 200 --study mine
    """
    from .. import tuning
    from ..scoring import parse_checkpoints, parse_windows

    from ..tuning.progress import Reporter
    from ..tuning.samplers import check_seed

    from ..tuning.cv import check_folds
    from ..tuning.objective import check_aggregate

    tuning.check_objective_choice(objective, second_objective)  # before any log is read
    tuning.check_study_name(study)
    check_aggregate(aggregate)
    if cv is not None:
        check_folds(cv, 2, param="cv")  # K ≥ 2 now; against the number of logs once they are read
    space = tuning.parse_space(param, period)
    crowded = tuning.check_run(trials, workers)  # --trials 0, --workers 0: refused before the logs load
    check_seed(seed, workers=workers)  # before the suite is emulated
    _check_outputs({"out": out}, [*(logs or []), *((holdout or []) if logs else []), mapping], more={
        "storage": tuning.storage_file(storage)})  # a journal named like a log would be appended to
    tuning.check_storage(storage)  # in memory, read-only, a database of the user's: before the suite is emulated
    reporter = None if (as_json or no_progress) else Reporter(err_console)
    if crowded:
        say(f"warning: {crowded}", err=True)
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
        strict_time=strict_time,
        mapping=mapping,
    )
    train, held = data.train, data.heldout
    objective, space = tuning.resolve_objective(objective, train, space)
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
        aggregate=aggregate,
        cv=cv,
    )
    emit(summary, as_json, _render_optimise)
    for w in summary.warnings or ():
        say(f"warning: {w}", err=True)
    if summary.interrupted:
        raise typer.Exit(130)


_LOGS_COLUMN = 24  # characters of held-out log names a fold's row shows; longer: a legend above the table


def _render_cv(cv) -> None:
    """A cross-validation (:class:`~yawtune.tuning.records.CrossValidation`): its chosen
    configuration fold by fold against the presets, mean and sd over the logs, the other
    configurations' scores, and the verdict."""
    from pathlib import PurePath

    chosen = cv.chosen_configuration
    loo = all(len(f.heldout) == 1 for f in chosen.folds)
    say(f"cross-validation, {cv.folds} folds of whole logs" + (" (leave one log out)" if loo else "")
        + f", {cv.trials} trials each, aggregate {cv.aggregate}; {cv.objective} [{cv.unit}] on each fold's "
        "held-out logs:")
    names = {f.fold: ", ".join(PurePath(x).name for x in f.heldout) for f in chosen.folds}
    # long file names (BROAD's are 30 characters) would fold in the column: listed above instead
    legend = max(len(v) for v in names.values()) > _LOGS_COLUMN
    if legend:
        for fold, logs in names.items():
            say(f"  fold {fold}: {logs}")
    table = Table()
    table.add_column("fold", justify="right", no_wrap=True)
    if not legend:
        table.add_column("held-out logs")
    table.add_column("tuned", justify="right", no_wrap=True)
    for p in cv.presets:
        table.add_column(escape(p.name), justify="right", no_wrap=True)
    for f in chosen.folds:
        table.add_row(str(f.fold), *([] if legend else [escape(names[f.fold])]), _fmt(f.tuned),
                      *[_fmt(v) for v in f.presets])
    n = chosen.tuned.n
    table.add_row(f"mean ({n} logs)" if legend else "", *([] if legend else [escape(f"mean over {n} logs")]),
                  _fmt(chosen.tuned.mean), *[_fmt(p.score.mean) for p in cv.presets])
    table.add_row("sd" if legend else "", *([] if legend else ["sd"]), _fmt(chosen.tuned.sd),
                  *[_fmt(p.score.sd) for p in cv.presets])
    _print_table(table)
    if len(cv.configurations) > 1:
        say("configurations, cross-validated: " + "; ".join(
            f"{c.label} {c.tuned.text()}" + (" (chosen)" if c.label == cv.chosen else "") for c in cv.configurations))
    say(cv.verdict.line)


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


def _count(v) -> str:
    """A count in samples as it is (36), one in seconds (timing = seconds) to 4 digits: the
    JSON keeps the whole float."""
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _render_optimise(s) -> None:
    """The result of ``optimise`` (a :class:`~yawtune.tuning.OptimiseResult`) as a table and notes."""
    unit = s.unit
    obj = s.objective + (" (|drift|)" if s.objective == "drift" else "")
    n = s.trials
    say(f"study {s.study}: {n.finished} finished trials ({n.this_run} this run"
        + (f", {n.failed} failed" if n.failed else "")
        + ")")
    seconds = any(r.params.get("timing") == "seconds" for r in s.table)  # tuned with --param timing=seconds
    say("the sets (thresholds per filter period" + ("; a set marked (s): per second, mean_size in s" if seconds
                                                     else "") + "):")
    sets = Table()
    sets.add_column("set", no_wrap=True)
    for c, u in (("th_gyro", "deg"), ("th_norm", "G"), ("th_diff", "deg"), ("mean_size", "samples")):
        sets.add_column(escape(f"{c}\n[{u}]"), justify="right", no_wrap=True)
    # the variant switches of each set (the chosen configuration's, the presets' under them)
    switched = [r.variants or [] for r in s.table]
    if any(switched):
        sets.add_column("variants")
    for r, on in zip(s.table, switched, strict=True):
        p = r.params
        name = r.name + (" (s)" if p.get("timing") == "seconds" else "")
        sets.add_row(*[escape(c) for c in (name, f"{p['th_gyro']:.4g}", f"{p['th_norm']:.4g}",
                                           f"{p['th_diff']:.4g}", _count(p["mean_size"]))],
                     *([escape(", ".join(on) or "–")] if any(switched) else []))
    _print_table(sets)
    if s.best is not None:
        from ..filters.params import FilterParams

        variants = variants_text(FilterParams.from_dict(s.best.params))  # the whole set, fixed settings in it
        if variants:
            say(f"the optimised set also switches on: {variants}")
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
    if s.heldout_verdict:
        say(s.heldout_verdict.line)
    if s.cross_validation:
        _render_cv(s.cross_validation)
        if len(s.cross_validation.configurations) > 1:
            # the search line at the top is the space asked for; the study ran the chosen part of it
            say(f"the study tuned the chosen configuration ({s.cross_validation.chosen}): "
                + ", ".join(s.space.get("search", {})) + " searched")
    imp = s.importances
    if isinstance(imp, dict):
        say("importances: " + ", ".join(f"{k} {v:.2f}" for k, v in imp.items()))
    elif imp:
        say(f"importances: {imp}")
    if s.pareto_front:
        say(f"Pareto front ({s.objective}, {second}): "
            + "; ".join(f"#{t.trial} {t.values[0]:.3f}/{t.values[1]:.3g}" for t in s.pareto_front[:10]))
    rec = s.recommendation
    if rec and rec.set != "optimised":
        say(f"{rec.reason} (`yawtune study export {s.study}` writes it)")
    if s.params_file:
        import shlex

        what = f" (the thesis preset {rec.set})" if rec and rec.set != "optimised" else ""
        say(f"wrote {s.params_file}{what}; use it: yawtune replay LOG --params {shlex.quote(s.params_file)}")
    if s.trials_per_s:
        say(f"{n.this_run} trials in {s.elapsed_s:.1f} s ({s.trials_per_s:.1f} trials/s)")
    if s.interrupted:
        say_command("to continue it:", _rerun_command(s.study, n.target))
    else:
        say_command(f"to extend it to {2 * n.finished} trials:", _rerun_command(s.study, 2 * n.finished))
    if s.interrupted:
        say("interrupted: finished trials are kept in the study", err=True)
