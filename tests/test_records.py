"""Typed results: attributes, read-only ["key"], and to_json() in today's JSON form."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np
import pytest

from yawtune.calibration import Calibration, CalibrationResult, calibrate
from yawtune.errors import YawtuneError
from yawtune.records import Record, finite_or_none, plain
from yawtune.tilt import body_field
from yawtune.tuning import OptimiseResult, StudyDetail


@dataclass(frozen=True)
class _Point(Record):
    x: float
    note: str | None = None
    _omit_if_none = ("note",)


def test_record_json_order_omission_and_item_access():
    p = _Point(math.nan)
    assert p.to_json() == {"x": None}
    assert _Point(1.0, "n").to_json() == {"x": 1.0, "note": "n"}
    assert p["x"] is p.x and p.get("note") is None and p.get("nope", 7) == 7
    with pytest.raises(KeyError):
        p["nope"]
    assert plain({"a": (1, [_Point(2.0)]), "b": math.inf}) == {"a": [1, [{"x": 2.0}]], "b": None}


def _summary(best: bool, second: bool = False) -> dict:
    d = {"study": "s", "storage": "reports/yawtune.db", "filter": "thesis", "objective": "rmse",
         "second_objective": "lag" if second else None, "unit": "deg",
         "trials": {"finished": 1 if best else 0, "failed": 0, "running": 0, "target": 5, "before": 0,
                    "this_run": 1 if best else 0},
         "suite": None, "space": {"search": {}, "fixed": {}}, "train_logs": [], "heldout_logs": []}
    row = {"name": "tab4", "params": {"th_gyro": 0.5}, "train": 1.5, "heldout": None, "gap": None,
           "by_split": {"train": 1.5}, "per_log": []}
    if not best:
        d.update(best=None, table=[row])
    else:
        d.update(best={"trial": 0, "values": [1.25] + ([0.1] if second else []), "params": {"th_gyro": 0.4},
                       "train_check": 1.25},
                 table=[{**row, "name": "optimised", **({"second_by_split": {"train": 0.1}} if second else {})}, row],
                 heldout_gain=None)
        if second:
            d["pareto_front"] = [{"trial": 0, "values": [1.25, 0.1], "params": {"th_gyro": 0.4}}]
        d.update(importances="needs at least 4 finished trials, the study has 1", params_file="best.toml")
    d.update(elapsed_s=0.5, workers=1, sampler="tpe", seed=None, trials_per_s=2.0, interrupted=False,
             aggregate="mean")
    return d


@pytest.mark.parametrize("best, second", [(False, False), (True, False), (True, True)])
def test_optimise_result_gives_back_the_summary_it_was_built_from(best, second):
    d = _summary(best, second)
    r = OptimiseResult.from_dict(d)
    assert json.dumps(r.to_json()) == json.dumps(d)  # same keys in the same order
    assert r.trials.target == 5 and r.table[-1].name == "tab4" and r["trials"]["target"] == 5
    assert (r.best is None) is (not best)


def test_study_detail_round_trip():
    d = {"study": "s", "storage": "x.db", "config": {}, "directions": ["minimize"], "counts": {"complete": 1},
         "best": {"trial": 0, "values": [1.0], "params": {"a": 1}},
         "top": [{"trial": 0, "values": [1.0], "params": {"a": 1}}], "importances": "n/a"}
    r = StudyDetail.from_dict(d)
    assert json.dumps(r.to_json()) == json.dumps(d) and r.top[0].params == {"a": 1}


def _sphere(n=4000, hard=(0.05, -0.02, 0.01), seed=0):
    rng = np.random.default_rng(seed)
    yaw, pitch, roll = rng.uniform(-180, 180, n), rng.uniform(-80, 80, n), rng.uniform(-180, 180, n)
    return body_field(yaw, pitch, roll, (0.2, 0.0, 0.44)) + np.asarray(hard)


def test_calibration_result_choose_write_and_json(tmp_path):
    # a tumble of random orientations is never still: the bias is given
    res = calibrate(_sphere(), np.zeros((4000, 3)) + [0.1, 0.2, 0.3], source="rot.csv", rate=100.0,
                    gyro_bias=[0.1, 0.2, 0.3])
    assert isinstance(res, CalibrationResult) and res.ellipsoid is not None
    np.testing.assert_allclose(res.choose("ellipsoid").hard_iron, [0.05, -0.02, 0.01], atol=1e-6)
    out = res.choose("minmax").write(tmp_path / "c" / "cal.toml", comment="from rot.csv (minmax)")
    text = out.read_text(encoding="utf-8")
    assert text.startswith("# from rot.csv (minmax)\n[calibration]\n")
    np.testing.assert_allclose(Calibration.from_toml(out).hard_iron, res.minmax.hard_iron)
    j = res.to_json(written=out)
    assert list(j) == ["log", "gyro_bias", "gyro_bias_from", "minmax", "thesis_glg14_half_range", "ellipsoid",
                       "ellipsoid_error", "spread", "written"]
    assert j["log"] == "rot.csv" and j["written"] == str(out) and j["gyro_bias"] == pytest.approx([0.1, 0.2, 0.3])
    with pytest.raises(YawtuneError) as info:
        res.choose("bogus")
    assert info.value.param == "method"


def test_calibration_result_refuses_the_ellipsoid_of_a_flat_log():
    flat = body_field(np.linspace(0, 720, 2000), np.zeros(2000), np.zeros(2000), (0.2, 0.0, 0.44))
    res = calibrate(flat, source="flat.csv")
    assert res.ellipsoid is None and res.choose("minmax") is res.minmax
    with pytest.raises(YawtuneError) as info:
        res.choose("ellipsoid")
    assert str(info.value).startswith("flat.csv: ") and str(info.value).endswith(
        "; use method minmax for a log without full rotations")


def test_finite_or_none_is_the_one_nan_to_none():
    """records.finite_or_none: what every JSON writer (plain, tuning.finite, the benchmark's
    rows, the manifest's numbers, the drift rate) turns a non-finite number into."""
    from yawtune.tuning import finite

    assert finite_or_none(1.5) == 1.5 and finite_or_none(np.float64(-2.0)) == -2.0
    assert finite_or_none(math.nan) is None and finite_or_none(-math.inf) is None
    nested = {"a": [1.0, math.nan, (math.inf, 2)], "b": "x"}
    assert finite(nested) == plain(nested) == {"a": [1.0, None, [None, 2]], "b": "x"}
