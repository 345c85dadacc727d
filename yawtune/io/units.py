"""Units that headers and mapping files may name, per quantity, as scale to canonical."""

from __future__ import annotations

import math

from ..errors import YawtuneError
from ..geometry import G_STD

# quantity -> {unit spelling (lower case) -> factor to the canonical unit}
UNITS: dict[str, dict[str, float]] = {
    "time": {"s": 1.0, "sec": 1.0, "second": 1.0, "seconds": 1.0, "sek": 1.0,
             "ms": 1e-3, "msec": 1e-3, "us": 1e-6, "µs": 1e-6, "μs": 1e-6},
    "rate": {"deg/s": 1.0, "dps": 1.0, "°/s": 1.0, "grad/s": 1.0, "deg/sec": 1.0,
             "rad/s": 180.0 / math.pi, "mdps": 1e-3, "mdeg/s": 1e-3},
    "accel": {"g": 1.0, "mg": 1e-3, "m/s^2": 1.0 / G_STD, "m/s²": 1.0 / G_STD, "m/s2": 1.0 / G_STD},
    "field": {"g": 1.0, "gauss": 1.0, "mg": 1e-3, "mgauss": 1e-3, "ut": 0.01, "µt": 0.01, "μt": 0.01,
              "nt": 1e-5, "t": 1e4, "tesla": 1e4},
    "angle": {"deg": 1.0, "°": 1.0, "grad": 1.0, "degree": 1.0, "degrees": 1.0, "rad": 180.0 / math.pi},
    "none": {"-": 1.0, "": 1.0, "1": 1.0, "bool": 1.0, "0/1": 1.0},
}


def unit_factor(quantity: str, unit: str, *, where: str) -> float:
    """Factor that converts ``unit`` of ``quantity`` to the canonical unit."""
    key = unit.strip().lower().replace(" ", "")
    table = UNITS[quantity]
    if key in table:
        return table[key]
    raise YawtuneError(
        f"{where}: unknown unit {unit!r} for a {quantity} column; known: "
        f"{', '.join(sorted(k for k in table if k))} (or give a scale in a mapping file)"
    )
