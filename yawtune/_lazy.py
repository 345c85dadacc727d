"""A package's public names loaded on first use (PEP 562), so that `yawtune --help`, shell
completion and the listings import neither pandas nor numba. One helper for every package
``__init__`` that does it."""

from __future__ import annotations

import importlib
from collections.abc import Callable


def lazy_getattr(package: str, public: dict[str, str], namespace: dict) -> Callable[[str], object]:
    """The module ``__getattr__`` of ``package``: a name of ``public`` (name → relative module)
    is imported from its module on first use and kept in ``namespace`` (the package's
    globals()), so it is looked up once."""

    def __getattr__(name: str):
        if name not in public:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(public[name], package), name)
        namespace[name] = value
        return value

    return __getattr__
