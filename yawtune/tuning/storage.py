"""Optuna storages: SQLite file, SQLAlchemy URL or journal file."""

from __future__ import annotations

import contextlib
import warnings
from pathlib import Path
from typing import Any

from ._optuna_rdb import JournalWriteError, all_or_nothing_journal_backend
from ..errors import YawtuneError


DEFAULT_STORAGE = "reports/yawtune.db"
_JOURNAL_SUFFIXES = (".log", ".journal")
_SQLITE_SUFFIXES = (".db", ".sqlite", ".sqlite3")


def load_optuna() -> None:
    """Import optuna now. yawtune imports it where a study first needs it, so that
    ``--help`` and argument errors stay fast; a caller that is about to fork processes
    which all run studies imports it once beforehand, and they inherit it."""
    import optuna  # noqa: F401


def describe_storage(spec: str | None) -> str:
    """The storage as messages name it (passwords hidden)."""
    spec = spec or DEFAULT_STORAGE
    if "://" in spec and not spec.startswith("journal:"):
        try:
            from sqlalchemy.engine import make_url

            return make_url(spec).render_as_string(hide_password=True)
        except Exception:  # noqa: BLE001 - only for display
            return spec.split("@")[-1]
    return spec


def storage_kind(spec: str | None) -> tuple[str, str]:
    """('journal' | 'sqlite' | 'url', target) for a ``--storage`` value:

    - ``journal:PATH`` or a path ending in ``.log``/``.journal`` → an Optuna journal file
      (append-only, safe for several processes on one machine or a shared file system
      with working file locks);
    - a path ending in ``.db``/``.sqlite``/``.sqlite3`` → a SQLite file (the default,
      ``reports/yawtune.db``);
    - anything with ``://`` → an SQLAlchemy URL (``postgresql://user@host/db``,
      ``sqlite:///file.db``, ``mysql+pymysql://…``): the choice for several machines.
    """
    spec = spec or DEFAULT_STORAGE
    if spec.startswith("journal:"):
        path = spec[len("journal:"):]
        if not path:
            raise YawtuneError("{storage} journal:PATH needs a file name", param="storage")
        return "journal", path
    if "://" in spec:
        return "url", spec
    low = spec.lower()
    if low.endswith(_JOURNAL_SUFFIXES):
        return "journal", spec
    if low.endswith(_SQLITE_SUFFIXES):
        return "sqlite", spec
    raise YawtuneError("give a SQLite file (.db), an Optuna journal file (.log or "
                       "journal:PATH) or a database URL (postgresql://…)", param="storage", value=repr(spec))


def storage_file(spec: str | None) -> Path | None:
    """The file a SQLite or journal ``--storage`` writes (None for a database URL)."""
    kind, target = storage_kind(spec)
    if kind == "url":
        return None
    return Path(target)


def open_storage(spec: str | None = None, *, create: bool = True):
    """Open an Optuna storage (see :func:`storage_kind`). With ``create=False`` a file
    storage must exist already (for ``study list/show``). Failures to open or connect
    are one-line :class:`YawtuneError` s."""
    kind, target = storage_kind(spec)
    if kind == "journal":
        return _journal_storage(Path(target), create)
    url = _sqlite_url(Path(target), create) if kind == "sqlite" else target
    return _rdb_storage(url, describe_storage(spec), create)


def _existing_file(path: Path, create: bool, what: str) -> None:
    """Refuse a storage file that must exist but does not, or that is a directory."""
    if not create and not path.is_file():
        raise YawtuneError(f"no study storage at {path}")
    if path.is_dir():
        raise YawtuneError(f"is a directory, not a {what} file", param="storage", value=path)


def _journal_storage(path: Path, create: bool):
    from optuna.storages import JournalStorage

    _existing_file(path, create, "journal")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        return JournalStorage(all_or_nothing_journal_backend(path))
    except (OSError, ValueError) as exc:
        raise YawtuneError(f"cannot open journal storage {path}: {_one_line(exc)}") from None
    except Exception as exc:  # noqa: BLE001 - a corrupt journal raises what the json reader raises
        raise YawtuneError(f"cannot read journal storage {path}: {_one_line(exc)}") from None


