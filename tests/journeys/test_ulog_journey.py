"""The journey of a real PX4 flight log (../shared/data/ulog, the short one: the report is
the slow step) between commands: optimise → study export → replay --params → report --logs.
At each step the number is the previous step's, and the onboard estimator is named as the
reference, not as ground truth. (Both real files are optimised together, cross-validated,
in tests/io/test_ulog.py.)"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
ULOG_DIR = REPO.parent / "shared" / "data" / "ulog"
LOGS = [ULOG_DIR / "sample_logging_tagged_and_default_params.ulg"]

pytestmark = pytest.mark.slow


def _json(run, *args):
    code, out, err = run(*args)
    assert code == 0, (args, err)
    return json.loads(out)


def test_journey_of_the_real_ulog_files(run, tmp_path):
    if not all(p.is_file() for p in LOGS):
        pytest.skip(f"PX4 ULog files not found at {ULOG_DIR} (only present beside the project checkout)")
    storage = f"sqlite:///{tmp_path / 's.db'}"
    s = _json(run, "optimise", *LOGS, "--trials", "4", "--seed", "2", "--storage", storage, "--study", "px4",
              "--out", tmp_path / "optimise.toml", "--json")
    objective = s["objective"]
    assert objective == "rmse_abs"  # the onboard reference is scored like a full-orientation truth, for now
    best = s["best"]["values"][0]

    code, _, err = run("study", "export", "px4", "--storage", storage, "--out", tmp_path / "set.toml")
    assert code == 0, err
    per_log = []
    for log in LOGS:
        obj = _json(run, "replay", log, "-f", "thesis", "--params", tmp_path / "set.toml", "--json")
        assert obj["reference"]["label"].startswith("onboard estimator")
        (r,) = obj["results"]
        per_log.append(r["scores"][objective])
    assert float(np.mean(per_log)) == best  # the study's value, bit for bit

    # the report's log page replays with the default set (tab4): the numbers replay shows
    short = LOGS[0]
    obj = _json(run, "replay", short, "-f", "thesis", "-p", "tab4", "--json")
    (r,) = obj["results"]
    pdf = tmp_path / "r.pdf"
    code, _, err = run("report", "--quick", "--out", pdf, "--logs", short, "--params", tmp_path / "set.toml")
    assert code == 0, err
    from pypdf import PdfReader

    text = " ".join(" ".join((page.extract_text() or "").split()) for page in PdfReader(pdf).pages)
    expect = (f"thesis[tab4]: drift {r['scores']['drift']:.2f}°, rmse {r['scores']['rmse']:.2f}° "
              f"({obj['reference']['label']})")
    assert expect in text, expect
    assert "not ground truth" in obj["reference"]["label"]
