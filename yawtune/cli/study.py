"""``yawtune study list|show|export``: read optimisation studies back."""

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from .common import _print_table, app, emit, say, variants_text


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
    from ..tuning.storage import describe_storage
    from ..tuning.studies import list_studies

    emit(list_studies(storage), as_json,
         lambda studies: _render_studies(studies, describe_storage(storage)))


def objective_label(objective: str | None, aggregate: str | None) -> str:
    """The objective a study minimises as its lines name it: ``rmse`` (the mean over the
    logs), ``cvar(rmse)``, ``max(rmse)``."""
    return f"{aggregate}({objective})" if aggregate not in (None, "mean") else str(objective)


def _render_studies(studies, where: str) -> None:
    say(f"studies in {where}")
    table = Table()
    for c in ("study", "objective", "trials", "best", "started"):
        table.add_column(c)
    for st in studies:
        obj = objective_label(st.objective, st.aggregate) if st.objective else "(not yawtune)"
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
    from ..tuning import show_study

    emit(show_study(name, storage, top), as_json, _render_study)


def _render_study(s) -> None:
    """One study (a :class:`~yawtune.tuning.StudyDetail`) as lines and a table."""
    cfg = s.config
    say(f"study {s.study} in {s.storage}: " + ", ".join(f"{k} {v}" for k, v in s.counts.items()))
    if cfg:
        say(f"filter {cfg.get('filter')}, objective {objective_label(cfg.get('objective'), cfg.get('aggregate'))}"
            + (f" + {cfg['second_objective']}" if cfg.get("second_objective") else "")
            + f", {len(cfg.get('train', []))} training logs"
            + (f", suite {cfg['suite']['name']}" if cfg.get("suite") else ""))
    say("best trials:")
    table = Table()
    names = list(s.top[0].params) if s.top else []
    values = "value(s)"
    if cfg.get("objective"):  # the objective(s) the values are of
        values = objective_label(cfg["objective"], cfg.get("aggregate")) + (
            f" / {cfg['second_objective']}" if cfg.get("second_objective") else "")
    for c in ["trial", values] + names:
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
    for v in (s.heldout_verdict, s.cross_validation and s.cross_validation.verdict):
        if v:
            say(v.line)
    if s.recommendation:
        say(s.recommendation.reason)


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

    from ..tuning import export_study, storage_file
    from ..tuning.study import file_name
    from .common import _check_outputs

    out = out if out is not None else Path("reports") / f"{file_name(name)}.toml"
    _check_outputs({"out": out}, [], more={"storage": storage_file(storage)})
    path, params = export_study(name, out, storage)
    variants = variants_text(params)
    say(f"wrote {path}: th_gyro {params.th_gyro:.4g}, th_norm {params.th_norm:.4g}, "
        f"th_diff {params.th_diff:.4g}, mean_size {params.mean_size}" + (f"; {variants}" if variants else ""))
    from ..tuning import recommended_preset

    preset = recommended_preset(name, storage)
    if preset:
        say(f"note: this is the study's tuned set; optimise recommended the thesis preset {preset} instead, "
            "which the tuned set does not beat on logs it was not tuned on")
    say(f"use it: yawtune replay LOG --params {shlex.quote(str(path))}")
