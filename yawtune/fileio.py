"""Writing output files: atomically, with a one-line error; and the one JSON encoder.

Every file yawtune writes (replay ``--out``, figures, emulated logs and their sidecars,
calibration and parameter TOML files) goes through :func:`atomic_path` or
:func:`write_atomic`: the data is written to a temporary file in the target's own
directory and moved over the target with :func:`os.replace`, so a reader (or a second
run) never sees half a file, and an interrupted write leaves the old file as it was.
"""

from __future__ import annotations

import contextlib
import json
import os
import uuid
from collections.abc import Iterator
from pathlib import Path

from .errors import YawtuneError


def _cannot_write(path: Path, exc: OSError, param: str | None) -> YawtuneError:
    reason = (str(exc).strip() or type(exc).__name__).splitlines()[0][:300]
    if param is None:
        return YawtuneError(f"{path}: cannot write ({reason})")
    return YawtuneError(f"cannot write ({reason})", param=param, value=path)


@contextlib.contextmanager
def atomic_path(path: str | Path, *, param: str | None = None) -> Iterator[Path]:
    """A temporary file name beside ``path`` for a writer that wants a name
    (``DataFrame.to_csv``, ``Figure.savefig``); when the block ends without an error it
    replaces ``path``, else it is removed and ``path`` is left untouched. The parent
    directory is created. An ``OSError`` becomes a one-line :class:`YawtuneError` naming
    ``path`` (and ``param``, the library parameter it came from, when given)."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _cannot_write(path, exc, param) from None
    # a name of its own (two writers never share it), created by the writer itself so the
    # file gets the usual permissions (mkstemp's would be 0600)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as exc:
        raise _cannot_write(path, exc, param) from None
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)


def write_atomic(path: str | Path, data: str | bytes, *, param: str | None = None) -> Path:
    """Write ``data`` (text as UTF-8, or bytes) to ``path`` atomically; see :func:`atomic_path`."""
    path = Path(path)
    with atomic_path(path, param=param) as tmp:
        if isinstance(data, bytes):
            tmp.write_bytes(data)
        else:
            tmp.write_text(data, encoding="utf-8")
    return path


def json_default(o):
    """``json.dumps(default=…)`` for what yawtune's results hold: numpy scalars and
    arrays, paths, and results with a ``to_json()``."""
    import numpy as np

    if hasattr(o, "to_json"):
        return o.to_json()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def dumps(obj, indent: int | None = 2) -> str:
    """``obj`` as strict JSON (no NaN), with :func:`json_default`."""
    return json.dumps(obj, indent=indent, allow_nan=False, default=json_default)
