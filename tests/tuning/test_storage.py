"""The file behind a ``--storage``, whatever spelling names it, and what reading one refuses."""

from pathlib import Path

import pytest

from yawtune.errors import YawtuneError
from yawtune.tuning.storage import check_storage, describe_storage, storage_file


@pytest.mark.parametrize("spec, want", [
    ("s.db", "s.db"), ("./s.db", "s.db"), ("/abs/s.db", "/abs/s.db"), ("journal:x.log", "x.log"), ("x.log", "x.log"),
    ("sqlite:///s.db", "s.db"), ("sqlite:////abs/s.db", "/abs/s.db"), ("sqlite:///s.db?mode=ro", "s.db"),
    ("sqlite:///file:s.db?mode=ro&uri=true", "s.db"), ("sqlite:///file:/abs/s%20t.db?uri=true", "/abs/s t.db"),
    ("sqlite://", None), ("sqlite:///:memory:", None), ("sqlite:///file:m?mode=memory&uri=true", None),
    ("postgresql://user:pw@host/db", None),
])
def test_storage_file_names_the_file_of_every_spelling(spec, want):
    assert storage_file(spec) == (None if want is None else Path(want))


def test_describe_storage_keeps_the_spelling_and_hides_a_password():
    assert describe_storage("sqlite:///file:s.db?mode=ro&uri=true") == "sqlite:///file:s.db?mode=ro&uri=true"
    assert describe_storage("sqlite:///:memory:") == "sqlite:///:memory:"
    assert describe_storage("postgresql://user:secret@host/db") == "postgresql://user:***@host/db"


@pytest.mark.parametrize("spec, create, contains", [
    ("sqlite://", False, "holds no study"), ("sqlite:///:memory:", True, "the study would be lost when optimise ends"),
    ("sqlite:///DIR/s.db?mode=ro", True, "opens the database read-only"),
    ("sqlite:///DIR/s.db?immutable=1", True, "opens the database read-only"),
    ("DIR/none.db", False, "no study storage at"), ("DIR/empty.db", False, "it is an empty file"),
    ("DIR/own.db", False, "a SQLite database of other tables (people)"),
    ("DIR/own.db", True, "yawtune adds no tables to a database of yours"),
])
def test_check_storage_refuses_what_cannot_keep_or_hold_a_study(tmp_path, spec, create, contains):
    import sqlite3

    (tmp_path / "empty.db").write_bytes(b"")
    with sqlite3.connect(tmp_path / "own.db") as con:
        con.execute("CREATE TABLE people (name TEXT)")
    before = (tmp_path / "own.db").read_bytes()
    with pytest.raises(YawtuneError) as exc:
        check_storage(spec.replace("DIR", str(tmp_path)), create=create)
    assert contains in str(exc.value)
    assert (tmp_path / "own.db").read_bytes() == before and (tmp_path / "empty.db").read_bytes() == b""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.db", "own.db"]


def test_check_storage_takes_a_new_or_empty_file_for_optimise(tmp_path):
    (tmp_path / "empty.db").write_bytes(b"")
    check_storage(str(tmp_path / "new.db"))
    check_storage(str(tmp_path / "empty.db"))
    check_storage(f"sqlite:///{tmp_path / 'new.db'}?timeout=5")
