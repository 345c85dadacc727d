"""Tables at any terminal width: a number is shown with all its digits or not at all.

At a narrow terminal rich used to crop cells to fit (``47.993`` as ``47``, ``0.336`` as
``0.33``, at 40 columns the drift and rmse columns empty). Each command's table is drawn at
40, 55, 70 and 80 columns and compared with the same command at a width where nothing is
squeezed and with its ``--json``: every number a narrow table shows is one the wide table
shows and one that ``--json`` gives (rounded to the digits shown); every column kept has a
header and at least one filled cell; the columns left out are named.
"""

import json
import re
import shutil
import sys
from pathlib import Path

import pytest


REPO = Path(__file__).resolve().parents[2]
WIDTHS = (40, 55, 70, 80)
#: a number as a cell shows it: delimited by blanks or the table's rules, maybe with " %"
NUMBER = re.compile(r"(?:(?<=[\s│┃])|^)([-+]?\d+(?:\.\d*)?(?:e[-+]\d+)?)(?=[\s│┃%]|$)")


def _at(monkeypatch, width: int) -> None:
    from yawtune import cli

    monkeypatch.setattr(cli.console, "width", width)
    monkeypatch.setattr(cli.err_console, "width", width)


def _numbers(out: str) -> list[str]:
    """The numbers in the tables' lines (boxed, or a listing's blank-separated columns), not in prose."""
    return [m for line in out.splitlines() if line.startswith(("│", "┃")) or "  " in line.strip()
            for m in NUMBER.findall(line)]


def _json_numbers(obj) -> list[float]:
    """Every number in ``obj``, and those written in its strings (a trial's name, a valid range)."""
    if isinstance(obj, bool):
        return []
    if isinstance(obj, str):
        return [float(x) for x in re.findall(r"\d+(?:\.\d+)?", obj)]
    if isinstance(obj, int | float):
        return [float(obj)]
    if isinstance(obj, dict):
        return [x for v in obj.values() for x in _json_numbers(v)]
    if isinstance(obj, list):
        return [x for v in obj for x in _json_numbers(v)]
    return []


def _rounds_to(token: str, values: list[float]) -> bool:
    """Whether some value (or, for a percentage, 100 × it) shown with the token's digits is the token."""
    shown = float(token)
    if "e" in token:
        return any(abs(v - shown) <= abs(shown) * 0.06 for v in values)
    digits = len(token.partition(".")[2])
    return any(f"{x:.{digits}f}" in (token, token.lstrip("+"), f"{shown:.{digits}f}")
               for v in values for x in (v, 100 * v))


def _boxed_columns(out: str) -> list[list[str]]:
    """The columns of every boxed table in ``out``: per column its header and cell text."""
    tables, columns = [], None
    for line in out.splitlines():
        if line.startswith("┏"):
            columns = None
        elif line.startswith(("┃", "│")):
            cells = [c.strip() for c in line.strip("┃│").split("┃" if line.startswith("┃") else "│")]
            if columns is None:
                columns = [[] for _ in cells]
                tables.append(columns)
            for col, c in zip(columns, cells, strict=True):
                col.append(c)
    return tables


def _check(out_narrow: str, out_wide: str, obj, width: int) -> None:
    wide = set(_numbers(out_wide))
    values = _json_numbers(obj)
    for token in _numbers(out_narrow):
        assert token in wide, f"{width} columns show {token!r}, which the wide table does not:\n{out_narrow}"
        assert _rounds_to(token, values), f"{width} columns show {token!r}, which --json does not give"
    for table in _boxed_columns(out_narrow):
        for col in table:
            assert any(col), f"{width} columns: a column with neither header nor cells:\n{out_narrow}"
    for line in out_narrow.splitlines():
        assert len(line) <= max(width, 40) or not line.startswith(("│", "┃", "┏", "└")), line


