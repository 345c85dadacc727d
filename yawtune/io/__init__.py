"""Importers and exporters: I8QuatPlay CSV, BROAD HDF5, PX4 ULog, replay output."""

from __future__ import annotations

import contextlib
import os
import stat
from collections.abc import Iterator
from pathlib import Path

from ..errors import YawtuneError
from ..log import Log

#: The most a pipe (a FIFO, ``<(…)``, ``/dev/stdin``) is read: more than any log, and a
#: stream without end (``<(yes)``) fills no disk.
MAX_STREAM_BYTES = 2 << 30
#: The file names read as PX4 ULog flight logs (:mod:`yawtune.io.ulog`); a file of another
#: name that starts with :data:`ULOG_MAGIC` is one too (a pipe, a renamed download).
ULOG_SUFFIXES = (".ulg",)
ULOG_MAGIC = b"ULog\x01\x12\x35"


def is_ulog(path: Path) -> bool:
    """Whether ``path`` is to be read as a ULog: by its name, else by its first bytes."""
    if path.suffix.lower() in ULOG_SUFFIXES:
        return True
    try:
        with open(path, "rb") as fh:
            return fh.read(len(ULOG_MAGIC)) == ULOG_MAGIC
    except OSError:
        return False  # the reader it goes to says what is wrong


@contextlib.contextmanager
def readable_file(path: str | Path, what: str = "log") -> Iterator[Path]:
    """``path`` as a regular file the readers may open as often as they like.

    The readers open a file more than once (its head to sniff the format, then the body),
    which a pipe cannot give: a FIFO's second open waited for a writer for ever, and a
    process substitution ``<(cat x.csv)`` was empty the second time ("a header but no data
    rows"). A FIFO or socket is therefore read once, into a private temporary file that is
    removed after the block; a device node (``/dev/zero``) is refused. Any other path
    (regular, missing: the reader says so) is yielded as it is."""
    path = Path(path)
    try:
        mode = os.stat(path).st_mode
    except OSError:
        yield path
        return
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        kind = "character" if stat.S_ISCHR(mode) else "block"
        raise YawtuneError(f"{path}: is a {kind} device, not a {what} file")
    if not (stat.S_ISFIFO(mode) or stat.S_ISSOCK(mode)):
        yield path
        return
    import shutil
    import tempfile

    suffix = path.suffix if path.suffix.lower() in (".hdf5", ".h5", *ULOG_SUFFIXES) else ".csv"
    with tempfile.TemporaryDirectory(prefix="yawtune-stream-") as d:
        copy = Path(d) / f"stream{suffix}"
        with open(path, "rb") as src, open(copy, "wb") as dst:
            shutil.copyfileobj(src, dst)  # blocks until a writer opens the FIFO, as cat does
            if dst.tell() > MAX_STREAM_BYTES:
                raise YawtuneError(f"{path}: more than {MAX_STREAM_BYTES >> 30} GiB from a pipe; save it to a file")
        yield copy


def _named_as(exc: YawtuneError, copy: Path, path: Path) -> YawtuneError:
    """``exc`` with the temporary copy's name replaced by the name the user gave."""
    return YawtuneError(str(exc).replace(str(copy), str(path)))


def load_log(path: str | Path, *, mapping=None, rate: float | None = None, fix_gaps: bool = False,
             instance: int | None = None, strict_time: bool = False) -> Log:
    """Read any supported log file into a :class:`~yawtune.log.Log`.

    ``.hdf5``/``.h5`` are read as BROAD benchmark trials; ``.ulg`` as PX4 ULog flight logs
    (``instance``: the topic instance to read, see :func:`yawtune.io.ulog.read_ulog`);
    everything else as an I8QuatPlay CSV export (see
    :func:`yawtune.io.i8quatplay.read_i8quatplay`; its formats: docs/logs.md).
    ``strict_time`` refuses a repeated time stamp instead of spreading it. A pipe is read
    once (see :func:`readable_file`).
    """
    p = Path(path)
    with readable_file(p) as readable:
        try:
            log = _load(readable, mapping=mapping, rate=rate, fix_gaps=fix_gaps, instance=instance,
                        strict_time=strict_time)
        except YawtuneError as exc:
            raise (exc if readable == p else _named_as(exc, readable, p)) from None
    if readable != p:
        log.source = str(p)
    return log


def _load(p: Path, *, mapping, rate, fix_gaps, instance=None, strict_time=False) -> Log:
    if p.suffix.lower() not in (".hdf5", ".h5") and is_ulog(p):
        from .ulog import read_ulog

        # a ULog names its topics, units and time stamps itself
        for given, name in ((mapping, "mapping"), (rate, "rate")):
            if given:
                raise YawtuneError(f"{p}: {{{name}}} is for CSV exports; a PX4 .ulg file needs none", also=(name,))
        return read_ulog(p, instance=instance, fix_gaps=fix_gaps)
    if instance is not None:
        raise YawtuneError(f"{p}: {{instance}} chooses a topic instance of a PX4 .ulg file; this file has none",
                           also=("instance",))
    if p.suffix.lower() in (".hdf5", ".h5"):
        from .broad import read_broad

        # an HDF5 trial carries its own names, units and rate: an option meant for a CSV
        # would otherwise be ignored without a word
        for given, name in ((mapping, "mapping"), (rate, "rate"), (fix_gaps, "fix_gaps"), (strict_time, "strict_time")):
            if given:
                raise YawtuneError(f"{p}: {{{name}}} is for CSV exports; a BROAD .hdf5 file needs none", also=(name,))

        return read_broad(p)
    from .i8quatplay import read_i8quatplay

    return read_i8quatplay(p, mapping=mapping, rate=rate, fix_gaps=fix_gaps, strict_time=strict_time)
