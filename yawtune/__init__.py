"""yawtune — replay, score, tune and emulate the AQopter18 magnetic yaw-drift filter.

>>> from yawtune import load_log, replay
>>> result = replay(load_log("logs/static_magnet.csv"))
"""

import sys
import types

from ._lazy import lazy_getattr
from ._numba_cache import ensure_cache_dir

__version__ = "0.1.0"

ensure_cache_dir()  # before any kernel is compiled: a read-only install still imports

# The public names load on first use: pandas and numba take about a second to import, and
# `yawtune --help`, shell completion and the listings need neither.
_PUBLIC = {
    "Calibration": ".calibration",
    "FilterParams": ".filters.params",
    "Log": ".log",
    "PRESETS": ".filters.params",
    "PreparedLog": ".replay",
    "ReplayResult": ".replay",
    "YawtuneError": ".errors",
    "load_log": ".io",
    "replay": ".replay",
}
__all__ = list(_PUBLIC)


__getattr__ = lazy_getattr(__name__, _PUBLIC, globals())


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))


class _Package(types.ModuleType):
    def __setattr__(self, name: str, value) -> None:
        # importing the submodule yawtune.replay binds it here, over the function of the same
        # name; `yawtune.replay` stays the function, as it was when this module imported it
        if name == "replay" and isinstance(value, types.ModuleType):
            value = value.replay
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
