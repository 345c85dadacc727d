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


def _same_file(a: Path, b: Path) -> bool:
    """Whether ``a`` and ``b`` name one file: by inode when both exist (hard links and
    symlinks included), else by their resolved paths."""
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    return a.resolve() == b.resolve()


def check_not_input(path: str | Path, inputs, *, param: str | None = None) -> Path:
    """Refuse an output ``path`` that is one of ``inputs`` (the files a command reads:
    logs, their sidecars, parameter and calibration files). Symlinks, ``./x`` and
    absolute spellings resolve to the same file, so each is caught: writing there would
    replace the input."""
    path = Path(path)
    for given in inputs:
        if given is None:
            continue
        given = Path(given)
        if _same_file(path, given):
            what = "the input" if given == path or given.resolve() == path.resolve() else f"the input {given}"
            message = f"is {what}; writing there would replace it: give another file name"
            if param is None:
                raise YawtuneError(f"{path}: {message}")
            raise YawtuneError(message, param=param, value=path)
    return path


def unwritable_reason(path: str | Path) -> str | None:
    """Why ``path`` cannot be written (None: it can): a directory, a parent that is a
    file, a read-only or pseudo file system (procfs, sysfs), a name the file system does
    not take. Probes by creating (and removing) a temporary name like the one
    :func:`atomic_path` writes, in the nearest directory that exists."""
    path = Path(path)
    try:
        return _unwritable_reason(path)
    except OSError as exc:  # a name too long or too deep even to look at
        return os.strerror(exc.errno) if exc.errno else str(exc)


def _unwritable_reason(path: Path) -> str | None:
    if path.is_dir():
        return "it is a directory; give a file name"
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        return f"{parent} is not a directory"
    probe = parent / f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp"
    try:
        fd = os.open(probe, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600)
        os.close(fd)
    except OSError as exc:
        return f"cannot create a file in {parent}: {os.strerror(exc.errno) if exc.errno else exc}"
    with contextlib.suppress(OSError):
        os.unlink(probe)
    if path.exists() and not os.access(path, os.W_OK):
        return "the file is read-only"
    return None


def check_writable(path: str | Path, *, param: str | None = None) -> Path:
    """Refuse, before any work, an output ``path`` that cannot be written (see
    :func:`unwritable_reason`), as a one-line :class:`YawtuneError`."""
    path = Path(path)
    reason = unwritable_reason(path)
    if reason is None:
        return path
    if param is None:
        raise YawtuneError(f"{path}: cannot write ({reason})")
    raise YawtuneError(f"cannot write ({reason})", param=param, value=path)


def check_output(path: str | Path | None, inputs=(), *, param: str | None = None) -> Path | None:
    """:func:`check_not_input` and :func:`check_writable` for one output (None: none)."""
    if path is None:
        return None
    check_not_input(path, inputs, param=param)
    return check_writable(path, param=param)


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


def finite_tree(obj) -> tuple[object, list[str]]:
    """``obj`` as plain JSON values (results through ``to_json()``) with every NaN or
    infinity replaced by None; returns (tree, the places replaced, as ``a.b[0]``)."""
    import math

    places: list[str] = []

    def walk(o, where: str):
        if isinstance(o, float):
            if math.isfinite(o):
                return o
            places.append(where or "the value")
            return None
        if isinstance(o, dict):
            return {k: walk(v, f"{where}.{k}" if where else str(k)) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [walk(v, f"{where}[{i}]") for i, v in enumerate(o)]
        if isinstance(o, (str, int, bool)) or o is None:
            return o
        return walk(json_default(o), where)

    return walk(obj, ""), places


def dumps(obj, indent: int | None = 2) -> str:
    """``obj`` as strict JSON, with :func:`json_default`. It cannot be invalid JSON: a
    non-finite number is written as ``null``, and an object at the top gets a line in its
    ``"warnings"`` list naming where (a list at the top cannot say it: see
    :func:`finite_tree` for callers that want to)."""
    tree, places = finite_tree(obj)
    if places and isinstance(tree, dict):
        shown = ", ".join(places[:5]) + (f" and {len(places) - 5} more" if len(places) > 5 else "")
        warnings = tree.get("warnings") if isinstance(tree.get("warnings"), list) else []
        tree["warnings"] = [*warnings, f"{len(places)} non-finite number(s) written as null: {shown}"]
    return json.dumps(tree, indent=indent, allow_nan=False)
