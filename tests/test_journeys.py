"""The journeys between commands: optimise → study show → study export → replay
--params → params export --format c → report --study … --storage … → report --params, on an
emulated file, a BROAD file, a manifest and the emulated suite. At each step the numbers
must be the previous step's: one number for one set, whichever command shows it.

The report is the slow step (≈ 20 s each, quick): ``report --study`` runs for a
one-objective study on SQLite and a two-objective study on a journal file, ``report
--params`` for the BROAD set; the other journeys stop at the C header.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from test_tuning_objective import BROAD_02, _flight, _without, _write_broad_like

from yawtune.filters.params import FilterParams

REPO = Path(__file__).resolve().parents[1]


def _json(run, *args):
    code, out, err = run(*args)
    assert code == 0, (args, err)
    return json.loads(out)


def _replayed(run, log: Path, params: Path, objective: str) -> float:
    obj = _json(run, "replay", log, "-f", "thesis", "--params", params, "--json")
    (result,) = obj["results"]
    return result["scores"][objective]


def _pdf_text(path: Path) -> str:
    from pypdf import PdfReader

    return " ".join(" ".join((page.extract_text() or "").split()) for page in PdfReader(path).pages)


def _journey(run, tmp_path, train: list, *, storage: str, logs_args: list, objective: str,
             second: str | None = None, heldout: list | None = None) -> dict:
    """optimise → study show → study export → replay --params → params export: the numbers of
    each step checked against the previous step's. Returns what the report steps need."""
    name = "journey"
    extra = ["--second-objective", second] if second else []
    s = _json(run, "optimise", *logs_args, "--trials", "12", "--seed", "4", "--storage", storage, "--study", name,
              "--out", tmp_path / "optimise.toml", "--json", *extra)
    assert s["objective"] == objective
    best_value = s["best"]["values"][0]
    best_row = s["table"][0]
    assert best_row["name"] == "optimised" and best_row["train"] == best_value == s["best"]["train_check"]
    for preset in s["table"][1:]:  # the enqueued presets: the best set is no worse than any
        assert best_value <= preset["train"]

    shown = _json(run, "study", "show", name, "--storage", storage, "--json")
    assert shown["best"]["values"] == s["best"]["values"]
    assert shown["config"]["objective"] == objective

    code, out, err = run("study", "export", name, "--storage", storage, "--out", tmp_path / "set.toml")
    assert code == 0, err
    exported = FilterParams.from_toml(tmp_path / "set.toml")
    written = FilterParams.from_toml(tmp_path / "optimise.toml")
    rec = s["recommendation"]  # the tuned set, or the preset it does not beat on unseen logs
    if rec["set"] == "optimised":
        assert exported.replace(name="x") == written.replace(name="x")
    else:  # optimise wrote the preset; study export still writes the study's tuned set
        assert written.name == rec["set"] and written.to_dict() == rec["params"]
        assert "recommended the thesis preset" in (tmp_path / "set.toml").read_text()
    # replaying what optimise wrote shows its row of the table
    (written_row,) = [r for r in s["table"] if r["name"] == rec["set"]]
    assert float(np.mean([_replayed(run, log, tmp_path / "optimise.toml", objective) for log in train])) == \
        written_row["train"]
    assert exported.th_gyro == s["best"]["params"]["th_gyro"] and exported.mean_size == s["best"]["params"]["mean_size"]
    assert (exported.heading == "absolute") == (objective == "rmse_abs")

    # replay each training log with the exported set: the mean is the study's value, bit for bit
    per_log = [_replayed(run, log, tmp_path / "set.toml", objective) for log in train]
    assert float(np.mean(per_log)) == best_value
    if heldout:
        held = [_replayed(run, log, tmp_path / "set.toml", objective) for log in heldout]
        assert float(np.mean(held)) == best_row["heldout"]

    code, header, err = run("params", "export", tmp_path / "set.toml", "--format", "c")
    assert code == 0, err
    defines = dict(re.findall(r"#define\s+(\w+)\s+([-+0-9.eE]+)f?", header))
    th_gyro = next(float(v) for k, v in defines.items() if "GYRO" in k and "TH" in k)
    assert th_gyro == pytest.approx(exported.th_gyro, rel=1e-6)
    assert int(float(next(v for k, v in defines.items() if "MEAN" in k))) == exported.mean_size
    return {"name": name, "storage": storage, "value": best_value, "params": exported, "objective": objective}


