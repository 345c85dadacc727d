"""Writing output files: atomically, with a one-line error; and the one JSON encoder.

Every file yawtune writes (replay ``--out``, figures, emulated logs and their sidecars,
calibration and parameter TOML files) goes through :func:`atomic_path` or
:func:`write_atomic`: the data is written to a temporary file in the target's own
directory and moved over the target with :func:`os.replace`, so a reader (or a second
run) never sees half a file, and an interrupted write leaves the old file as it was.

Only regular files are written: an output that exists as a FIFO, a device node or a
socket (``/dev/null``, ``/proc/self/fd/1``, ``<(…)``) is refused, never replaced by a
regular file, and a symlink is written through (the link stays, its target is replaced).
Before any work a command passes all its outputs, inputs and storages through
:func:`check_outputs`, so an output is never one of its own inputs or its study storage.
A temporary left by a killed writer (``kill -9``) is removed by the next write of its target.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import stat
import uuid
from collections.abc import Iterator
from pathlib import Path

from .errors import YawtuneError


def _cannot_write(path: Path, exc: OSError, param: str | None) -> YawtuneError:
    reason = (str(exc).strip() or type(exc).__name__).splitlines()[0][:300]
    if param is None:
        return YawtuneError(f"{path}: cannot write ({reason})")
    return YawtuneError(f"cannot write ({reason})", param=param, value=path)


def _kind(mode: int) -> str:
    """What a file that is not a regular file is, as a message says it."""
    for test, name in ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"),
                       (stat.S_ISDIR, "a directory")):
        if test(mode):
            return name
    return "not a regular file"


def not_regular_reason(path: str | Path) -> str | None:
    """Why the existing ``path`` (symlinks followed) must not be replaced by a regular file:
    a FIFO, a device node, a socket, a directory. None when it is a regular file or does
    not exist (a dangling symlink: its target is created)."""
    try:
        mode = os.stat(path).st_mode
    except (FileNotFoundError, NotADirectoryError):
        return None
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "it is a directory; give a file name"
    return f"it is {_kind(mode)}, not a regular file; yawtune writes regular files only: give a file name"


def _target(path: Path) -> Path:
    """The file a write of ``path`` replaces: a symlink's final target (so the link stays a link)."""
    return Path(os.path.realpath(path)) if path.is_symlink() else path


_TEMPORARY = re.compile(r"\.(?P<name>.+)\.(?P<pid>\d+)\.[0-9a-f]{8}\.tmp\Z")


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # another user's process (EPERM): alive
        return True
    return True


def remove_stale_temporaries(target: Path) -> int:
    """Remove the temporaries of ``target`` (``.NAME.PID.XXXXXXXX.tmp``, as :func:`atomic_path`
    names them) whose writer has ended without removing them (``kill -9``, a power loss);
    those of a living process are its work in progress and are kept. Returns how many."""
    removed = 0
    with contextlib.suppress(OSError):
        for entry in os.scandir(target.parent):
            m = _TEMPORARY.match(entry.name)
            if m is None or m["name"] != target.name or _process_alive(int(m["pid"])):
                continue
            with contextlib.suppress(OSError):
                os.unlink(entry.path)
                removed += 1
    return removed


def temporary_name(target: Path) -> Path:
    """A name of its own beside ``target`` (two writers never share it) that
    :func:`remove_stale_temporaries` recognises."""
    return target.with_name(f".{target.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")


@contextlib.contextmanager
def atomic_path(path: str | Path, *, param: str | None = None) -> Iterator[Path]:
    """A temporary file name beside ``path`` for a writer that wants a name
    (``DataFrame.to_csv``, ``Figure.savefig``); when the block ends without an error it
    replaces ``path``, else it is removed and ``path`` is left untouched. The parent
    directory is created. A ``path`` that is a FIFO or a device node is refused (see
    :func:`not_regular_reason`); a symlink is written through. An ``OSError`` becomes a
    one-line :class:`YawtuneError` naming ``path`` (and ``param``, the library parameter it
    came from, when given)."""
    path = Path(path)
    reason = not_regular_reason(path)
    if reason is not None:
        raise _refused(path, reason, param)
    target = _target(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _cannot_write(path, exc, param) from None
    remove_stale_temporaries(target)
    # created by the writer itself so the file gets the usual permissions (mkstemp's would be 0600)
    tmp = temporary_name(target)
    try:
        yield tmp
        os.replace(tmp, target)
    except OSError as exc:
        raise _cannot_write(path, exc, param) from None
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)


