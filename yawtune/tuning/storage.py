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
        url = _parsed_url(spec)
        if url is None:
            return spec.split("@")[-1]
        # as given (SQLAlchemy would write sqlite:///file:x.db as file%3Ax.db), the password hidden
        return spec if url.password is None else url.render_as_string(hide_password=True)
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
    """The file a SQLite or journal ``--storage`` keeps its studies in, whatever spelling
    names it: a path, ``journal:PATH``, ``sqlite:///relative.db``, ``sqlite:////abs.db``,
    ``sqlite:///file:x.db?mode=ro&uri=true``. None for a database server or in-memory
    SQLite (no file)."""
    kind, target = storage_kind(spec)
    if kind == "url":
        url = _parsed_url(target)
        return None if url is None or url.get_backend_name() != "sqlite" else _sqlite_url_file(url)
    return Path(target)


def _parsed_url(text: str):
    """``text`` as a SQLAlchemy URL, None when it is not one."""
    try:
        from sqlalchemy.engine import make_url

        return make_url(text)
    except Exception:  # noqa: BLE001 - sqlalchemy raises ArgumentError for bad URLs
        return None


def _sqlite_url_file(url) -> Path | None:
    """The file of a ``sqlite://`` URL (None: in memory). With ``uri=true`` the database is
    an SQLite URI, ``file:x.db``, whose own query the URL's query holds."""
    db = url.database or ""
    if _truthy(url.query.get("uri")) and db.startswith("file:"):
        from urllib.parse import unquote

        db = unquote(db[len("file:"):])
        if db.startswith("//"):  # file://host/path: only the local host means anything to SQLite
            db = db[db.index("/", 2):] if "/" in db[2:] else ""
        if url.query.get("mode") == "memory":
            return None
    if not db or db == ":memory:":
        return None
    return Path(db)


def _truthy(value) -> bool:
    if isinstance(value, tuple):  # a parameter given twice
        value = value[-1]
    return str(value).lower() in ("1", "true", "yes", "on")


def open_storage(spec: str | None = None, *, create: bool = True):
    """Open an Optuna storage (see :func:`storage_kind`). Failures to open or connect are
    one-line :class:`YawtuneError` s.

    With ``create=False`` (``study list/show/export``, ``report --study``) the storage is
    only read: a file storage must exist and hold Optuna's tables (a SQLite file of the
    user's own, or an empty one, is refused and left as it was), a SQLite file is opened
    read-only without creating a ``-wal``/``-shm``/``-journal`` file beside it (see
    :func:`_sqlite_reader`), and a journal is not repaired. See :func:`check_storage` for
    what is refused."""
    kind, target = storage_kind(spec)
    if kind == "journal":
        return _journal_storage(Path(target), create)
    sqlite = _sqlite_target(spec, create)
    if sqlite is None:
        return _rdb_storage(target, describe_storage(spec), create)
    path, shown = sqlite
    if not create:
        return _rdb_storage(f"sqlite:///{path.resolve()}", shown, create, creator=_sqlite_reader(path))
    query = {} if kind == "sqlite" else {k: v for k, v in _parsed_url(target).query.items() if k not in ("uri", "mode")}
    return _rdb_storage(_sqlite_url(path, create, query), shown, create)


def check_storage(spec: str | None = None, *, create: bool = True) -> None:
    """Refuse, before any work, a ``--storage`` that cannot keep (``create``) or hold a
    study, without opening it: in-memory SQLite (``sqlite://``: a study there is gone when
    the command ends), a read-only URL (``?mode=ro``) for optimise, a SQLite file that is
    not an Optuna storage (a database of the user's own, an empty file, when reading), and
    a file storage that must exist but does not."""
    kind, target = storage_kind(spec)
    if kind == "journal":
        _existing_file(Path(target), create, "journal")
        return
    with storage_errors(spec, "open" if create else "read"):  # a damaged file: one line
        _sqlite_target(spec, create)


def _sqlite_target(spec: str | None, create: bool) -> tuple[Path, str] | None:
    """(the file, the storage as messages name it) of a SQLite ``--storage`` that passes
    :func:`check_storage`; None for a database server."""
    kind, target = storage_kind(spec)
    shown = describe_storage(spec)
    if kind == "sqlite":
        path, query = Path(target), {}
    else:
        url = _parsed_url(target)
        if url is None or url.get_backend_name() != "sqlite":
            return None
        path = _sqlite_url_file(url)
        if path is None:
            raise YawtuneError(_IN_MEMORY_WRITE if create else _IN_MEMORY_READ, param="storage", value=shown)
        query = {k: (v[-1] if isinstance(v, tuple) else v) for k, v in url.query.items()}
    if create and (query.get("mode") in _READ_ONLY_MODES or _truthy(query.get("immutable"))):
        raise YawtuneError("opens the database read-only (mode=ro or immutable=1), and optimise writes its "
                           "trials there: drop it from the URL, or use a writable copy", param="storage",
                           value=shown)
    _existing_file(path, create, "SQLite")
    if not create or path.is_file() and path.stat().st_size:
        _check_optuna_tables(path, shown, create)
    return path, shown


