"""``yawtune report``: write the PDF evaluation report (design §11)."""

from pathlib import Path
from typing import Annotated

import typer

from ..errors import Interrupted
from .common import app, err_console, fail, say


@app.command()
def report(
    out: Annotated[Path, typer.Option("--out", "-o", metavar="FILE",
                                      help="PDF to write (PNGs go to figures/ beside it, or to NAME.figures/ "
                                           "where figures/ holds another report's).")] = Path(
        "reports/evaluation.pdf"),
    study: Annotated[str | None, typer.Option("--study", metavar="NAME",
                                              help="Optimised set from this study (in --storage).")] = None,
    storage: Annotated[str | None, typer.Option(
        "--storage", metavar="STORAGE",
        help="Where --study lives: reports/yawtune.db (SQLite, default), a .log/journal:PATH journal file, "
             "or a database URL (as optimise --storage).")] = None,
    params: Annotated[Path | None, typer.Option("--params", metavar="FILE",
                                                help="Optimised set from this parameter TOML.")] = None,
    logs: Annotated[list[Path] | None, typer.Option("--logs", metavar="LOG",
                                                    help="A user log: adds a replay page (repeatable).")] = None,
    broad: Annotated[Path | None, typer.Option("--broad", metavar="DIR", help="BROAD data directory.")] = None,
    seed: Annotated[int, typer.Option("--seed", metavar="N",
                                      help="First emulator seed (the report uses 5, --quick 2).")] = 1,
    quick: Annotated[bool, typer.Option("--quick",
                                        help="Fewer seeds and a shorter study (about 30 s on 2 cores).")] = False,
    verbose: Annotated[bool, typer.Option("--verbose", "-v",
                                          help="Print each stage's wall and CPU seconds on stderr.")] = False,
) -> None:
    """Write the PDF evaluation report: thesis figures, summary table, errata, optimisation.

    Example: yawtune report --quick --out reports/evaluation.pdf
    """
    from ..report.build import build_report
    from ..tuning.progress import Reporter, stage

    if study is not None and params is not None:
        fail("give either --study NAME or --params FILE, not both")
    if storage is not None and study is None:
        fail("--storage says where --study lives; give --study NAME too")
    current = ["report"]
    # the report's stages report (name, fraction done): one stage of 100 steps that names the current one
    with stage(Reporter(err_console), "report", 100, describe=lambda: current[0]) as bar:

        def progress(name: str, fraction: float) -> None:
            current[0] = name
            bar.update(round(100 * fraction))

        try:
            result = build_report(out, study=study, params=params, logs=tuple(logs or ()), broad=broad, seed=seed,
                                  quick=quick, progress=progress, storage=storage)
        except (KeyboardInterrupt, Interrupted):  # the PDF is written atomically, at the end
            earlier = f" ({out} is the earlier one, untouched)" if out.exists() else ""
            raise Interrupted(f"interrupted; the report was not written{earlier}") from None
    if verbose:
        for name, seconds in result.stage_seconds.items():
            cpu = result.stage_cpu_seconds.get(name)
            say(f"{name}: {seconds:.1f} s" + ("" if cpu is None else f" (CPU {cpu:.1f} s)"), err=True)
    for w in result.warnings:
        say(f"warning: {w}", err=True)
    say(f"wrote {result.pdf} ({len(result.pages)} pages, {len(result.figures)} PNGs in "
        f"{result.figures[0].parent if result.figures else '-'}) in {result.elapsed_s:.1f} s; seeds "
        f"{result.seeds[0]}–{result.seeds[-1]}")