def _report_shows(run, tmp_path, *args, expect: list[str]) -> None:
    pdf = tmp_path / "r.pdf"
    code, out, err = run("report", "--quick", "--out", pdf, *args)
    assert code == 0, err
    assert "UserWarning" not in err and "Traceback" not in err
    text = _pdf_text(pdf)
    for e in expect:
        assert e in text, e


def _shows_the_set(p: FilterParams) -> str:
    return f"optimised: {p.th_gyro:.4g}, {p.th_norm:.4g}, {p.th_diff:.4g}, {p.mean_size}"


@pytest.fixture
def flight_files(tmp_path):
    from yawtune.io.i8quatplay import write_i8quatplay

    flight = _flight()
    write_i8quatplay(flight, tmp_path / "flight.csv")
    return flight


def test_journey_of_an_emulated_file_on_sqlite(run, tmp_path, flight_files):
    from yawtune.tuning.suite import emulated_log
    from yawtune.io.i8quatplay import write_i8quatplay

    write_i8quatplay(emulated_log("rotations_magnet", 4, 40.0), tmp_path / "held.csv")
    log = tmp_path / "flight.csv"
    j = _journey(run, tmp_path, [log], storage=f"sqlite:///{tmp_path / 's.db'}", objective="rmse",
                 logs_args=[log, "--holdout", tmp_path / "held.csv"], heldout=[tmp_path / "held.csv"])
    _report_shows(run, tmp_path, "--study", j["name"], "--storage", j["storage"],
                  expect=[f"train rmse {j['value']:.6g} deg", _shows_the_set(j["params"])])


def _broad_journey(run, tmp_path, log: Path) -> dict:
    j = _journey(run, tmp_path, [log], storage=f"sqlite:///{tmp_path / 'b.db'}", objective="rmse_abs",
                 logs_args=[log])
    # benchmark broad scores the same set on the same trial with the same number
    d = tmp_path / "trials"
    d.mkdir()
    (d / log.name).symlink_to(log)
    bench = _json(run, "benchmark", "broad", d, "--params", tmp_path / "set.toml", "--json", "-f", "thesis")
    (score,) = [t for t in bench["trials"] if t["filter"] == f"thesis[{j['params'].name}]"]
    assert score["heading_rmse"] == pytest.approx(j["value"], rel=1e-12)
    return j


def test_journey_of_a_broad_shaped_file(run, tmp_path):
    _write_broad_like(_flight(), tmp_path / "01_undisturbed_like.hdf5")
    j = _broad_journey(run, tmp_path, tmp_path / "01_undisturbed_like.hdf5")
    _report_shows(run, tmp_path, "--params", tmp_path / "set.toml", expect=[_shows_the_set(j["params"])])


def test_journey_of_the_real_broad_trial(run, tmp_path):
    if not BROAD_02.exists():
        pytest.skip(f"no BROAD data at {BROAD_02.parent} (a clone without ../shared)")
    _broad_journey(run, tmp_path, BROAD_02)


