"""Mixed decimal marks (docs/logs.md): a stray decimal comma in a ';'- or tab-separated
file of decimal points is read and counted in one warning, by the one-pass parser too
(it stays fast); in a ','-separated file it splits its cell and is refused with a count."""

from __future__ import annotations

import numpy as np
import pytest

from yawtune.errors import YawtuneError
from yawtune.io.i8quatplay import _numbers, read_i8quatplay

HEAD = "t{d}gyro_z{d}mag_x{d}mag_y{d}mag_z\n"


def _rows(d: str, n: int = 40) -> list[str]:
    return [f"{i / 100:.2f}{d}1.5{d}0.2{d}0.1{d}0.4\n" for i in range(n)]


@pytest.mark.parametrize("d", [";", "\t"])
def test_a_decimal_comma_among_points_is_read_and_counted(d, tmp_path, monkeypatch):
    rows = _rows(d)
    rows[7] = rows[7].replace("1.5", "-8,00E-05")
    rows[30] = rows[30].replace("0.4", "0,5")
    p = tmp_path / "x.csv"
    p.write_text(HEAD.format(d=d) + "".join(rows))
    calls = []
    real = _numbers.read_numbers
    monkeypatch.setattr(_numbers, "read_numbers", lambda *a: calls.append(r := real(*a)) or r)
    log = read_i8quatplay(p)
    assert calls and calls[0] is not None  # read in one pass, not by the slow checked path
    assert log.array("gyro_z")[7] == -8e-05 and log.array("mag_z")[30] == 0.5
    assert log.meta["warnings"] == ["2 cell(s) with a decimal comma in a file of decimal points, first at line 9: "
                                    "read as numbers"]
    monkeypatch.setattr(_numbers, "read_numbers", lambda *a: None)  # Arrow, then the checked path: alike
    again = read_i8quatplay(p)
    assert again.meta["warnings"] == log.meta["warnings"]
    assert again.data.equals(log.data)


def test_a_decimal_point_in_a_file_of_decimal_commas(tmp_path):
    rows = [r.replace(".", ",") for r in _rows(";")]
    rows[3] = "0,03;1.25;0,2;0,1;0,4\n"
    p = tmp_path / "x.csv"
    p.write_text(HEAD.format(d=";") + "".join(rows))
    log = read_i8quatplay(p)
    assert log.array("gyro_z")[3] == 1.25
    assert log.meta["warnings"] == ["1 cell(s) with a decimal point in a file of decimal commas, first at line 5: "
                                    "read as numbers"]


def test_a_decimal_comma_in_a_comma_separated_file_is_refused_with_a_count(tmp_path):
    rows = _rows(",")
    rows[5] = "0.05,-8,00E-05,0.2,0.1,0.4\n"
    rows[9] = "0.09,1,5,0.2,0.1,0.4\n"
    p = tmp_path / "x.csv"
    p.write_text(HEAD.format(d=",") + "".join(rows))
    with pytest.raises(YawtuneError, match=r"x.csv: line 7 has 6 fields, more than the 5 of the header "
                                           r"\(2 such lines\); check the delimiter; a decimal comma in a ','"):
        read_i8quatplay(p)


def test_the_one_pass_parser_counts_the_other_mark(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("1.5;2,5;3.5\n4,5;5.5;6.5\n")
    mixed = np.zeros(2, dtype=np.int64)
    table = _numbers.read_numbers(p, 0, np.arange(3, dtype=np.int64), 3, ";", ".", mixed)
    assert table.T.tolist() == [[1.5, 2.5, 3.5], [4.5, 5.5, 6.5]]
    assert mixed.tolist() == [2, 0]
    p.write_text("1.5,2.5\n")  # in a ','-separated file a comma is the delimiter, never a mark
    assert _numbers.read_numbers(p, 0, np.arange(2, dtype=np.int64), 2, ",", ".", mixed).T.tolist() == [[1.5, 2.5]]
