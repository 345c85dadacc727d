"""``yawtune benchmark logs``: the benchmark's rows and metric on any log with an orientation
truth, scored as replay scores it (one function, docs/logs.md §5)."""

from __future__ import annotations

import json

import pytest
from truth_logs import TURN, emulated, truth_quaternion, write_csv


@pytest.fixture(scope="module")
def turned(tmp_path_factory):
    d = tmp_path_factory.mktemp("bench_logs")
    log = emulated()
    return write_csv(log, d / "turned.csv", truth_quaternion(log, TURN))


def test_benchmark_logs_equals_replay_and_fits_80_columns(run, turned):
    from yawtune import load_log, replay
    from yawtune.filters.params import FilterParams

    code, out, err = run("benchmark", "logs", turned, "-f", "thesis[tab4]", "-f", "gyro", "--json")
    assert code == 0, err
    rows = {r["filter"]: r for r in json.loads(out)["trials"]}
    assert rows["thesis[tab4]"]["trial"] == "turned.csv"
    p = FilterParams.preset("tab4").replace(heading="absolute")  # the benchmark's rows start absolute
    got = {r.label: r.scores for r in replay(load_log(turned), filters=["thesis", "gyro"], params=p).runs}
    assert rows["thesis[tab4]"]["heading_rmse"] == got["thesis[tab4]"]["rmse_abs"]
    assert rows["thesis[tab4]"]["heading_offset"] == got["thesis[tab4]"]["heading_offset"]
    assert rows["gyro"]["heading_rmse"] == got["gyro"]["rmse_abs"]
    assert rows["thesis[tab4]"]["heading_rmse"] < 5.0  # the 130° turn of the truth's frame removed
    code, out, err = run("benchmark", "logs", turned, "-f", "thesis[tab4]", "-f", "gyro")
    assert code == 0, err
    assert max(map(len, out.splitlines())) <= 80, out
    assert "heading offset estimated per run" in " ".join(out.split())


@pytest.mark.slow  # a 3-trial study
def test_optimise_minimises_the_number_replay_shows(run, turned, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run("optimise", turned, "--trials", "3", "--seed", "1", "--storage", "s.db", "--study", "f",
                         "--json")
    assert code == 0, err
    summary = json.loads(out)
    best = summary["best"]["values"][0]
    code, out, err = run("replay", turned, "--params", tmp_path / "reports" / "f.toml", "-f", "thesis", "--json")
    assert code == 0, err
    (result,) = json.loads(out)["results"]
    assert result["scores"]["rmse_abs"] == pytest.approx(best, rel=1e-12)


@pytest.mark.slow
def test_benchmark_logs_on_broad_is_benchmark_broad(run, broad_dir):
    args = ("-f", "thesis[tab4]", "-f", "vqf", "--json")
    code, out, err = run("benchmark", "broad", broad_dir, *args)
    assert code == 0, err
    want = json.loads(out)["trials"]
    code, out, err = run("benchmark", "logs", broad_dir, *args)
    assert code == 0, err
    got = json.loads(out)["trials"]
    assert [{**r, "trial": r["trial"].rsplit(".", 1)[0]} for r in got] == want


def test_benchmark_logs_refuses_in_one_line(run, tmp_path):
    code, _, err = run("benchmark", "logs", tmp_path / "none.csv")
    assert code == 2 and "none.csv: no such file or directory" in err
    code, _, err = run("benchmark", "logs", "logs/static.csv")
    assert code == 2 and "give the truth as truth_qw … truth_qz" in " ".join(err.split())
    (tmp_path / "empty").mkdir()
    code, _, err = run("benchmark", "logs", tmp_path / "empty")
    assert code == 2 and "no logs" in err
