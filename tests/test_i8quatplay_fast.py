"""The reader's paths: a plain export is parsed in one pass (``_numbers``), a
regular file is streamed by pyarrow, anything else is read by the checked pandas path.
All must give the same log, bit for bit, or the same one-line error, so each case here is
read every way and compared."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from yawtune.errors import YawtuneError
from yawtune.io.i8quatplay import _numbers
from yawtune.io.i8quatplay import reader as i8quatplay_reader
from yawtune.io.i8quatplay import plan_read, read_i8quatplay, write_i8quatplay
from yawtune.log import log_from_arrays

REPO = Path(__file__).resolve().parents[1]
HEADER = "t;gyro_z;mag_x;mag_y;mag_z\n"
ROWS = ["0,00;1,5;0,2;0,1;0,4\n", "0,01;1,6;0,2;0,1;0,4\n", "0,02;1,7;0,2;0,1;0,4\n"]


def _with(row: str) -> str:
    return HEADER + ROWS[0] + row + ROWS[2]


# (file text, whether the fast path reads it, whether the one-pass parser of a plain export does)
CASES = {
    "plain": (HEADER + "".join(ROWS), True, True),
    "no line break at the end": (HEADER + "".join(ROWS)[:-1], True, True),
    "blank lines at the end": (HEADER + "".join(ROWS) + "\n\n", True, False),
    "a blank line inside": (HEADER + ROWS[0] + "\n" + ROWS[1] + ROWS[2], True, False),
    "an empty cell": (_with("0,01;;0,2;0,1;0,4\n"), True, True),
    "an empty last cell": (_with("0,01;1,6;0,2;0,1;\n"), True, True),
    "a NaN cell": (_with("0,01;NaN;0,2;0,1;0,4\n"), True, False),
    "an infinite cell": (_with("0,01;inf;0,2;0,1;0,4\n"), True, False),
    "spaces around a number": (_with("0,01; 1,6 ;0,2;0,1;0,4\n"), True, False),
    "quoted numbers": (_with('"0,01";"1,6";0,2;0,1;0,4\n'), True, False),
    "a plus sign": (_with("0,01;+1,6;0,2;0,1;0,4\n"), True, False),
    "exponents": (_with("1E-2;-1,6e+00;2e-1;0,1E0;4e-1\n"), True, True),
    "many digits": (_with("0,01;1,0000000000000000000001;0,20000000000000001;-123456789012345678901;0,4\n"),
                    True, True),
    "CRLF": ((HEADER + "".join(ROWS)).replace("\n", "\r\n"), True, True),
    "comments before the header": ("// exported\n% by hand\n" + HEADER + "".join(ROWS), True, True),
    "a BOM": ("\ufeff" + HEADER + "".join(ROWS), True, True),
    "a numeric extra column": (HEADER.replace("\n", ";temp\n") + "".join(r.replace("\n", ";21,5\n") for r in ROWS),
                               True, True),
    "framing fields": ("$;" + HEADER.replace("\n", ";#\n") + "".join("$;" + r.replace("\n", ";#\n") for r in ROWS),
                       True, True),
    "units to scale": (HEADER.replace("gyro_z", "gyro_z [rad/s]").replace("mag_x;mag_y;mag_z", "mag_x [uT];mag_y [uT];"
                                                                     "mag_z [uT]") + "".join(ROWS), True, True),
    "a cell beyond the bounds": (_with("0,01;1e9;0,2;0,1;0,4\n"), True, True),
    "time going backwards": (HEADER + ROWS[1] + ROWS[0] + ROWS[2], True, True),
    "a trailing delimiter": (HEADER + "".join(r.replace("\n", ";\n") for r in ROWS), False, False),
    "a short row": (_with("0,01;1,6;0,2\n"), False, False),
    "a long row": (_with("0,01;1,6;0,2;0,1;0,4;9;9\n"), False, False),
    "a text cell": (_with("0,01;abc;0,2;0,1;0,4\n"), False, False),
    # read by the one-pass parser (and counted), not by Arrow: both marks are read alike
    "a decimal point in a comma file": (_with("0,01;1.6;0,2;0,1;0,4\n"), False, True),
    "a text extra column": (HEADER.replace("\n", ";note\n") + "".join(r.replace("\n", ";ok\n") for r in ROWS),
                            False, False),
    "a lone CR as line break": ((HEADER + "".join(ROWS)).replace("\n", "\r"), False, False),
    "no data rows": (HEADER, False, False),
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


def _arrow_only(monkeypatch):
    monkeypatch.setattr(_numbers, "read_numbers", lambda *a: None)


def _parsed_in_one_pass(path: Path):
    """The one-pass parser's columns of ``path`` ({name: array}), or None when it gives up."""
    plan = plan_read(path)
    used = [c for c in plan.columns if c.how not in ("framing", "ignored")]
    offset = i8quatplay_reader._body_offset(path, plan.first_data_line)
    if offset is None:  # the reader does not get this far
        return None
    col_of_field = np.full(len(plan.columns), -1, dtype=np.int64)
    col_of_field[[c.index for c in used]] = np.arange(len(used))
    table = _numbers.read_numbers(path, offset, col_of_field, len(used), plan.delimiter, plan.decimal)
    return None if table is None else {c.name: table[i] for i, c in enumerate(used)}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("fix_gaps", [False, True])
