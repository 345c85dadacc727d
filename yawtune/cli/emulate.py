"""``yawtune emulate``: write an emulated experiment of the thesis as an I8QuatPlay CSV."""

from pathlib import Path
from typing import Annotated

import typer

from ..errors import YawtuneError
from .common import app, say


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
    from ..emulator import get_scenario, write_all, write_log
    from ..emulator import emulate as run_emulation
    from ..io.i8quatplay import check_dialect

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
    from ..io.i8quatplay import check_log_output, sidecar_path

    check_log_output(out, param="out")
    log = run_emulation(name, seed=seed, duration=duration)
    path = write_log(log, out, dialect=dialect)
    say(f"wrote {path} and {sidecar_path(path).name}: {sc.name} ({sc.figure}, {sc.section}), "
        f"seed {seed}, {len(log) / log.rate:g} s, {len(log)} samples")
