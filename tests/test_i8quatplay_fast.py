"""The reader's two paths (issue 21): a regular file is streamed by pyarrow, anything else
is read by the checked pandas path. Both must give the same log, bit for bit, or the same
one-line error, so each case here is read both ways and compared."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from yawtune.errors import YawtuneError
from yawtune.io.i8quatplay import reader as i8quatplay_reader
from yawtune.io.i8quatplay import plan_read, read_i8quatplay, write_i8quatplay
from yawtune.log import log_from_arrays

REPO = Path(__file__).resolve().parents[1]
HEADER = "t;gyro_z;mag_x;mag_y;mag_z\n"
ROWS = ["0,00;1,5;0,2;0,1;0,4\n", "0,01;1,6;0,2;0,1;0,4\n", "0,02;1,7;0,2;0,1;0,4\n"]


def _with(row: str) -> str:
    return HEADER + ROWS[0] + row + ROWS[2]


# (file text, whether the fast path reads it)
CASES = {
    "plain": (HEADER + "".join(ROWS), True),
    "blank lines at the end": (HEADER + "".join(ROWS) + "\n\n", True),
    "a blank line inside": (HEADER + ROWS[0] + "\n" + ROWS[1] + ROWS[2], True),
    "an empty cell": (_with("0,01;;0,2;0,1;0,4\n"), True),
    "a NaN cell": (_with("0,01;NaN;0,2;0,1;0,4\n"), True),
    "an infinite cell": (_with("0,01;inf;0,2;0,1;0,4\n"), True),
    "spaces around a number": (_with("0,01; 1,6 ;0,2;0,1;0,4\n"), True),
    "quoted numbers": (_with('"0,01";"1,6";0,2;0,1;0,4\n'), True),
    "CRLF": ((HEADER + "".join(ROWS)).replace("\n", "\r\n"), True),
    "comments before the header": ("// exported\n% by hand\n" + HEADER + "".join(ROWS), True),
    "a BOM": ("\ufeff" + HEADER + "".join(ROWS), True),
    "a numeric extra column": (HEADER.replace("\n", ";temp\n") + "".join(r.replace("\n", ";21,5\n") for r in ROWS),
                               True),
    "a cell beyond the bounds": (_with("0,01;1e9;0,2;0,1;0,4\n"), True),
    "time going backwards": (HEADER + ROWS[1] + ROWS[0] + ROWS[2], True),
    "a trailing delimiter": (HEADER + "".join(r.replace("\n", ";\n") for r in ROWS), False),
    "a short row": (_with("0,01;1,6;0,2\n"), False),
    "a long row": (_with("0,01;1,6;0,2;0,1;0,4;9;9\n"), False),
    "a text cell": (_with("0,01;abc;0,2;0,1;0,4\n"), False),
    "a decimal point in a comma file": (_with("0,01;1.6;0,2;0,1;0,4\n"), False),
    "a text extra column": (HEADER.replace("\n", ";note\n") + "".join(r.replace("\n", ";ok\n") for r in ROWS), False),
    "a lone CR as line break": ((HEADER + "".join(ROWS)).replace("\n", "\r"), False),
    "no data rows": (HEADER, False),
}


def _outcome(path: Path, **kw):
    try:
        log = read_i8quatplay(path, **kw)
    except YawtuneError as exc:
        return "error", str(exc)
    data = {c: (log.data[c].to_numpy().tobytes() if log.data[c].dtype.kind == "f" else list(log.data[c]))
            for c in log.data.columns}
    return "log", data, log.meta


def _checked_only(monkeypatch):
    monkeypatch.setattr(i8quatplay_reader, "_read_regular", lambda *a: None)


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("fix_gaps", [False, True])
def test_both_paths_read_a_file_alike(case, fix_gaps, tmp_path, monkeypatch):
    text, fast = CASES[case]
    path = tmp_path / "log.csv"
    path.write_bytes(text.encode("utf-8"))
    plan = plan_read(path)
    used = [c for c in plan.columns if c.how not in ("framing", "ignored")]
    assert (i8quatplay_reader._read_regular(path, plan, used) is not None) == fast
    streamed = _outcome(path, fix_gaps=fix_gaps)
    _checked_only(monkeypatch)
    assert streamed == _outcome(path, fix_gaps=fix_gaps)


@pytest.mark.parametrize("name", ["static_magnet", "flight", "quad_tools"])
@pytest.mark.parametrize("dialect", ["de", "en"])
def test_shipped_logs_read_bit_identically_both_ways(name, dialect, tmp_path, monkeypatch):
    log = read_i8quatplay(REPO / "logs" / f"{name}.csv")
    path = write_i8quatplay(log, tmp_path / f"{name}.csv", dialect)
    streamed = _outcome(path)
    assert streamed[0] == "log"
    _checked_only(monkeypatch)
    assert streamed == _outcome(path)


def test_the_log_holds_the_streamed_arrays_themselves(tmp_path, monkeypatch):
    # no second copy of a long log: the DataFrame is built on the arrays as read
    n = 20_000
    t = np.arange(n) / 100.0
    rng = np.random.default_rng(3)
    path = write_i8quatplay(log_from_arrays(t=t, gyro_z=rng.normal(0, 1, n), mag_x=rng.normal(0.2, 0.01, n),
                                            mag_y=rng.normal(0.0, 0.01, n), mag_z=rng.normal(0.4, 0.01, n)),
                            tmp_path / "long.csv", "de")
    read = {}
    stream = i8quatplay_reader._read_regular

    def keep(*args):
        read.update(stream(*args))
        return read

    monkeypatch.setattr(i8quatplay_reader, "_read_regular", keep)
    log = read_i8quatplay(path)
    assert len(log) == n and sorted(read) == ["gyro_z", "mag_x", "mag_y", "mag_z", "t"]
    np.testing.assert_array_equal(read["t"], t)
    for name, values in read.items():
        assert np.shares_memory(log.data[name].to_numpy(), values), name


def test_adjacent_columns_give_the_filter_an_n_by_3_array_without_a_copy():
    log = read_i8quatplay(REPO / "logs" / "static_magnet.csv")
    gyro, mag = log.gyro(), log.mag()
    for block, names in ((gyro, ("gyro_x", "gyro_y", "gyro_z")), (mag, ("mag_x", "mag_y", "mag_z"))):
        columns = [log.data[c].to_numpy() for c in names]
        assert block.shape == (len(log), 3) and block.flags.f_contiguous and not block.flags.writeable
        assert all(np.shares_memory(block[:, j], col) for j, col in enumerate(columns))
        np.testing.assert_array_equal(block, np.column_stack(columns))
    # columns that do not lie in order in one buffer are copied, as before
    built = log_from_arrays(t=log.t, gyro_z=log.data["gyro_z"].to_numpy(), gyro_y=np.zeros(len(log)),
                            gyro_x=log.data["gyro_x"].to_numpy(), mag_x=np.ones(len(log)),
                            mag_y=np.ones(len(log)), mag_z=np.ones(len(log)))
    copied = built.gyro()
    assert copied.flags.writeable and not np.shares_memory(copied, built.data["gyro_x"].to_numpy())
    np.testing.assert_array_equal(copied[:, [0, 2]], gyro[:, [0, 2]])