def _widths(run, monkeypatch, args, wide_width: int = 250):
    _at(monkeypatch, wide_width)
    code, wide, err = run(*args)
    assert code == 0, err
    code, js, err = run(*args, "--json")
    assert code == 0, err
    obj = json.loads(js)
    outs = {}
    for w in WIDTHS:
        _at(monkeypatch, w)
        code, out, err = run(*args)
        assert code == 0, err
        _check(out, wide, obj, w)
        outs[w] = out
    return wide, outs


@pytest.mark.slow
def test_replay_keeps_every_digit_at_every_width(run, monkeypatch):
    wide, outs = _widths(run, monkeypatch, ["replay", "logs/static_magnet.csv"])
    assert "47.935" in wide and "162.167" in wide and "0.354" in wide
    # 40 columns: the first score columns whole, the rest named instead of cropped
    assert "47.935" in outs[40] and "0.354" in outs[40]
    assert "more columns: max_abs [deg], detections, not ready (not shown at 40 columns)" in " ".join(
        outs[40].split())
    assert "162.167" in outs[55] and "162.167" in outs[70]
    assert "--wide" in outs[40]


@pytest.mark.slow
def test_optimise_and_study_show_keep_every_digit(run, monkeypatch, tmp_path):
    for f in ("small_de.csv", "small_de.json"):
        shutil.copy(REPO / "tests" / "data" / f, tmp_path)
    monkeypatch.chdir(tmp_path)
    args = ["optimise", "small_de.csv", "--trials", "6", "--seed", "1", "--workers", "1", "--no-progress",
            "--storage", "sqlite:///study.db", "--study", "g", "--out", "g.toml"]
    code, out, err = run(*args)
    assert code == 0, err
    # the study is complete: the same command prints the same tables without another trial
    _widths(run, monkeypatch, args)
    _widths(run, monkeypatch, ["study", "show", "g", "--storage", "sqlite:///study.db"])


@pytest.mark.slow
def test_benchmark_keeps_every_digit(run, monkeypatch, tmp_path):
    sys.path.insert(0, str(REPO / "tests"))
    from broad_synthetic import write_trials

    directory = write_trials(tmp_path / "broad", 2)
    _widths(run, monkeypatch, ["benchmark", "broad", str(directory)])


def test_params_keeps_every_digit(run, monkeypatch):
    _widths(run, monkeypatch, ["params", "--preset", "tab6"])


@pytest.mark.parametrize("width", WIDTHS)
def test_a_squeezed_table_drops_whole_columns_and_folds_its_labels(capsys, monkeypatch, width):
    """The renderer alone (what replay draws for logs/static_magnet.csv): every number whole."""
    from rich.table import Table

    from yawtune.cli import common

    monkeypatch.setattr(common.console, "width", width)
    table = Table()
    table.add_column("filter", no_wrap=True)
    for h in ("drift\n[deg]", "rmse\n[deg]", "max_abs\n[deg]", "detections", "not ready"):
        table.add_column(h, justify="right", no_wrap=True)
    rows = [("gyro", "3.747", "1.940", "3.790", "–", "–"), ("concept1[firmware]", "3.684", "1.905", "3.727", "261",
                                                              "97.8 %"),
            ("reject[firmware]", "-0.192", "47.993", "161.926", "28", "10.5 %")]
    for r in rows:
        table.add_row(*r)
    dropped = common._print_table(table) or []
    out = capsys.readouterr().out
    shown = set(_numbers(out))
    kept = 5 - len(dropped)
    for r in rows:
        for cell in r[1:1 + kept]:
            if cell != "–":
                assert cell.split()[0] in shown, (cell, out)
    assert shown <= {c.split()[0] for r in rows for c in r[1:]}  # no number cut short
    assert all(len(line) <= width for line in out.splitlines() if line.startswith(("│", "┃")))
    assert (width >= 70) == (not dropped) and kept >= 2  # drift and rmse at 40 columns too
    if dropped:
        assert "more columns: " + ", ".join(dropped) in " ".join(out.split())