_STAGING = re.compile(r"\.png-set\.(?P<pid>\d+)\.[0-9a-f]{8}\.tmp\Z")
_REPORT_PNG = re.compile(r"\d\d_[a-z0-9_]+\.png\Z")


@contextlib.contextmanager
def png_set(directory: str | Path) -> Iterator[Path]:
    """A temporary directory inside ``directory`` for a set of figures (the report's PNGs)
    that belongs with another file: the caller writes the other file (atomically) inside the
    block, and only when the block ends without an error are the figures moved in place —
    after it — and the report's PNGs of an earlier set that this one does not have removed
    (``NN_name.png``), so the directory holds the set of the file beside it. On an error or
    an interrupt the staging directory is removed and ``directory`` is as it was; one left
    by a killed process (``kill -9``) is removed by the next set written there."""
    import shutil

    directory = Path(directory)
    made = not directory.exists()
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with contextlib.suppress(OSError):
            for entry in os.scandir(directory):
                m = _STAGING.match(entry.name)
                if m is not None and not _process_alive(int(m["pid"])):
                    shutil.rmtree(entry.path, ignore_errors=True)
        staging = directory / f".png-set.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp"
        staging.mkdir()
    except OSError as exc:
        raise _cannot_write(directory, exc, "out") from None
    done = False
    try:
        yield staging
        names = {p.name for p in staging.iterdir()}
        for name in sorted(names):
            os.replace(staging / name, directory / name)
        for old in directory.iterdir():
            if _REPORT_PNG.match(old.name) and old.name not in names:
                old.unlink()
        done = True
    except OSError as exc:
        raise _cannot_write(directory, exc, "out") from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        if made and not done:  # a directory this set made is not left behind, empty, by an interrupt
            with contextlib.suppress(OSError):
                directory.rmdir()


def _refused(path: Path, reason: str, param: str | None) -> YawtuneError:
    if param is None:
        return YawtuneError(f"{path}: cannot write ({reason})")
    return YawtuneError(f"cannot write ({reason})", param=param, value=path)


def write_atomic(path: str | Path, data: str | bytes, *, param: str | None = None) -> Path:
    """Write ``data`` (text as UTF-8, or bytes) to ``path`` atomically; see :func:`atomic_path`."""
    path = Path(path)
    with atomic_path(path, param=param) as tmp:
        if isinstance(data, bytes):
            tmp.write_bytes(data)
        else:
            tmp.write_text(data, encoding="utf-8")
    return path


def same_file(a: str | Path, b: str | Path) -> bool:
    """Whether ``a`` and ``b`` name one file: by inode when both exist (hard links and
    symlinks included), else by their resolved paths."""
    a, b = Path(a), Path(b)
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    return a.resolve() == b.resolve()


def same_bytes(a: str | Path, b: str | Path) -> bool:
    """Whether two existing regular files hold the same bytes (a copy of a log under another
    name, which would count twice in a mean as a link would): by size, then by content."""
    import filecmp

    a, b = Path(a), Path(b)
    try:
        if not (a.is_file() and b.is_file()) or a.stat().st_size != b.stat().st_size:
            return False
        return filecmp.cmp(a, b, shallow=False)
    except OSError:
        return False



def duplicate_of(path: str | Path, other: str | Path) -> str | None:
    """How ``path`` repeats ``other`` (for the one-line refusal of a log given twice), or
    None: "the same file as OTHER" (a link too, :func:`same_file`) or "a copy of OTHER: the
    same bytes" (:func:`same_bytes`)."""
    if same_file(path, other):
        return f"the same file as {other}"
    if same_bytes(path, other):
        return f"a copy of {other}: the same bytes"
    return None