def _sqlite_url(path: Path, create: bool) -> str:
    _existing_file(path, create, "SQLite")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise YawtuneError(f"cannot create {path.parent}: {_one_line(exc)}") from None
    return f"sqlite:///{path.resolve()}"


def _rdb_storage(url: str, shown: str, create: bool):
    """An Optuna RDBStorage on ``url`` (``shown`` names it in messages, password hidden)."""

    try:
        from sqlalchemy.engine import make_url

        parsed = make_url(url)
    except Exception as exc:  # noqa: BLE001 - sqlalchemy raises ArgumentError for bad URLs
        raise YawtuneError(f"not a database URL ({_one_line(exc)})", param="storage", value=shown) from None
    url = _with_driver(parsed, url)
    backend = parsed.get_backend_name()
    engine_kwargs, heartbeat = _engine_settings(parsed, create)
    try:
        storage = _new_rdb_storage(url, engine_kwargs, heartbeat)
    except ImportError as exc:
        cause = exc.__cause__ if isinstance(exc.__cause__, ImportError) else exc
        # psycopg2 is not a core dependency: only a PostgreSQL storage needs it
        hint = "; install yawtune's postgres extra: pip install 'yawtune[postgres]'" if backend == "postgresql" else ""
        raise YawtuneError(f"the database driver is not installed "
                           f"({getattr(cause, 'name', None) or _one_line(cause)}){hint}", param="storage",
                           value=shown) from None
    except Exception as exc:  # noqa: BLE001 - SQLAlchemy/driver errors of every kind
        raise YawtuneError(f"cannot connect to storage {shown}: {_one_line(exc)}") from None
    if backend == "sqlite" and create:  # reading a study (study list/show) leaves its file as it is
        _sqlite_wal(storage)
    return storage


def _new_rdb_storage(url: str, engine_kwargs: dict, heartbeat: dict, attempts: int = 5):
    """``RDBStorage(url)``, once more when another process created the tables at the same
    moment: two runs started together on a new database both check that the tables are
    missing and both create them, and the later one failed with "table studies already
    exists" (SQLAlchemy's ``create_all`` checks, then creates), or with a duplicate of the
    schema's version row."""
    import time

    import optuna

    for attempt in range(attempts):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)  # heartbeat_interval
                return optuna.storages.RDBStorage(url, engine_kwargs=engine_kwargs, **heartbeat)
        except Exception as exc:  # noqa: BLE001 - only the race is retried; everything else is raised
            text = str(exc)
            raced = "already exists" in text or "UNIQUE constraint failed" in text or "duplicate key" in text
            if attempt == attempts - 1 or not raced:
                raise
            time.sleep(0.05 * (attempt + 1))
    raise AssertionError("unreachable")


def _with_driver(parsed, url: str) -> str:
    """SQLAlchemy ≥ 2.1 reads a bare postgresql:// as psycopg 3; yawtune depends on
    psycopg2, so take that one unless psycopg 3 is installed."""
    if parsed.drivername != "postgresql":
        return url
    import importlib.util

    if importlib.util.find_spec("psycopg") is None and importlib.util.find_spec("psycopg2") is not None:
        return parsed.set(drivername="postgresql+psycopg2").render_as_string(hide_password=False)
    return url


def _engine_settings(parsed, create: bool) -> tuple[dict[str, Any], dict[str, Any]]:
    """(engine_kwargs, heartbeat settings) for the RDBStorage of one database backend."""
    if parsed.get_backend_name() == "sqlite":
        db = parsed.database
        if not create and db and db != ":memory:" and not Path(db).is_file():
            raise YawtuneError(f"no study storage at {db}")
        # Several worker processes write to one file: wait for the lock instead of failing.
        return {"connect_args": {"timeout": 120}}, {}
    engine_kwargs: dict[str, Any] = {"pool_pre_ping": True}
    if parsed.get_backend_name() == "postgresql":
        engine_kwargs["connect_args"] = {"connect_timeout": 10}
    # Across machines a killed worker's trial would stay RUNNING forever; with a
    # heartbeat Optuna marks it FAIL once it has been silent for the grace period.
    return engine_kwargs, {"heartbeat_interval": 60, "grace_period": 180}


