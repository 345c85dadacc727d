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
    with pytest.raises(ValueError):  # strict JSON: NaN is refused, not written
        dumps({"x": float("nan")})
