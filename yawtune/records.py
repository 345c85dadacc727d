"""Typed results: dataclasses that know their JSON form.

A result of the library (``tuning.optimise``, ``tuning.show_study``,
``calibration.calibrate`` …) is a dataclass deriving from :class:`Record`: read its
fields as attributes (a mistyped name fails where it is written, not when output is
rendered), print it with ``to_json()``. Fields appear in the JSON in their declared
order; a field listed in ``_omit_if_none`` is left out of the JSON while it is None.

``record["name"]`` reads a field too (read-only), so code written against the dicts
these results replaced keeps working.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar


def finite_or_none(value: float) -> float | None:
    """``value``, or None where it is NaN or infinite: the one NaN→None (JSON has no NaN)."""
    return value if math.isfinite(value) else None


def plain(obj: Any) -> Any:
    """``obj`` as JSON-ready data: records through their ``to_json()``, tuples as lists,
    non-finite floats as None (JSON has no NaN)."""
    if isinstance(obj, Record):
        return obj.to_json()
    if isinstance(obj, float):
        return finite_or_none(obj)
    if isinstance(obj, dict):
        return {k: plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    return obj


class Record:
    """Mixin for result dataclasses: ``to_json()`` and read-only ``r["field"]``."""

    _omit_if_none: ClassVar[tuple[str, ...]] = ()

    def to_json(self) -> dict:
        out = {}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            if value is None and f.name in self._omit_if_none:
                continue
            out[f.name] = plain(value)
        return out

    def __getitem__(self, key: str) -> Any:
        if key in {f.name for f in dataclasses.fields(self)}:  # type: ignore[arg-type]
            return getattr(self, key)
        raise KeyError(key)

    def get(self, key: str, default: Any = None) -> Any:
        try:
            return self[key]
        except KeyError:
            return default
