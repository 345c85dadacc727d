"""`yawtune benchmark broad` (kept apart from test_cli.py, which another branch restructures)."""

import json


def _one_trial(broad_dir, tmp_path):
    name = "02_undisturbed_slow_rotation_B.hdf5"
    (tmp_path / name).symlink_to(broad_dir / name)
    return tmp_path


def test_benchmark_json(run, broad_dir, tmp_path):
    code, out, err = run("benchmark", "broad", _one_trial(broad_dir, tmp_path), "-f", "vqf", "-f", "gyro", "--json")
    assert code == 0, err
    obj = json.loads(out)
    assert set(obj) == {"trials", "groups"}
    assert [t["filter"] for t in obj["trials"]] == ["vqf", "gyro"]  # in the order asked for
    assert set(obj["trials"][0]) == {"trial", "group", "filter", "heading_rmse", "inclination_rmse", "total_rmse"}
    assert obj["groups"][0] == {"group": "undisturbed", "filter": "vqf",
                                "heading_rmse": obj["trials"][0]["heading_rmse"]}
    assert abs(obj["trials"][0]["heading_rmse"] - 1.31) < 0.05


def test_benchmark_table_marks_the_best(run, broad_dir, tmp_path):
    code, out, err = run("benchmark", "broad", _one_trial(broad_dir, tmp_path), "-f", "thesis", "-f", "gyro")
    assert code == 0, err
    summary = out.split("\n\n")[0].splitlines()
    assert summary[0] == "BROAD: RMSE in deg, mean over each group's trials"
    assert summary[3].split()[:2] == ["undisturbed", "thesis[tab4]"] and summary[4].startswith("(1 trial) ")
    best = [line for line in summary if line.endswith(" best")]
    assert len(best) == 1 and "thesis[tab4]" in best[0]


def test_benchmark_params_add_a_row(run, broad_dir, tmp_path):
    p = tmp_path / "mine.toml"
    p.write_text('[filter]\nth_gyro = 0.5\nth_norm = 0.1\nth_diff = 0.5\n')
    (tmp_path / "t").mkdir()
    trials = _one_trial(broad_dir, tmp_path / "t")
    code, out, err = run("benchmark", "broad", trials, "-f", "thesis", "--params", p, "--json")
    assert code == 0, err
    assert [t["filter"] for t in json.loads(out)["trials"]] == ["thesis[tab4]", "thesis[tab6]", "thesis[mine]"]


def test_benchmark_bad_dir_is_one_line(run, tmp_path):
    for target, msg in ((tmp_path / "nope", "no such directory"), (tmp_path, "no BROAD trials")):
        code, out, err = run("benchmark", "broad", target)
        assert code == 2 and out == ""
        assert err.startswith("yawtune: error: ") and msg in err and err.count("\n") == 1


def test_benchmark_tables_fit_80_columns(run, broad_dir, tmp_path):
    code, out, err = run("benchmark", "broad", _one_trial(broad_dir, tmp_path), "-f", "thesis", "-f", "gyro",
                         "-f", "vqf")
    assert code == 0, err
    assert max(len(line) for line in out.splitlines()) <= 80, out


def _synthetic(tmp_path, count):
    from broad_synthetic import write_trials

    return write_trials(tmp_path / f"broad{count}", count)


def _rows(out: str, heading: str) -> list[str]:
    """The lines of the per-trial table under ``heading`` (up to the next blank line or footnote)."""
    lines = out.splitlines()
    start = lines.index(heading) + 4  # heading, two header lines, rule
    end = next(k for k in range(start, len(lines)) if not lines[k] or lines[k].startswith("metric:"))
    return lines[start:end]


def test_benchmark_39_trials_fit_80_columns_whole(run, tmp_path):
    """BROAD's size (23 + 16 trials) at 80 columns: a summary of every filter and group, then
    one row per trial with every filter's heading RMSE, no label cut."""
    code, out, err = run("benchmark", "broad", _synthetic(tmp_path, 39), "--json")
    assert code == 0, err
    scores = {(t["trial"], t["filter"]): t["heading_rmse"] for t in json.loads(out)["trials"]}
    code, out, err = run("benchmark", "broad", _synthetic(tmp_path, 39))
    assert code == 0, err
    assert max(len(line) for line in out.splitlines()) <= 80, out
    filters = ["thesis[tab4]", "thesis[tab6]", "gyro", "dcm", "vqf", "fusion", "madgwick"]
    summary = out.split("\n\nundisturbed: ")[0]
    for f in filters:  # each filter row twice: once per group
        assert sum(f in line.split() for line in summary.splitlines()) == 2, f
    assert "undisturbed" in summary and "(23 trials)" in summary and "(16 trials)" in summary
    for group, first, count in (("undisturbed", 1, 23), ("magnetic disturbance", 24, 16)):
        rows = _rows(out, f"{group}: heading RMSE per trial ({count}), deg")
        assert [r.split()[0] for r in rows] == [f"{k:02d}" for k in range(first, first + count)]
        for row in rows:
            number, *cells = row.split()
            trial = next(tr for tr, _ in scores if tr.startswith(number + "_"))
            assert [float(c) for c in cells[:7]] == [round(scores[trial, f], 2) for f in filters]
            assert " ".join(cells[7:]) == trial.split("_", 2)[2].replace("_", " ")  # the name, whole


def test_benchmark_filters_that_do_not_fit_go_on_to_a_second_table(run, tmp_path):
    p = tmp_path / "tuned_on_all_suites_of_2026.toml"
    p.write_text('[filter]\nth_gyro = 0.5\nth_norm = 0.1\nth_diff = 0.5\n')
    code, out, err = run("benchmark", "broad", _synthetic(tmp_path, 2), "--params", p)
    assert code == 0, err
    assert max(len(line) for line in out.splitlines()) <= 80, out
    assert "[tuned_on_all_suites_of_2026]" in out and "thesis[tuned_on_all_suites_of_2026]" in out
    trial_headers = [line.split() for line in out.splitlines() if line.startswith("trial ")]
    # two groups, each split in two tables that together hold every filter once
    assert len(trial_headers) == 4
    assert trial_headers[0][-1] == "vqf" and trial_headers[1][1:] == ["fusion", "madgwick"]


def test_benchmark_wide_keeps_a_column_per_trial(run, tmp_path):
    code, out, err = run("benchmark", "broad", _synthetic(tmp_path, 7), "-f", "gyro", "--wide")
    assert code == 0, err
    assert "undisturbed (4 trials): RMSE in deg" in out and "magnetic disturbance (3 trials): RMSE in deg" in out
    header = next(line for line in out.splitlines() if "01" in line and "┃" in line)
    assert [c.strip() for c in header.split("┃")[2:6]] == ["01", "02", "03", "04"]
