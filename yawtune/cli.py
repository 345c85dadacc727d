"""The ``yawtune`` command line: parse options, call the library, render results.

Every command lives here as a thin function; the work is done in the library
modules. Bad input raises :class:`~yawtune.errors.YawtuneError`, shown as one line on
stderr with exit status 2.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.console import Console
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
    sys.stdout.write(json.dumps(obj, indent=2, allow_nan=False, default=_json_default) + "\n")


def _json_default(o):
    import numpy as np

    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(type(o).__name__)


def version_callback(value: bool) -> None:
    if value:
        console.print(f"yawtune {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[Optional[bool], typer.Option("--version", callback=version_callback, is_eager=True,
                                                    help="Show the version and exit.")] = None,
) -> None:
    """Replay, score, tune and emulate the AQopter18 magnetic yaw-drift compensation filter."""


# ---- commands: each parses, calls the library, renders ------------------------------------
# (command functions are added below; keep each one thin)


def main() -> None:
    """Console-script entry point."""
    try:
        app()
    except YawtuneError as exc:
        err_console.print(f"yawtune: error: {exc}", markup=False, highlight=False, soft_wrap=True)
        sys.exit(2)
    except KeyboardInterrupt:
        err_console.print("yawtune: interrupted", markup=False)
        sys.exit(130)


if __name__ == "__main__":
    main()
