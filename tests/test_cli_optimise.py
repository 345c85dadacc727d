"""`yawtune optimise` and `yawtune study …` as a person meets them: 80 columns,
one result file per study, a rerun command that can be pasted, `study export`."""

from __future__ import annotations

import shlex

import optuna
import pytest

from yawtune import tuning
from yawtune.filters.params import FilterParams

SMALL = ["--suite", "thesis", "--scenario", "static", "--scenario", "rotations", "--duration", "20"]


def _pasted_command(out: str, intro: str) -> list[str]:
    """The command printed after ``intro``, joined over its `` \\`` continuation lines as a
    shell would read it when pasted."""
    lines = out.splitlines()
    i = next(k for k, line in enumerate(lines) if line.startswith(intro))
    text = ""
    for line in lines[i + 1:]:
        if line.endswith(" \\"):
            text += line[:-2] + " "
            continue
        text += line
        break
    return shlex.split(text)


@pytest.fixture
def study(run, tmp_path, monkeypatch):
    """A 12-trial study made in ``tmp_path`` (the working directory) with the default --out."""
    monkeypatch.chdir(tmp_path)
    code, out, err = run("optimise", *SMALL, "--trials", "12", "--seed", "2", "--storage", "s.db",
                         "--study", "short")
    assert code == 0, err
    return out


def test_optimise_writes_reports_study_toml_and_says_where(study, tmp_path):
    out = " ".join(study.split())
    assert "wrote reports/short.toml; use it: yawtune replay LOG --params reports/short.toml" in out
    assert (tmp_path / "reports" / "short.toml").is_file()
    assert not (tmp_path / "reports" / "best_params.toml").exists()


def test_optimise_and_study_output_fit_80_columns(run, study):
    assert max(len(line) for line in study.splitlines()) <= 80, study
    for args in (("study", "list", "--storage", "s.db"), ("study", "show", "short", "--storage", "s.db")):
        code, out, err = run(*args)
        assert code == 0, err
        assert max(len(line) for line in out.splitlines()) <= 80, out


def test_the_extend_hint_is_a_complete_command_that_runs(run, study, tmp_path):
    words = _pasted_command(study, "to extend it to 24 trials:")
    assert words[0] == "yawtune" and "…" not in " ".join(words)
    assert words[-4:] == ["--study", "short", "--trials", "24"]
    code, out, err = run(*words[1:])  # as pasted (without the program name)
    assert code == 0, err
    assert "study short: 24 finished trials (12 this run)" in out


def test_rerun_command_keeps_the_options_and_replaces_study_and_trials():
    from yawtune.cli import _rerun_command

    argv = ["optimise", "a b.csv", "-n", "5", "--study=x", "--json", "--trials=7", "--seed", "3"]
    assert _rerun_command("x", 10, argv) == ["yawtune", "optimise", "a b.csv", "--seed", "3", "--study", "x",
                                             "--trials", "10"]


def test_study_export_writes_the_set_the_best_trial_holds(run, study, tmp_path):
    code, out, err = run("study", "export", "short", "--storage", "s.db", "--out", "exported.toml")
    assert code == 0, err
    exported = FilterParams.from_toml(tmp_path / "exported.toml")
    st = tuning.open_storage("s.db", create=False)
    try:
        best = optuna.load_study(study_name="short", storage=st).best_trial
    finally:
        tuning.close_storage(st)
    assert {k: getattr(exported, k) for k in best.params} == best.params
    assert exported.period == 10 and exported.name == "short"
    # the same set optimise wrote, value for value
    assert exported == FilterParams.from_toml(tmp_path / "reports" / "short.toml").replace(name="short")
    assert "use it: yawtune replay LOG --params exported.toml" in " ".join(out.split())


def test_study_export_keeps_the_fixed_settings_of_the_study(run, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = run("optimise", *SMALL, "--trials", "6", "--storage", "s.db", "--study", "fixed",
                       "--param", "th_norm=0.25", "--period", "5")
    assert code == 0, err
    code, _, err = run("study", "export", "fixed", "--storage", "s.db")
    assert code == 0, err
    p = FilterParams.from_toml(tmp_path / "reports" / "fixed.toml")
    assert (p.th_norm, p.period) == (0.25, 5)


def test_study_export_of_an_unknown_study_is_one_line(run, study):
    code, out, err = run("study", "export", "nope", "--storage", "s.db")
    assert code == 2 and out == ""
    assert err == "yawtune: error: no study 'nope' in s.db; it has short (see `yawtune study list`)\n"


def test_a_study_name_cannot_pick_the_folder_of_its_file():
    from yawtune.tuning.study import file_name

    assert file_name("../../etc/x") == "%2E.%2F..%2Fetc%2Fx" and file_name("thesis-rmse-1") == "thesis-rmse-1"


# ---- --cv and --aggregate ---------------------------------------------------------------------
def test_cv_below_two_folds_is_one_line_before_any_log_is_read(run):
    code, out, err = run("optimise", *SMALL, "--cv", "1", "--trials", "4")
    assert code == 2 and out == ""
    assert err == "yawtune: error: --cv 1: give at least 2 folds (K ≥ number of logs: leave one log out)\n"


def test_cv_with_one_training_log_is_one_line(run, tmp_path):
    code, out, err = run("optimise", "--suite", "thesis", "--scenario", "static", "--train-seeds", "1",
                         "--heldout-seeds", "2", "--duration", "5", "--cv", "3", "--trials", "4", "--storage",
                         tmp_path / "s.db", "--json")
    assert code == 2 and out == "" and err.count("\n") == 1
    assert err.startswith("yawtune: error: --cv 3: cross-validation needs at least 2 training logs")
    assert not (tmp_path / "s.db").exists()  # refused before the study was made


def test_an_unknown_aggregate_is_one_line(run):
    code, out, err = run("optimise", *SMALL, "--aggregate", "median")
    assert code == 2 and out == ""
    assert err == "yawtune: error: --aggregate 'median': choose mean, max, cvar\n"


def test_optimise_cv_fits_80_columns_and_says_the_verdict(run, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run("optimise", "--suite", "thesis", "--scenario", "static", "--scenario", "rotations",
                         "--duration", "10", "--train-seeds", "1,2", "--heldout-seeds", "101", "--trials", "8",
                         "--seed", "1", "--cv", "9", "--storage", "s.db", "--study", "c", "--no-progress")
    assert code == 0, err
    assert max(len(line) for line in out.splitlines()) <= 80, out
    text = " ".join(out.split())
    assert "cross-validation, 4 folds of whole logs (leave one log out), 8 trials each, aggregate mean" in text
    assert "cross-validated rmse: tuned " in text and "(n = 4 logs): use " in text
    toml = (tmp_path / "reports" / "c.toml").read_text()
    assert "[cross_validation]" in toml and toml.count("[[cross_validation.fold]]") == 4
    code, out, err = run("study", "export", "c", "--storage", "s.db", "--out", "tuned.toml")
    assert code == 0, err
    assert FilterParams.from_toml(tmp_path / "tuned.toml").th_gyro == tuning.best_params("c", "s.db").th_gyro
    preset = FilterParams.from_toml(tmp_path / "reports" / "c.toml").name
    assert ("optimise recommended the thesis preset" in out) == (preset != "optimised")
    code, out, err = run("study", "show", "c", "--storage", "s.db")
    assert code == 0, err
    assert "cross-validated rmse: tuned" in " ".join(out.split()) and "recommended: the" in out