def check_not_input(path: str | Path, inputs, *, param: str | None = None, what: str = "the input") -> Path:
    """Refuse an output ``path`` that is one of ``inputs`` (the files a command reads:
    logs, their sidecars, parameter and calibration files; ``what`` says what they are,
    e.g. "the study storage"). Symlinks, hard links, ``./x`` and absolute spellings name
    the same file, so each is caught: writing there would replace the input."""
    path = Path(path)
    for given in inputs:
        if given is None:
            continue
        given = Path(given)
        if same_file(path, given):
            # the input's own name when the output only leads to it (a link, another spelling)
            shown = what if os.path.abspath(given) == os.path.abspath(path) else f"{what} {given}"
            message = f"is {shown}; writing there would replace it: give another file name"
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
    reason = not_regular_reason(path)
    if reason is not None:
        return reason
    path = _target(path)
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        return f"{parent} is not a directory"
    probe = temporary_name(parent / path.name)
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
    :func:`unwritable_reason`) or that is a study storage (see :func:`study_storage_kind`:
    the TOML, CSV or PDF would replace every trial), as a one-line :class:`YawtuneError`."""
    path = Path(path)
    reason = unwritable_reason(path)
    kind = study_storage_kind(path) if reason is None else None
    if kind is not None:
        message = f"is {kind}, a study storage; writing there would replace it: give another file name"
        if param is None:
            raise YawtuneError(f"{path}: {message}")
        raise YawtuneError(message, param=param, value=path)
    if reason is None:
        return path
    if param is None:
        raise YawtuneError(f"{path}: cannot write ({reason})")
    raise YawtuneError(f"cannot write ({reason})", param=param, value=path)


def study_storage_kind(path: str | Path) -> str | None:
    """What the existing file ``path`` is when it holds studies, by its first bytes: "a
    SQLite database" or "an Optuna journal" (None: neither, or no such file). No yawtune
    output is either, so an output there is a storage named in another spelling, or a
    storage of another command's."""
    try:
        with open(path, "rb") as f:
            head = f.read(64)
    except OSError:
        return None
    if head.startswith(b"SQLite format 3\x00"):
        return "a SQLite database"
    if head.startswith(b'{"op_code":'):
        return "an Optuna journal"
    return None


def check_output(path: str | Path | None, inputs=(), *, param: str | None = None) -> Path | None:
    """:func:`check_not_input` and :func:`check_writable` for one output (None: none)."""
    if path is None:
        return None
    check_not_input(path, inputs, param=param)
    return check_writable(path, param=param)


def check_storage_file(path: str | Path | None, *, param: str = "storage") -> Path | None:
    """Refuse a study storage file that exists but is not a regular file (a FIFO, a
    device node such as ``/dev/null``: a study there would be lost without a word)."""
    if path is None:
        return None
    reason = not_regular_reason(path)
    if reason is not None and not reason.startswith("it is a directory"):
        raise YawtuneError(f"cannot keep a study there ({reason})", param=param, value=path)
    return Path(path)


def check_outputs(outputs: dict[str, str | Path | None], inputs=(), *,
                  storages: dict[str, str | Path | None] | None = None) -> None:
    """The one check of a command's outputs, before any work. Refuses an output (``outputs``
    maps the library parameter that names it to the path; None: not written)

    - that is one of ``inputs`` or a sidecar of one (by inode: hard links and symlinks too);
    - that is a study storage in ``storages`` (replacing it would lose every trial);
    - that is another output of the same command;
    - that cannot be written, or is not a regular file (see :func:`unwritable_reason`);

    and a storage file that is an input or not a regular file."""
    files = [Path(p) for p in inputs if p is not None]
    files += [sc for p in files for sc in sidecar_paths(p) if sc.is_file()]
    kept = {param: Path(p) for param, p in (storages or {}).items() if p is not None}
    for param, path in kept.items():
        check_not_input(path, files, param=param)
        check_storage_file(path, param=param)
    named = [(k, Path(v)) for k, v in outputs.items() if v is not None]
    for i, (param, path) in enumerate(named):
        check_not_input(path, list(kept.values()), param=param, what="the study storage")
        check_output(path, files, param=param)
        check_not_input(path, [p for _, p in named[i + 1:]], param=param, what="another output")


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


# the sidecar of a log (its metadata as JSON), named here because the output check needs it too
SIDECAR_SUFFIX = ".yawtune.json"


def sidecar_path(path: str | Path) -> Path:
    """Where the sidecar of the log ``path`` goes: ``x.csv`` → ``x.yawtune.json``, a name
    nobody gives their own output (``x.json`` is what ``--json > x.json`` would empty)."""
    return Path(path).with_suffix(SIDECAR_SUFFIX)


def old_sidecar_path(path: str | Path) -> Path:
    """The sidecar name of yawtune before 0.x (``x.csv`` → ``x.json``), still read."""
    return Path(path).with_suffix(".json")


def sidecar_paths(path: str | Path) -> list[Path]:
    """Both sidecar names of the log ``path`` (the files a command reading it reads)."""
    return [sidecar_path(path), old_sidecar_path(path)]
