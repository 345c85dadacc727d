"""The output workspace: callers that replay many logs reuse one set of output
buffers. The values must be the same bit for bit as with fresh arrays, the buffers must
really be reused (and grown for a longer log), and a replay that keeps only its scores
must score exactly as one that keeps the outputs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from yawtune import load_log, replay
from yawtune.filters import run_filter
from yawtune.filters.params import FilterParams
from yawtune.filters.thesis import VARIANTS, Workspace, filter_steps, sensor_steps
from yawtune.replay import PreparedLog

REPO = Path(__file__).resolve().parents[1]


def _same(a: dict, b: dict) -> None:
    assert sorted(a) == sorted(b)
    for k in a:
        assert a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k]) and a[k].tobytes() == b[k].tobytes(), k


@pytest.fixture(scope="module")
def logs():
    return [PreparedLog(load_log(REPO / "logs" / f"{name}.csv")) for name in ("static_magnet", "rotations_magnet")]


@pytest.mark.parametrize("params", [FilterParams.preset("tab4"), FilterParams.preset("tab6").replace(guard=True),
                                    FilterParams.preset("tab5").replace(ref_criterion=True, sum_db="signed")],
                         ids=["tab4", "guard", "ref_criterion"])
def test_outputs_in_a_workspace_equal_fresh_ones_bit_for_bit(logs, params):
    ws = Workspace()
    for pl in logs:  # the second log is shorter: its outputs are views of the first one's buffers
        for variant in VARIANTS:
            steps = pl.steps(params.tilt)
            _same(filter_steps(steps, params, variant, workspace=ws), filter_steps(steps, params, variant))


def test_the_buffers_are_reused_and_grown_for_a_longer_log(logs):
    long, short = logs
    assert len(long) > len(short)
    p = FilterParams.preset("tab4")
    ws = Workspace()
    first = filter_steps(short.steps(p.tilt), p, workspace=ws)
    held = ws.nbytes
    again = filter_steps(short.steps(p.tilt), p, workspace=ws)
    assert ws.nbytes == held and all(np.shares_memory(first[k], again[k]) for k in first)
    longer = filter_steps(long.steps(p.tilt), p, workspace=ws)
    grown = ws.nbytes
    assert grown > held and len(longer["yaw"]) == len(long)
    back = filter_steps(short.steps(p.tilt), p, workspace=ws)
    assert ws.nbytes == grown
    assert all(np.shares_memory(longer[k], back[k]) for k in back)  # the longer buffers serve the shorter log
    _same(back, filter_steps(short.steps(p.tilt), p))


def test_sensor_steps_in_a_workspace_equal_fresh_ones(logs):
    ws = Workspace()
    for pl in logs:
        for tilt in ("corrected", "off"):
            args = (pl.t, pl.gyro, pl.mag, pl.roll, pl.pitch, pl.bias, pl.calibration, tilt)
            a, b = sensor_steps(*args, workspace=ws), sensor_steps(*args)
            for k in ("d_norm", "mag_heading", "d_yaw_gyro"):
                assert getattr(a, k).tobytes() == getattr(b, k).tobytes(), (tilt, k)
            assert np.shares_memory(a.d_norm, ws.take("d_norm", len(pl)))


def test_run_filter_with_a_workspace(logs):
    ws = Workspace()
    p = FilterParams.preset("tab4")
    for name in ("gyro", "concept1", "reject", "thesis", "dcm"):
        _same(run_filter(name, logs[0], p, workspace=ws), run_filter(name, logs[0], p))


@pytest.mark.parametrize("name", ["static_magnet", "quad_tools", "flight"])
def test_a_replay_that_keeps_only_its_scores_scores_the_same(name):
    log = load_log(REPO / "logs" / f"{name}.csv")
    full = replay(log, params=[FilterParams.preset("tab4"), FilterParams.preset("tab6")])
    ws = Workspace()
    lean = replay(log, params=[FilterParams.preset("tab4"), FilterParams.preset("tab6")], keep_outputs=False,
                  workspace=ws)
    assert lean.to_json() == full.to_json()
    assert [r.outputs for r in lean.runs] == [{}] * len(full.runs)
    assert all(r.outputs for r in full.runs)
    # every run wrote into the one set of buffers: about one run's outputs, not six
    one_run = sum(v.nbytes for v in full.runs[-1].outputs.values())
    assert one_run * 0.8 < ws.nbytes < one_run * 1.5


def test_a_workspace_with_kept_outputs_is_refused():
    log = load_log(REPO / "logs" / "static.csv")
    with pytest.raises(ValueError, match="keep_outputs=False"):
        replay(log, workspace=Workspace())
