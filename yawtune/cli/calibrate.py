"""``yawtune calibrate``: magnetometer hard/soft iron and gyro bias from a rotation log."""

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from .common import (InstanceOpt, LogArg, MappingOpt, RateOpt, StrictTimeOpt, _check_outputs, _load, _print_table,
                     app, print_json, say)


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
    instance: InstanceOpt = None,
    strict_time: StrictTimeOpt = False,
) -> None:
    """Magnetometer hard/soft iron (min/max and ellipsoid) and gyro bias from a rotation log.

    Example: yawtune calibrate rotation.csv --out calibration.toml
    """
    from ..calibration import calibrate as run_calibration, check_method, parse_bias

    check_method(method)
    bias = parse_bias(gyro_bias)
    _check_outputs({"out": out}, [log_path, mapping])
    log = _load(log_path, mapping, rate, False, instance, strict_time)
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
