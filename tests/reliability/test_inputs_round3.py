"""Small input and formatting classes of the third hostile round: each a number or a name
shown as the user would not expect, or an input accepted that should be refused."""

import json
import shutil
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _one_line_error(code: int, err: str, *needles: str) -> None:
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    for n in needles:
        assert n in lines[0], err


def test_a_seconds_set_shows_its_mean_size_rounded_and_json_keeps_it(run, tmp_path, monkeypatch):
    for f in ("small_de.csv", "small_de.json"):
        shutil.copy(REPO / "tests" / "data" / f, tmp_path)
    monkeypatch.chdir(tmp_path)
    args = ["optimise", "small_de.csv", "--trials", "2", "--seed", "1", "--workers", "1", "--no-progress",
            "--storage", "sqlite:///s.db", "--study", "s", "--param", "timing=seconds",
            "--param", "mean_size=0.4981633676156072"]
    code, out, err = run(*args)
    assert code == 0, err
    row = next(line for line in out.splitlines() if line.startswith("│ optimised (s)"))
    assert row.split("│")[-2].strip() == "0.4982"
    code, js, err = run(*args, "--json")
    assert json.loads(js)["best"]["params"]["mean_size"] == 0.4981633676156072


def test_the_c_header_writes_the_shortest_float32():
    from yawtune.filters.header import parse_c_header
    from yawtune.filters.params import FilterParams

    header = FilterParams(th_diff=0.07 * 0.07).to_c_header()  # 0.004900000000000001 as a double
    line = next(x for x in header.splitlines() if "YAW_FILTER_TH_DIFF " in x)
    assert line.split()[2] == "0.0049f"
    assert parse_c_header(header)["th_diff"] == 0.0049


@pytest.mark.parametrize("toml, name", [('name = "a\\nb"\n', "x.toml"), ("", "a\nb.toml")])
def test_a_set_name_with_a_line_break_is_refused(run, tmp_path, toml, name):
    p = tmp_path / name
    p.write_text(f"[filter]\n{toml}th_gyro = 0.3\n", encoding="utf-8")
    code, out, err = run("replay", REPO / "logs" / "static.csv", "-f", "thesis", "--params", p)
    _one_line_error(code, err, "line break", "'a\\nb'")
    assert out == ""


@pytest.mark.parametrize("top", ["0", "-1"])
def test_study_show_top_below_one_is_refused(run, tmp_path, top):
    code, out, err = run("study", "show", "g", "--storage", f"sqlite:///{tmp_path}/none.db", "--top", top)
    _one_line_error(code, err, f"--top {top}", "at least 1")


def test_the_report_progress_ends_at_100():
    from yawtune.report.build import ReportProgress

    told = []
    stages = ReportProgress(lambda stage, fraction: told.append((stage, round(100 * fraction))))
    stages.step("writing", 0.96)  # the last page written
    stages.step(None, 1.0)
    assert told == [("writing", 96), ("writing", 100)]


@pytest.mark.parametrize("args, needle", [
    (["--scenario", "static", "--scenario", "static"], "--scenario 'static': is given twice"),
    (["--train-seeds", "1,1"], "--train-seeds 1: is given twice"),
    (["--heldout-seeds", "7,7"], "--heldout-seeds 7: is given twice"),
])
def test_a_suite_log_given_twice_is_refused(run, tmp_path, args, needle):
    code, out, err = run("optimise", *args, "--duration", "5", "--trials", "2", "--cv", "2", "--no-progress",
                         "--storage", f"sqlite:///{tmp_path}/s.db")
    _one_line_error(code, err, needle)
    assert not (tmp_path / "s.db").exists()


def test_a_copy_of_a_log_is_refused_as_a_training_and_a_held_out_log(run, tmp_path):
    copy = tmp_path / "copy.csv"
    shutil.copy(REPO / "logs" / "static.csv", copy)
    code, out, err = run("optimise", REPO / "logs" / "static.csv", copy, "--trials", "2", "--no-progress",
                         "--storage", f"sqlite:///{tmp_path}/s.db")
    _one_line_error(code, err, f"LOGS {copy}: is given twice (a copy of", "the same bytes")
    code, out, err = run("optimise", REPO / "logs" / "static.csv", "--holdout", copy, "--trials", "2",
                         "--no-progress", "--storage", f"sqlite:///{tmp_path}/s.db")
    _one_line_error(code, err, f"--holdout {copy}: is the training log", "a copy")


def test_a_manifest_listing_a_copy_is_refused(tmp_path):
    from yawtune.errors import YawtuneError
    from yawtune.manifest import read_manifest

    for name in ("a.csv", "b.csv"):
        shutil.copy(REPO / "logs" / "static.csv", tmp_path / name)
    m = tmp_path / "m.toml"
    m.write_text('[[log]]\npath = "a.csv"\n\n[[log]]\npath = "b.csv"\nsplit = "held-out"\n', encoding="utf-8")
    with pytest.raises(YawtuneError, match=r"log 2 \(b.csv\): a copy of log 1"):
        read_manifest(m)


def test_report_refuses_a_log_given_twice(run, tmp_path):
    copy = tmp_path / "copy.csv"
    shutil.copy(REPO / "logs" / "static.csv", copy)
    for second, how in ((copy, "a copy of"), (REPO / "logs" / "static.csv", "the same file as")):
        code, out, err = run("report", "--quick", "--out", tmp_path / "r.pdf", "--logs", REPO / "logs" / "static.csv",
                             "--logs", second)
        _one_line_error(code, err, f"--logs {second}: is given twice ({how}")
    assert not (tmp_path / "r.pdf").exists()
