"""yawtune — replay, score, tune and emulate the AQopter18 magnetic yaw-drift filter.

>>> from yawtune import load_log, replay
>>> result = replay(load_log("logs/static_magnet.csv"))
"""

__version__ = "0.1.0"

from ._numba_cache import ensure_cache_dir  # noqa: E402

ensure_cache_dir()  # before any kernel is compiled: a read-only install still imports

from .calibration import Calibration  # noqa: E402
from .errors import YawtuneError  # noqa: E402
from .filters.params import PRESETS, FilterParams  # noqa: E402
from .io import load_log  # noqa: E402
from .log import Log  # noqa: E402
from .replay import PreparedLog, ReplayResult, replay  # noqa: E402

__all__ = ["Calibration", "FilterParams", "Log", "PRESETS", "PreparedLog", "ReplayResult", "YawtuneError",
           "load_log", "replay"]