def test_every_path_reads_a_file_alike(case, fix_gaps, tmp_path, monkeypatch):
    text, fast, one_pass = CASES[case]
    path = tmp_path / "log.csv"
    path.write_bytes(text.encode("utf-8"))
    plan = plan_read(path)
    used = [c for c in plan.columns if c.how not in ("framing", "ignored")]
    assert (i8quatplay_reader._read_regular(path, plan, used) is not None) == (fast or one_pass)
    assert (_parsed_in_one_pass(path) is not None) == one_pass
    parsed = _outcome(path, fix_gaps=fix_gaps)
    _arrow_only(monkeypatch)
    assert (i8quatplay_reader._read_regular(path, plan, used) is not None) == fast
    assert parsed == _outcome(path, fix_gaps=fix_gaps)
    _checked_only(monkeypatch)
    assert parsed == _outcome(path, fix_gaps=fix_gaps)


def _number_texts(rng, n: int) -> list[str]:
    """Numbers as exports and repr write them, and the hard cases of a decimal parser: 1 to 22
    significant digits, leading and trailing zeros, -0, exponents near the fast path's edge
    (±22) and beyond, the halfway cases of shortest repr, subnormals, the largest doubles."""
    out = [repr(float(v)) for v in rng.normal(0, 1, n // 4)]  # 17 digits: left to Python's float
    out += [repr(round(float(v), int(d))) for v, d in zip(rng.normal(0, 300, n // 4), rng.integers(0, 9, n // 4),
                                                          strict=True)]
    digits = rng.integers(1, 23, n // 4)
    out += ["".join(rng.choice(list("0123456789"), int(d))) for d in digits]
    out += [f"{m}e{e}" for m, e in zip(rng.integers(0, 10**6, n // 8), rng.integers(-30, 31, n // 8), strict=True)]
    out += [f"{a}.{b}" for a, b in zip(rng.integers(0, 10**9, n // 8), rng.integers(0, 10**9, n // 8), strict=True)]
    out += ["0", "-0", "0.0", "-0.0", "00012.5000", "9007199254740992", "9007199254740993", "1e22", "1e23",
            "1.7976931348623157e308", "5e-324", "2.2250738585072014e-308", "123456789012345678", "0.1e-21",
            "4.35", "8.41", "0.000000000000000000001", "1234567890123456789012"]
    return [("-" + t if t[0] != "-" and rng.random() < 0.5 else t) for t in out]


@pytest.mark.parametrize("dialect", ["de", "en"])
def test_the_one_pass_parser_rounds_every_number_as_arrow_and_python(dialect, tmp_path, monkeypatch):
    # its fast path (m · 10^e in one IEEE operation) and its cells left to Python's float
    # both give the correctly rounded double: bit for bit Arrow's and float()'s
    rng = np.random.default_rng(21)
    texts = _number_texts(rng, 4000)
    texts += [""] * 3  # empty cells: NaN
    texts = texts[: len(texts) // 3 * 3]
    sep, dec = (";", ",") if dialect == "de" else (",", ".")
    cells = [t.replace(".", dec) for t in texts]
    rows = [sep.join(cells[i:i + 3]) for i in range(0, len(cells), 3)]
    path = tmp_path / "numbers.csv"
    path.write_text(sep.join(["t", "gyro_z", "extra"]) + "\n" + "\n".join(rows) + "\n")
    parsed = _parsed_in_one_pass(path)
    assert parsed is not None
    got = np.column_stack([parsed["t"], parsed["gyro_z"], parsed["extra"]]).reshape(-1)
    want = np.array([float(t) if t else np.nan for t in texts])
    assert got.tobytes() == want.tobytes()
    plan = plan_read(path)
    _arrow_only(monkeypatch)
    arrow = i8quatplay_reader._read_regular(path, plan, [c for c in plan.columns])
    assert np.column_stack([arrow["t"], arrow["gyro_z"], arrow["extra"]]).reshape(-1).tobytes() == want.tobytes()


@pytest.mark.parametrize("block", [64, 100, 4096])
def test_lines_cut_by_the_blocks_and_a_short_estimate_read_alike(block, tmp_path, monkeypatch):
    # a line cut at a block's end moves to the next block; a first block of long lines
    # underestimates the rows (the table grows); the table's spare room is closed up
    lines = [f"{i / 100:.2f};-{i}e-3;123456.{i}000000000" for i in range(200)] + [f"{i / 100:.2f};{i % 7};0.{i % 10}"
                                                                                for i in range(200, 3000)]
    path = tmp_path / "log.csv"
    path.write_text("t;gyro_z;mag_x\n" + "\n".join(lines).replace(".", ",") + "\n")
    monkeypatch.setattr(_numbers, "BLOCK", block)
    statuses = []
    parse = _numbers._parse_block

    def spy(*args):
        result = parse(*args)
        statuses.append(result[0])
        return result

    monkeypatch.setattr(_numbers, "_parse_block", spy)
    parsed = _parsed_in_one_pass(path)
    assert parsed is not None and len(parsed["t"]) == len(lines)
    assert _numbers._FULL in statuses
    table = np.column_stack(list(parsed.values()))
    want = np.array([[float(c) for c in line.split(";")] for line in lines])
    assert table.tobytes() == want.tobytes()
    assert _as_one_buffer(list(parsed.values()))
    monkeypatch.setattr(_numbers, "BLOCK", 16)  # a line longer than a block: the other paths read it
    assert _parsed_in_one_pass(path) is None


def _as_one_buffer(columns) -> bool:
    """Whether the columns lie one after the other in one buffer (the (n, 3) views need it)."""
    base = columns[0].__array_interface__["data"][0]
    return all(c.__array_interface__["data"][0] == base + j * 8 * len(c) for j, c in enumerate(columns))


@pytest.mark.parametrize("name", ["static_magnet", "flight", "quad_tools"])
@pytest.mark.parametrize("dialect", ["de", "en"])
def test_shipped_logs_read_bit_identically_every_way(name, dialect, tmp_path, monkeypatch):
    log = read_i8quatplay(REPO / "logs" / f"{name}.csv")
    path = write_i8quatplay(log, tmp_path / f"{name}.csv", dialect)
    assert _parsed_in_one_pass(path) is not None  # a plain export: the one-pass parser reads it
    streamed = _outcome(path)
    assert streamed[0] == "log"
    _arrow_only(monkeypatch)
    assert streamed == _outcome(path)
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


def test_adjacent_columns_give_the_filter_an_n_by_3_array_without_a_copy(tmp_path):
    log = read_i8quatplay(REPO / "logs" / "static_magnet.csv")
    gyro, mag = log.gyro(), log.mag()
    for block, names in ((gyro, ("gyro_x", "gyro_y", "gyro_z")), (mag, ("mag_x", "mag_y", "mag_z"))):
        columns = [log.data[c].to_numpy() for c in names]
        assert block.shape == (len(log), 3) and block.flags.f_contiguous and not block.flags.writeable
        assert all(np.shares_memory(block[:, j], col) for j, col in enumerate(columns))
        np.testing.assert_array_equal(block, np.column_stack(columns))
    # columns scaled to canonical units stay where they were read
    scaled = tmp_path / "scaled.csv"
    scaled.write_text("t;gyro_x [rad/s];gyro_y [rad/s];gyro_z [rad/s];mag_x [uT];mag_y [uT];mag_z [uT]\n"
                      + "".join(f"{i / 100:.2f};0.{i};0.{i + 1};-0.{i + 2};1{i}.5;2{i}.25;-3{i}\n"
                                for i in range(50)).replace(".", ","))
    scaled_log = read_i8quatplay(scaled)
    for block, names in ((scaled_log.gyro(), ("gyro_x", "gyro_y", "gyro_z")),
                         (scaled_log.mag(), ("mag_x", "mag_y", "mag_z"))):
        assert not block.flags.writeable and np.shares_memory(block, scaled_log.data[names[0]].to_numpy())
    np.testing.assert_array_equal(scaled_log.mag()[1], [0.115, 0.2125, -0.31])  # µT → G: 11.5 µT = 0.115 G
    # columns that do not lie in order in one buffer are copied, as before
    built = log_from_arrays(t=log.t, gyro_z=log.data["gyro_z"].to_numpy(), gyro_y=np.zeros(len(log)),
                            gyro_x=log.data["gyro_x"].to_numpy(), mag_x=np.ones(len(log)),
                            mag_y=np.ones(len(log)), mag_z=np.ones(len(log)))
    copied = built.gyro()
    assert copied.flags.writeable and not np.shares_memory(copied, built.data["gyro_x"].to_numpy())
    np.testing.assert_array_equal(copied[:, [0, 2]], gyro[:, [0, 2]])
