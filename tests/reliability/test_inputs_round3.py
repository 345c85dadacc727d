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


@pytest.mark.slow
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


def _log_with_gaps(tmp_path, rows=range(19, 21), jump: float = 0.0) -> Path:
    """60 samples at 100 Hz whose filter mode goes 0 → 2 and disturbed flag 0 → 1 at row 21,
    with the time, the mode and the flag empty in ``rows``; ``jump`` s added to the time after them."""
    lines = ["t,gyro_z,mag_x,mag_y,mag_z,filter_mode,truth_disturbed"]
    for i in range(60):
        t = i / 100 + (jump if i > max(rows) else 0.0)
        mode, flag = (0, 0) if i < 21 else (2, 1)
        cells = [repr(t), "10.0", "0.202", "-0.01", "0.442", str(mode), str(flag)]
        if i in rows:
            cells[0] = cells[5] = cells[6] = ""
        lines.append(",".join(cells))
    p = tmp_path / "gaps.csv"
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return p


def test_fix_gaps_holds_the_codes_and_puts_the_time_on_the_step_grid(tmp_path):
    from yawtune.io import load_log

    log = load_log(_log_with_gaps(tmp_path), fix_gaps=True)
    d = log.data
    assert d["filter_mode"].iloc[18:22].tolist() == [0, 0, 0, 2]  # held, never 0.67 or 1.33
    assert d["truth_disturbed"].iloc[18:22].tolist() == [0, 0, 0, 1]
    assert d["t"].iloc[18:22].tolist() == pytest.approx([0.18, 0.19, 0.20, 0.21], abs=1e-12)
    notes = " ".join(log.meta["warnings"])
    assert "held the previous value in 2 cell(s)" in notes and "0.01 s step grid" in notes


def test_fix_gaps_refuses_a_time_gap_off_the_grid(tmp_path):
    from yawtune.errors import YawtuneError
    from yawtune.io import load_log

    with pytest.raises(YawtuneError, match=r"column 't' \(the time\) has a gap of 2 empty cell\(s\).*not 3 steps"):
        load_log(_log_with_gaps(tmp_path, jump=0.5), fix_gaps=True)


def test_tau_mag_has_a_lower_bound_that_params_validation_and_the_tuner_share(run):
    from yawtune.errors import YawtuneError
    from yawtune.filters.params import PARAMETERS, FilterParams
    from yawtune.tuning.space import VARIANT_RANGES, parse_space

    with pytest.raises(YawtuneError, match=r"tau_mag = 1e-09 is out of range: it must be a finite number ≥ 0.1 s"):
        FilterParams(blend="time_constant", tau_mag=1e-9)
    assert FilterParams(tau_mag=0.1).tau_mag == 0.1
    with pytest.raises(YawtuneError, match=r"tau_mag = 1e-09 is out of range"):
        parse_space(["variants=blend", "tau_mag=1e-9:10"])
    assert PARAMETERS["tau_mag"].ok(VARIANT_RANGES["tau_mag"].low)  # the tuner's own range lies inside
    code, out, err = run("params", "--json")
    row = next(r for r in json.loads(out)["parameters"] if r["name"] == "tau_mag")
    assert row["valid"] == "≥ 0.1"


def test_a_tau_mag_shorter_than_the_sample_time_is_refused(run, tmp_path):
    lines = ["t,gyro_z,mag_x,mag_y,mag_z"] + [f"{i / 5!r},1.0,0.202,-0.01,0.442" for i in range(100)]  # 5 Hz
    p = tmp_path / "slow.csv"
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    code, out, err = run("replay", p, "-f", "thesis", "--set", "blend=time_constant", "--set", "tau_mag=0.15")
    _one_line_error(code, err, "tau_mag = 0.15 s is shorter than the log's sample time 0.2 s")


@pytest.mark.parametrize("name", ["f.parquet", "f.h5"])
def test_emulate_refuses_a_binary_format_suffix(run, tmp_path, name):
    code, out, err = run("emulate", "static", "--duration", "2", "--out", tmp_path / name)
    _one_line_error(code, err, f"--out {tmp_path / name}", "give a .csv file name")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("option, value", [("--train-seeds", "-1"), ("--heldout-seeds", "4,-3")])
def test_a_negative_suite_seed_is_named_by_its_own_option(run, tmp_path, option, value):
    code, out, err = run("optimise", option, value, "--duration", "2", "--trials", "2", "--no-progress",
                         "--storage", f"sqlite:///{tmp_path}/s.db")
    _one_line_error(code, err, f"{option} -", "non-negative integer")
    assert "--seed " not in err and out == ""  # refused before the suite is announced


def test_two_reports_in_one_directory_keep_their_own_figures(tmp_path):
    from yawtune.report.build import FIGURES_OWNER, figures_dir

    e, q = tmp_path / "e.pdf", tmp_path / "q.pdf"
    assert figures_dir(e) == tmp_path / "figures"  # the first report there
    (tmp_path / "figures").mkdir()
    (tmp_path / "figures" / "00_title.png").write_bytes(b"e's")
    (tmp_path / "figures" / FIGURES_OWNER).write_text("e.pdf\n", encoding="utf-8")
    e.write_bytes(b"%PDF e")
    assert figures_dir(e) == tmp_path / "figures"  # written again: its own
    assert figures_dir(q) == tmp_path / "q.figures"  # another PDF beside it: not e's PNGs
    e.unlink()
    assert figures_dir(q) == tmp_path / "figures"  # e.pdf is gone: figures/ is free