def _sqlite_wal(storage) -> None:
    """Write-ahead logging for the SQLite storage: readers (the progress of other
    workers, ``optuna-dashboard``) no longer block writers, and commits are cheaper.
    ``synchronous=NORMAL`` keeps every committed trial across a killed process; only
    a power loss may roll back the last commits (the file stays consistent)."""
    from sqlalchemy import event

    import sqlite3

    def on_connect(dbapi_conn, _record):
        cur = dbapi_conn.cursor()
        try:
            cur.execute("PRAGMA journal_mode=WAL")
            cur.execute("PRAGMA synchronous=NORMAL")
        except sqlite3.OperationalError:
            pass  # a read-only file: reading it needs no WAL, and a write says so itself
        finally:
            cur.close()

    event.listen(storage.engine, "connect", on_connect)
    storage.engine.dispose()  # connections made from here on get the pragmas


def close_storage(storage) -> None:
    """Release connections (before forking workers, and at the end)."""
    engine = getattr(storage, "engine", None)
    if engine is not None:
        engine.dispose()


@contextlib.contextmanager
def opened_storage(spec: str | None = None, *, create: bool = True):
    """The storage :func:`open_storage` opens, closed (:func:`close_storage`) when the block
    ends, however it ends."""
    storage = open_storage(spec, create=create)
    try:
        yield storage
    finally:
        close_storage(storage)


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    first = text.splitlines()[0].strip()
    return first[:300]


def _is_storage_error(exc: BaseException) -> bool:
    """Whether ``exc`` comes from the storage (database or journal), not from yawtune."""
    import sqlite3

    import optuna

    if isinstance(exc, (optuna.exceptions.StorageInternalError, sqlite3.Error, JournalWriteError)):
        return True
    try:
        from sqlalchemy.exc import SQLAlchemyError
    except ImportError:  # pragma: no cover - optuna depends on sqlalchemy
        return False
    return isinstance(exc, SQLAlchemyError)


def _storage_reason(exc: BaseException) -> str:
    """The most telling line of a storage error: the database's own words (optuna wraps
    them in "An exception is raised during the commit …")."""
    seen = exc
    while seen.__cause__ is not None or seen.__context__ is not None:
        seen = seen.__cause__ or seen.__context__
    orig = getattr(seen, "orig", None)  # a SQLAlchemy DBAPIError carries the driver's error
    return _one_line(orig if orig is not None else seen)


@contextlib.contextmanager
def storage_errors(spec: str | None, what: str = "use"):
    """Turn every error the storage raises inside the block (a read-only file, a corrupt
    page, a lost connection) into a one-line :class:`YawtuneError` naming the storage."""
    try:
        yield
    except YawtuneError:
        raise
    except Exception as exc:  # noqa: BLE001 - filtered below; anything else keeps its traceback
        if not _is_storage_error(exc):
            raise
        reason = _storage_reason(exc)
        hint = ""
        low = reason.lower()
        if "readonly" in low or "read-only" in low or "permission" in low:
            hint = "; the storage is read-only: use a writable copy, or another {storage}"
        elif "no space left" in low or "disk is full" in low or "quota" in low:
            hint = ("; the disk is full: free space, then run the same command again to resume (the finished "
                    "trials are kept)")
        elif "malformed" in low or "not a database" in low or "corrupt" in low:
            hint = "; the file is damaged: restore a backup, or start a new study in another {storage}"
        raise YawtuneError(f"cannot {what} the study storage {describe_storage(spec)}: {reason}{hint}",
                           also=("storage",)) from None
