"""The one atomic writer and the one JSON encoder."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from yawtune.cli import flag_of
from yawtune.errors import YawtuneError
from yawtune.fileio import atomic_path, dumps, json_default, write_atomic
from yawtune.records import Record


def test_write_atomic_replaces_the_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "sub" / "out.toml"
    write_atomic(target, "a = 1\n")
    write_atomic(target, b"a = 2\n")
    assert target.read_text(encoding="utf-8") == "a = 2\n"
    assert sorted(p.name for p in target.parent.iterdir()) == ["out.toml"]
    # the usual permissions of a new file (a mkstemp file would be 0600)
    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    assert os.stat(target).st_mode & 0o777 == os.stat(plain).st_mode & 0o777


def test_a_failing_writer_leaves_the_old_file_as_it_was(tmp_path):
    target = tmp_path / "r.csv"
    target.write_text("old\n")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("writer failed")
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["r.csv"]


def test_os_error_is_one_line_naming_the_file_and_the_parameter(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(YawtuneError) as info:
        write_atomic(blocker / "out.toml", "x")
    assert str(info.value).startswith(f"{blocker / 'out.toml'}: cannot write (")
    assert "\n" not in str(info.value)
    with pytest.raises(YawtuneError) as info:
        write_atomic(blocker / "out.toml", "x", param="out")
    assert info.value.param == "out"
    assert info.value.render(flag_of).startswith(f"--out {blocker / 'out.toml'}: cannot write (")


class _R(Record):
    def to_json(self):
        return {"r": 1}


def test_json_encoder_takes_numpy_paths_and_results():
    obj = {"f": np.float32(0.5), "i": np.int64(3), "b": np.bool_(True), "a": np.arange(3), "p": Path("x/y"),
           "r": _R()}
    assert json.loads(dumps(obj)) == {"f": 0.5, "i": 3, "b": True, "a": [0, 1, 2], "p": "x/y", "r": {"r": 1}}
    with pytest.raises(TypeError):
        json_default(object())
    # strict JSON: NaN is never written; it becomes null and the object says where
    assert json.loads(dumps({"x": float("nan")})) == {
        "x": None, "warnings": ["1 non-finite number(s) written as null: x"]}


def test_dumps_cannot_emit_invalid_json():
    obj = {"warnings": ["w"], "r": [{"s": {"drift": float("inf"), "rmse": np.float64("-inf")}}, float("nan")]}
    text = dumps(obj)
    assert "Infinity" not in text and "NaN" not in text
    back = json.loads(text)
    assert back["r"] == [{"s": {"drift": None, "rmse": None}}, None]
    assert back["warnings"] == ["w", "3 non-finite number(s) written as null: r[0].s.drift, r[0].s.rmse, r[1]"]
    assert json.loads(dumps([1.0, float("nan")])) == [1.0, None]  # a list at the top: replaced, nowhere to say it
    assert obj["r"][1] != obj["r"][1]  # the caller's object is left as it was


def test_same_file_check_sees_through_spellings_and_links(tmp_path, monkeypatch):
    from yawtune.errors import YawtuneError
    from yawtune.fileio import check_not_input

    log = tmp_path / "v.csv"
    log.write_text("x")
    (tmp_path / "link.csv").symlink_to(log)
    (tmp_path / "hard.csv").hardlink_to(log)
    monkeypatch.chdir(tmp_path)
    for out in ("v.csv", "./v.csv", str(log), "link.csv", "hard.csv", "sub/../v.csv"):
        with pytest.raises(YawtuneError, match="is the input"):
            check_not_input(out, [Path("v.csv")], param="out")
    assert check_not_input("other.csv", [log]) == Path("other.csv")


def test_unwritable_places_are_named_before_any_work(tmp_path):
    from yawtune.fileio import unwritable_reason

    (tmp_path / "file").write_text("x")
    assert unwritable_reason(tmp_path / "new" / "deeper" / "x.csv") is None  # to be created
    assert not list(tmp_path.glob(".*.tmp")) and not (tmp_path / "new").exists()  # the probe leaves nothing
    assert unwritable_reason(tmp_path / "file" / "x.csv") == f"{tmp_path / 'file'} is not a directory"
    assert unwritable_reason(tmp_path) == "it is a directory; give a file name"
    assert unwritable_reason("/proc/x.csv") == "cannot create a file in /proc: No such file or directory"
    assert unwritable_reason("/proc/self/x.csv").startswith("cannot create a file in /proc/self: ")
    assert unwritable_reason(tmp_path / ("n" * 300 + ".csv")).endswith("File name too long")
