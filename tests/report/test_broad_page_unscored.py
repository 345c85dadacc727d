"""The report's BROAD page with a trial that has no movement samples: '–' cells, a caption
that says why, and the benchmark's warning for the user, instead of a page of 'nan'."""

from __future__ import annotations

import sys
from pathlib import Path

import h5py
import numpy as np

from yawtune.filters.params import FilterParams

REPO = Path(__file__).resolve().parents[2]


def test_a_trial_without_movement_samples_is_named_not_nan(tmp_path, monkeypatch):
    sys.path.insert(0, str(REPO / "tests"))
    from broad_synthetic import write_trial

    d = tmp_path / "b"
    d.mkdir()
    path = d / "01_undisturbed_still.hdf5"
    write_trial(path, 1)
    with h5py.File(path, "r+") as h:
        h["movement"][...] = np.zeros_like(h["movement"][...])
    from yawtune.report.evaluation import OptimisedSet
    from yawtune.report.pages import broad

    seen = {}
    monkeypatch.setattr(broad.F, "table_page", lambda title, header, rows, bold, cap, **kw: seen.update(
        rows=rows, cap=cap))
    warnings: list[str] = []
    opt = OptimisedSet(FilterParams.preset("tab4").replace(name="optimised"), "a test")
    broad.broad_page(d, opt, warnings=warnings)
    cells = [c for row in seen["rows"] for c in row[1:]]
    assert cells and set(cells) == {"–"} and "nan" not in seen["cap"]
    assert ("Not scored (– in the table, left out of the means): 01_undisturbed_still, no movement samples"
            in seen["cap"])
    assert warnings == [f"{path}: no movement samples (the benchmark scores the movement phase only), so nothing "
                        "is scored; the trial is left out of its group's means"]