def test_journey_of_a_manifest_on_a_journal_with_two_objectives(run, tmp_path, flight_files):
    from yawtune.calibration import Calibration
    from yawtune.io.i8quatplay import write_i8quatplay

    write_i8quatplay(_without(flight_files, "truth_yaw", "truth_pitch", "truth_roll", "truth_disturbed"),
                     tmp_path / "bare.csv", sidecar=False)
    Calibration(hard_iron=np.array([0.01, -0.02, 0.005])).write(tmp_path / "cal.toml")
    (tmp_path / "m.toml").write_text('[[log]]\npath = "flight.csv"\ncalibration = "cal.toml"\n\n'
                                     '[[log]]\npath = "bare.csv"\nclean = [[0, 12], [25, 40]]\n')
    storage = f"journal:{tmp_path / 'studies.log'}"
    s = _json(run, "optimise", "--manifest", tmp_path / "m.toml", "--trials", "12", "--seed", "4", "--storage",
              storage, "--study", "m", "--second-objective", "not_ready", "--json",
              "--out", tmp_path / "m.toml.best")
    best = s["best"]["values"][0]
    assert s["table"][0]["train"] == best and s["pareto_front"]
    shown = _json(run, "study", "show", "m", "--storage", storage, "--json")
    assert shown["best"]["values"] == s["best"]["values"] and shown["pareto_front"]
    code, _, err = run("study", "export", "m", "--storage", storage, "--out", tmp_path / "set.toml")
    assert code == 0, err
    # each manifest entry replayed with its own calibration and reference: the mean is the study's
    flight = _replayed_with(run, tmp_path / "flight.csv", tmp_path / "set.toml", "--calibration", tmp_path / "cal.toml")
    bare = _replayed_with(run, tmp_path / "bare.csv", tmp_path / "set.toml", "--reference", "mag",
                          "--clean", "0:12,25:40")
    assert float(np.mean([flight, bare])) == best
    p = FilterParams.from_toml(tmp_path / "set.toml")
    _report_shows(run, tmp_path, "--study", "m", "--storage", storage,
                  expect=[f"train rmse {best:.6g} deg", _shows_the_set(p), "Pareto"])


def _replayed_with(run, log: Path, params: Path, *args) -> float:
    obj = _json(run, "replay", log, "-f", "thesis", "--params", params, "--json", *args)
    return obj["results"][0]["scores"]["rmse"]


def test_journey_of_the_suite(run, tmp_path):
    suite = ["--suite", "thesis", "--scenario", "static_magnet", "--train-seeds", "1", "--heldout-seeds", "2",
             "--duration", "20"]
    for seed in (1, 2):
        code, _, err = run("emulate", "static_magnet", "--seed", seed, "--duration", "20", "--out",
                           tmp_path / f"seed{seed}.csv")
        assert code == 0, err
    _journey(run, tmp_path, [tmp_path / "seed1.csv"], storage=f"sqlite:///{tmp_path / 's.db'}", objective="rmse",
             logs_args=suite, heldout=[tmp_path / "seed2.csv"])


def test_report_storage_needs_a_study(run, tmp_path):
    code, out, err = run("report", "--storage", f"sqlite:///{tmp_path / 's.db'}", "--out", tmp_path / "r.pdf")
    assert code == 2 and err.count("\n") == 1 and "--study" in err


def test_a_study_that_contradicts_the_canonical_score_is_an_internal_error(run, tmp_path, flight_files,
                                                                           monkeypatch):
    from yawtune.tuning import objective

    real = objective.score_sets

    def shifted(*args, **kwargs):  # the canonical re-score 1e-6 off: the study minimised another function
        rows = real(*args, **kwargs)
        for r in rows:
            r["by_split"] = {k: v * (1 + 1e-6) for k, v in r["by_split"].items()}
        return rows

    monkeypatch.setattr(objective, "score_sets", shifted)  # what the result table calls
    code, out, err = run("optimise", tmp_path / "flight.csv", "--trials", "4", "--storage",  # (no stage lines:
                         f"sqlite:///{tmp_path / 's.db'}", "--study", "bad", "--out", tmp_path / "bad.toml",
                         "--no-progress")  # a loaded machine prints them, and stderr must be the one line)
    assert code == 1
    assert err.startswith("yawtune: internal error: study 'bad': its best rmse ") and err.count("\n") == 1
    assert "nothing was written" in err and not (tmp_path / "bad.toml").exists()
