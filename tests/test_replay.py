import json

import numpy as np
import pandas as pd
import pytest

from yawtune import FilterParams, load_log, replay
from yawtune.errors import YawtuneError
from yawtune.io.i8quatplay import write_i8quatplay
from yawtune.log import log_from_arrays
from yawtune.replay import PreparedLog, default_params, write_replay
from yawtune.tilt import body_field

FIELD = (0.202, 0.0, 0.442)


def drifting_log(seed=0, duration=120.0, bias_drift=0.02, magnet=None):
    """Turns by hand with a gyro whose bias walks away after calibration."""
    rng = np.random.default_rng(seed)
    n = int(duration * 100)
    t = np.arange(n) * 0.01
    rate = np.where((t > 30) & (t < 40), 9.0, 0.0) - np.where((t > 70) & (t < 75), 18.0, 0.0)
    yaw = 20.0 + np.cumsum(rate) * 0.01
    field = np.broadcast_to(FIELD, (n, 3)).copy()
    disturbed = np.zeros(n)
    if magnet is not None:
        a, b = magnet
        on = (t >= a) & (t < b)
        field[on] += [0.3, 0.2, -0.1]
        disturbed[on] = 1
    mag = body_field(yaw, 0.0, 0.0, field) + rng.normal(0, 0.003, (n, 3))
    gyro = rng.normal(0, 0.05, (n, 3))
    gyro[:, 2] += rate + np.where(t > 20, bias_drift * 60.0 / 60.0, 0.0)  # deg/s bias after the calibration phase
    return log_from_arrays(t=t, gyro_x=gyro[:, 0], gyro_y=gyro[:, 1], gyro_z=gyro[:, 2], mag_x=mag[:, 0],
                           mag_y=mag[:, 1], mag_z=mag[:, 2], truth_yaw=yaw, truth_disturbed=disturbed)


def test_thesis_filter_removes_gyro_drift():
    r = replay(drifting_log(), ["gyro", "thesis"], FilterParams.preset("tab4"))
    gyro, thesis = r.runs
    # 0.02 deg/s for 100 s: the gyro drifts ≈ 2°; the filter follows the magnetometer
    # except through the turns (gyro only, ≈ 25 s with the wait for the mean filter),
    # whose drift stays in the offset
    assert gyro.scores["drift"] == pytest.approx(2.0, abs=0.3)
    assert abs(thesis.scores["drift"]) < 0.6
    assert thesis.scores["rmse"] < gyro.scores["rmse"] / 3
    assert r.reference.kind == "truth"


def test_compensation_beats_rejection_under_a_permanent_disturbance():
    log = drifting_log(magnet=(50.0, 120.0), bias_drift=0.0)
    r = replay(log, ["reject", "thesis"], FilterParams.preset("tab4"))
    rej, th = r.runs
    # the magnet stays: rejection follows the disturbed field once the test passes again,
    # compensation keeps the offset
    assert abs(th.scores["drift"]) < 1.0
    assert abs(rej.scores["drift"]) > 5.0
    assert th.scores["recall"] == 1.0 and th.scores["detections"] >= 1


def test_parameter_sets_side_by_side_and_json(tmp_path):
    log = drifting_log()
    r = replay(log, ["gyro", "thesis"], [FilterParams.preset("tab4"), FilterParams.preset("tab6")])
    assert [run.label for run in r.runs] == ["gyro", "thesis[tab4]", "thesis[tab6]"]
    obj = json.loads(json.dumps(r.to_json(), allow_nan=False))
    assert obj["reference"]["kind"] == "truth"
    assert obj["results"][1]["params"]["th_diff"] == 0.2
    assert set(obj["results"][2]["scores"]) >= {"drift", "drift_rate", "rmse", "max_abs", "rmse_abs"}
    with pytest.raises(YawtuneError, match="distinct names"):
        replay(log, ["thesis"], [FilterParams.preset("tab4"), FilterParams.preset("tab4")])


def test_sidecar_firmware_parameters_are_the_default(tmp_path):
    log = drifting_log()
    fw = FilterParams.preset("tab5").replace(mean_size=50)
    log.meta["firmware_params"] = fw.to_dict()
    log.meta["calibration"] = {"gyro_bias": [0.0, 0.0, 0.0], "hard_iron": [0.0, 0.0, 0.0]}
    path = write_i8quatplay(log, tmp_path / "fw.csv")
    back = load_log(path)
    p = default_params(back)
    assert p.name == "firmware" and p.mean_size == 50 and p.th_diff == 1.5
    assert np.array_equal(back.calibration().gyro_bias, [0.0, 0.0, 0.0])
    assert default_params(drifting_log()).name == "tab4"


def test_prepared_log_caches_sensor_steps():
    p = PreparedLog(drifting_log(duration=10))
    assert p.steps("corrected") is p.steps("corrected")
    assert p.steps("thesis") is not p.steps("corrected")


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_write_replay(tmp_path, suffix):
    log = drifting_log(duration=10)
    r = replay(log, ["gyro", "thesis"])
    path = write_replay(r, tmp_path / f"out{suffix}")
    frame = pd.read_parquet(path) if suffix == ".parquet" else pd.read_csv(path)
    assert len(frame) == len(log)
    names = " ".join(frame.columns)
    assert "thesis[tab4].yaw" in names and "gyro_z" in names and "thesis[tab4].failed" in names
    if suffix == ".csv":
        assert "thesis[tab4].yaw [deg]" in frame.columns
    col = [c for c in frame.columns if c.startswith("thesis[tab4].yaw")][0]
    assert np.allclose(frame[col].to_numpy(), r.runs[1].outputs["yaw"])


def test_mag_reference_without_truth_is_labelled():
    log = drifting_log()
    log = log_from_arrays(**{c: log.array(c) for c in log.columns if not c.startswith("truth")})
    r = replay(log, ["thesis"])
    assert r.reference.kind == "mag" and not r.reference.validated
    assert r.runs[0].scores["reference"] == "mag"