_IN_MEMORY_READ = ("is an in-memory SQLite database, which holds no study: each command starts with an empty "
                   "one; give the file the study is in (sqlite:///FILE.db or FILE.db)")
_IN_MEMORY_WRITE = ("is an in-memory SQLite database: the study would be lost when optimise ends (and worker "
                    "processes could not share it); give a file (sqlite:///FILE.db or FILE.db) to keep it")
#: SQLite URI parameters that only read (a ``?mode=ro`` storage cannot take trials)
_READ_ONLY_MODES = ("ro",)
#: the tables every Optuna RDB storage has (optuna.storages._rdb.models)
_OPTUNA_TABLES = frozenset({"studies", "trials", "version_info"})


def _sqlite_reader(path: Path):
    """A DB-API connection factory that opens ``path`` read-only and leaves no file behind.

    ``mode=ro``: no write, no write lock. SQLite still creates the ``-wal`` and ``-shm``
    files of a database in WAL mode (which optimise sets) when they are missing, and a
    read-only connection cannot remove them afterwards; so where there is no ``-wal``
    beside it (no writer, nothing waiting to be folded in) the file is opened
    ``immutable=1`` too, without any lock or side file. With a ``-wal`` beside it (a
    writer is at work) the plain read-only opening reads its latest commits."""
    import sqlite3
    from urllib.parse import quote

    uri = f"file:{quote(str(path.resolve()))}?mode=ro"
    if not Path(f"{path}-wal").exists():
        uri += "&immutable=1"

    def connect():
        return sqlite3.connect(uri, uri=True, timeout=120, check_same_thread=False)

    return connect


def _check_optuna_tables(path: Path, shown: str, create: bool) -> None:
    """Refuse a SQLite file without Optuna's tables: a database of the user's own (whose
    tables optimise would add to, and reading would create) or an empty file."""
    con = _sqlite_reader(path)()
    try:
        names = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    finally:
        con.close()
    if names >= _OPTUNA_TABLES or (create and not names):
        return
    what = ("an empty file" if not path.stat().st_size else "a SQLite database without Optuna's tables" if not names
            else f"a SQLite database of other tables ({', '.join(sorted(names)[:3])}{', …' if len(names) > 3 else ''})")
    hint = ("give the file that optimise --storage wrote" if not create else
            "give another {storage} file; yawtune adds no tables to a database of yours")
    raise YawtuneError(f"no Optuna study storage: it is {what}; {hint}", param="storage", value=shown)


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
        if create:
            path.parent.mkdir(parents=True, exist_ok=True)
        return JournalStorage(all_or_nothing_journal_backend(path, repair=create))
    except (OSError, ValueError) as exc:
        raise YawtuneError(f"cannot open journal storage {path}: {_one_line(exc)}") from None
    except Exception as exc:  # noqa: BLE001 - a corrupt journal raises what the json reader raises
        raise YawtuneError(f"cannot read journal storage {path}: {_one_line(exc)}") from None


def _sqlite_url(path: Path, create: bool, query: dict | None = None) -> str:
    """The ``sqlite:///`` URL of ``path`` (its parent directory made), with ``query``."""
    from urllib.parse import urlencode

    _existing_file(path, create, "SQLite")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise YawtuneError(f"cannot create {path.parent}: {_one_line(exc)}") from None
    return f"sqlite:///{path.resolve()}" + (f"?{urlencode(query)}" if query else "")


def _rdb_storage(url: str, shown: str, create: bool, creator=None):
    """An Optuna RDBStorage on ``url`` (``shown`` names it in messages, password hidden;
    ``creator``: the DB-API connection factory of a read-only SQLite file). Reading
    (``create=False``) creates no table: a database without Optuna's is refused."""

    try:
        from sqlalchemy.engine import make_url

        parsed = make_url(url)
    except Exception as exc:  # noqa: BLE001 - sqlalchemy raises ArgumentError for bad URLs
        raise YawtuneError(f"not a database URL ({_one_line(exc)})", param="storage", value=shown) from None
    url = _with_driver(parsed, url)
    backend = parsed.get_backend_name()
    engine_kwargs, heartbeat = _engine_settings(parsed, create)
    if creator is not None:
        engine_kwargs = {**engine_kwargs, "creator": creator}
        engine_kwargs.pop("connect_args", None)
    try:
        storage = _new_rdb_storage(url, engine_kwargs, heartbeat, skip_table_creation=not create)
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


def _new_rdb_storage(url: str, engine_kwargs: dict, heartbeat: dict, attempts: int = 5, *,
                     skip_table_creation: bool = False):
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
                return optuna.storages.RDBStorage(url, engine_kwargs=engine_kwargs,
                                                  skip_table_creation=skip_table_creation, **heartbeat)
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
