"""The database driver of a PostgreSQL storage is an extra (yawtune[postgres]), not a core dependency."""

from __future__ import annotations

import sys

import pytest


@pytest.mark.parametrize("url", ["postgresql://u@127.0.0.1:1/db", "postgresql+psycopg2://u@127.0.0.1:1/db"])
def test_a_postgres_storage_without_its_driver_names_the_extra(monkeypatch, url):
    """Without psycopg2 (nor psycopg 3), --storage postgresql://… is one line that says
    which package is missing and which extra brings it, before any connection is tried."""
    from yawtune.errors import YawtuneError
    from yawtune.tuning.storage import open_storage

    for name in ("psycopg2", "psycopg", "psycopg2.extensions", "psycopg2.extras"):
        monkeypatch.setitem(sys.modules, name, None)  # import raises ImportError
    with pytest.raises(YawtuneError) as err:
        open_storage(url)
    msg = str(err.value)
    assert "\n" not in msg and err.value.param == "storage"
    assert "the database driver is not installed (psycopg" in msg
    assert msg.endswith("install yawtune's postgres extra: pip install 'yawtune[postgres]'"), msg


def test_a_sqlite_url_needs_no_extra(tmp_path):
    """The hint is only for PostgreSQL: a SQLite URL opens with the core dependencies."""
    from yawtune.tuning.storage import close_storage, open_storage

    st = open_storage(f"sqlite:///{tmp_path / 'x.db'}")
    close_storage(st)
    assert (tmp_path / "x.db").is_file()
