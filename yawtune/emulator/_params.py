"""Documented physical parameters: every value carries its unit and its source.

A parameter is a dataclass field made with :func:`P`; :func:`document` turns a
parameter object into plain values (for the JSON sidecar) and :func:`sources` lists
``unit — source`` per parameter, so the sidecar says where each number comes from.

Sources are one of: ``datasheet`` (the part's datasheet, named), ``thesis`` (a raw
measurement the thesis reports, with its section or figure), ``design §N`` (a decision of
yawtune's, docs/design.md) or ``assumption`` (a plausible value, with the reasoning).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np


def P(default: Any, unit: str, source: str):
    """A documented parameter field (immutable defaults such as tuples only)."""
    return dataclasses.field(default=default, metadata={"unit": unit, "source": source})


def _plain(v: Any) -> Any:
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return document(v)
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, (tuple, list)):
        return [_plain(x) for x in v]
    return v


def document(obj: Any) -> dict[str, Any]:
    """Values of a parameter dataclass (nested ones included) as plain JSON types."""
    return {f.name: _plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}


def sources(obj: Any, prefix: str = "") -> dict[str, str]:
    """``{"prefix.name": "unit — source"}`` for every documented field, recursively."""
    out: dict[str, str] = {}
    for f in dataclasses.fields(obj):
        key = f"{prefix}{f.name}"
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            out.update(sources(value, key + "."))
        elif "source" in f.metadata:
            out[key] = f"{f.metadata['unit']} — {f.metadata['source']}"
    return out
