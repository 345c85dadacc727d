"""`yawtune optimise --manifest flights.toml`: the logs of a manifest,
each with its own split, reference and calibration, chosen by tuning.training_set."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from yawtune import tuning
from yawtune.errors import YawtuneError

REPO = Path(__file__).resolve().parents[1]
LOGS = REPO / "logs"

MANIFEST = '''
[[log]]
path = "flights/static.csv"
label = "hall"

[[log]]
path = "flights/rotations.csv"
split = "held-out"
'''


@pytest.fixture
def flights(tmp_path) -> Path:
    """A manifest of two emulated logs of logs/ (CSV + sidecar): one train, one held-out."""
    (tmp_path / "flights").mkdir()
    for name in ("static", "rotations"):
        for ext in (".csv", ".yawtune.json"):
            shutil.copy(LOGS / f"{name}{ext}", tmp_path / "flights" / f"{name}{ext}")
    p = tmp_path / "flights.toml"
    p.write_text(MANIFEST, encoding="utf-8")
    return p


def test_training_set_of_a_manifest(flights):
    data = tuning.training_set(manifest=flights)
    assert [tl.label for tl in data.train] == ["hall"] and [tl.label for tl in data.heldout] == ["rotations"]
    assert data.train[0].reference.kind == "truth" and data.heldout[0].split == tuning.SPLIT_HELDOUT
    assert [tl.fingerprint() for tl in data.source()] == [tl.fingerprint() for tl in data.train]


def test_a_manifest_entry_gives_its_log_clean_windows_checkpoints_and_calibration(tmp_path, flights):
    cal = tmp_path / "cal.toml"
    cal.write_text("[calibration]\nhard_iron = [0.01, -0.02, 0.03]\n", encoding="utf-8")
    text = MANIFEST.replace('label = "hall"', 'label = "hall"\ncalibration = "cal.toml"')
    flights.write_text(text, encoding="utf-8")
    data = tuning.training_set(manifest=flights)
    hall = data.train[0]
    assert hall.reference.kind == "truth"
    assert list(hall.prepared.calibration.hard_iron) == [0.01, -0.02, 0.03]
    # checkpoints on a log that has truth would be ignored: refused, naming the entry
    flights.write_text(text.replace('label = "hall"', 'label = "hall"\ncheckpoints = [[20, 0]]'), encoding="utf-8")
    with pytest.raises(YawtuneError,
                       match=r"flights\.toml: log 1 \(hall\): .*checkpoints .* would be ignored"):
        tuning.training_set(manifest=flights)


def test_optimise_on_a_manifest_reports_both_splits(run, flights, tmp_path, monkeypatch):
    args = ["optimise", "--manifest", flights, "--trials", "8", "--seed", "1", "--storage",
            f"journal:{tmp_path / 's.log'}", "--study", "flights", "--out", tmp_path / "best.toml"]
    code, out, err = run(*args, "--json")
    assert code == 0, err
    s = json.loads(out)
    assert [t["label"] for t in s["train_logs"]] == ["hall"]
    assert [t["label"] for t in s["heldout_logs"]] == ["rotations"]
    best = s["table"][0]
    assert best["name"] == "optimised" and best["train"] is not None and best["heldout"] is not None
    assert {r["split"] for r in best["per_log"]} == {"train", "held-out"}
    monkeypatch.chdir(tmp_path)  # short relative paths: a path longer than 80 columns keeps its own line
    code, out, err = run("optimise", "--manifest", "flights.toml", "--trials", "10", "--storage", "journal:s.log",
                         "--study", "flights", "--out", "best.toml")
    assert code == 0, err
    assert "1 training and 1 held-out logs" in " ".join(out.split())
    assert max(len(line) for line in out.splitlines()) <= 80


@pytest.mark.parametrize("entry, extra, message", [
    ('[[log]]\npath = "flights/static.csv"\nsplit = "test"\n', [],
     "flights.toml: log 1 (flights/static.csv): split 'test': choose train or held-out"),
    ('[[log]]\npath = "flights/none.csv"\n', [], "flights.toml: log 1 (flights/none.csv): no such log file"),
    ('[[log]]\npath = "flights/static.csv"\nclean = [[5, 1]]\n', [], "the end must be after the start"),
    ('[[log]]\npath = "flights/static.csv"\n', ["--clean", "0:5"],
     "--clean does not go with --manifest: each [[log]] table gives its own clean"),
    ('[[log]]\npath = "flights/static.csv"\n', [str(LOGS / "static.csv")], "LOGS does not go with --manifest"),
    ('[[log]]\npath = "flights/notruth.csv"\n', [],
     "log 1 (notruth): the log has no ground truth (truth_yaw); give its [[log]] table clean = "),
])
def test_a_bad_manifest_entry_is_one_line_through_the_cli(run, flights, tmp_path, entry, extra, message):
    (tmp_path / "flights" / "notruth.csv").write_text(
        "t,gyro_z,mag_x,mag_y,mag_z\n" + "".join(f"{i / 100},0,0.2,0,0.44\n" for i in range(300)))
    flights.write_text(entry, encoding="utf-8")
    code, out, err = run("optimise", "--manifest", flights, *extra, "--trials", "2",
                         "--storage", f"journal:{tmp_path / 's.log'}")
    assert code == 2 and out == "", (out, err)
    assert err.startswith("yawtune: error: ") and err.count("\n") == 1, err
    assert message in err, err
    assert not (tmp_path / "s.log").exists()  # refused before any study is made
