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
    assert "undisturbed (1 trial): RMSE in deg" in out
    best = [line for line in out.splitlines() if "best" in line and "│" in line]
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
