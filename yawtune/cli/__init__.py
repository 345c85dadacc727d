"""The ``yawtune`` command line: parse options, call the library, render results.

Every command lives in a module of its own (``scenarios.py``, ``replay.py``, …) as a thin
function; the work is done in the library modules. Bad input raises
:class:`~yawtune.errors.YawtuneError`, shown as one line on stderr with exit status 2.
"""

from .common import FLAGS, app, console, err_console, flag_of, main

# ---- commands: each parses, calls the library, renders ------------------------------------
# importing a module registers its command; the order is the order of `yawtune --help`
from . import scenarios, emulate, replay, calibrate, columns, optimise  # noqa: F401
from . import study, params, benchmark, report  # noqa: F401
from .optimise import _rerun_command

__all__ = ["FLAGS", "app", "console", "err_console", "flag_of", "main", "_rerun_command"]
