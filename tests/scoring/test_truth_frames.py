"""An orientation truth in a frame not aligned with north (docs/logs.md §5): its heading
offset is estimated per run and removed from rmse_abs; the relative scores do not change."""

from __future__ import annotations

import numpy as np
import pytest
from truth_logs import TURN, emulated, truth_quaternion, write_csv


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("frames")
    log = emulated()
    return {"log": log, "dir": d,
            "turned": write_csv(log, d / "turned.csv", truth_quaternion(log, TURN)),
            "own": write_csv(log, d / "own.csv", truth_quaternion(log))}


def _scores(path, **kw):
    from yawtune import load_log, replay

    result = replay(load_log(path, **kw), filters=["gyro", "thesis"])
    return result.reference, {r.label: r.scores for r in result.runs}


def test_a_turned_truth_frame_scores_as_the_emulators_own_once_the_offset_is_removed(logs):
    ref, turned = _scores(logs["turned"])
    assert ref.kind == "truth" and ref.wrap_abs and ref.find_offset
    _, own = _scores(logs["own"])  # the same truth in north's frame, its (small) offset estimated too
    for label, s in turned.items():
        o = own[label]
        for key in ("drift", "rmse", "max_abs", "rmse_abs"):
            assert s[key] == pytest.approx(o[key], abs=1e-6), (label, key)
        # the truth turned by +TURN: the error, and so its offset, by −TURN
        turn = (o["heading_offset"] - s["heading_offset"] + 180.0) % 360.0 - 180.0
        assert turn == pytest.approx(TURN, abs=1e-6), label
    # without the offset removed, the turned frame's absolute error is the turn itself
    from yawtune import replay

    north = {r.label: r.scores for r in replay(logs["log"], filters=["gyro", "thesis"]).runs}
    assert north["thesis[firmware]"]["rmse_abs"] > 100.0  # a relative heading against north
    assert turned["thesis[firmware]"]["rmse_abs"] < 1.0
    # the earth-frame error of the quaternion truth is the Euler truth's within a few 1e-4 deg at this tilt
    assert own["thesis[firmware]"]["rmse"] == pytest.approx(north["thesis[firmware]"]["rmse"], abs=1e-3)


def test_a_truth_declared_north_keeps_its_absolute_error(logs, tmp_path):
    (tmp_path / "north.toml").write_text('[options]\ntruth_frame = "north"\n')
    ref, s = _scores(logs["turned"], mapping=tmp_path / "north.toml")
    assert not ref.find_offset and "heading_offset" not in s["thesis[firmware]"]
    _, own = _scores(logs["own"], mapping=tmp_path / "north.toml")
    # north's frame: the absolute error against the turned frame is off by the turn
    assert own["gyro"]["rmse_abs"] != pytest.approx(s["gyro"]["rmse_abs"], abs=1.0)


def test_scalar_last_columns_read_through_the_mapping(logs, tmp_path):
    log = logs["log"]
    path = write_csv(log, tmp_path / "xyzw.csv", truth_quaternion(log, TURN), order="xyzw",
                     names={f"truth_q{c}": f"q{c}" for c in "wxyz"})
    (tmp_path / "m.toml").write_text('[options]\nquaternion = "xyzw"\n[columns]\n'
                                     + "".join(f'q{c} = "truth_q{c}"\n' for c in "wxyz"))
    _, got = _scores(path, mapping=tmp_path / "m.toml")
    _, want = _scores(logs["turned"])
    assert got == want


def _orientation_log(path, truth: str, pitch: float, attitude: bool = False):
    """A sensor held at ``pitch`` deg, turned to and fro about the vertical, its truth as a
    quaternion or as complete Euler angles; with ``attitude`` roll/pitch columns (the thesis
    path), else none (the 6D path). Its sidecar gives the gyro bias (0): the motion starts at once."""
    from scipy.spatial.transform import Rotation

    rate, n = 100.0, 3000
    t = np.arange(n) / rate
    yaw = 40.0 * np.sin(2 * np.pi * t / 15.0) + 20.0
    r = Rotation.from_euler("ZYX", np.column_stack([yaw, np.full(n, pitch), 5.0 * np.sin(t)]), degrees=True)
    gyr = np.degrees((r[:-1].inv() * r[1:]).as_rotvec()) * rate
    gyr = np.vstack([gyr, gyr[-1:]])
    acc = r.inv().apply([0.0, 0.0, -1.0])
    mag = r.inv().apply([0.2, 0.0, 0.4])
    cols = {"t": t, **{f"gyro_{a}": gyr[:, j] for j, a in enumerate("xyz")},
            **{f"mag_{a}": mag[:, j] for j, a in enumerate("xyz")},
            **{f"acc_{a}": acc[:, j] for j, a in enumerate("xyz")}}
    if attitude:
        cols.update(roll=5.0 * np.sin(t), pitch=np.full(n, pitch))
    if truth == "quaternion":
        q = r.as_quat()[:, [3, 0, 1, 2]]
        cols.update({f"truth_q{c}": q[:, j] for j, c in enumerate("wxyz")})
    else:
        e = r.as_euler("ZYX", degrees=True)
        cols.update(truth_yaw=e[:, 0], truth_pitch=e[:, 1], truth_roll=e[:, 2])
    rows = np.column_stack(list(cols.values()))
    path.write_text(",".join(cols) + "\n" + "\n".join(",".join(repr(float(v)) for v in row) for row in rows) + "\n")
    path.with_suffix(".yawtune.json").write_text('{"format": "yawtune-sidecar", '
                                                 '"calibration": {"gyro_bias": [0.0, 0.0, 0.0]}}')
    return path


@pytest.mark.parametrize("attitude", (False, True), ids=("6d", "thesis_path"))
@pytest.mark.parametrize("pitch", (80.0, -80.0))
def test_a_complete_euler_truth_at_80_deg_pitch_scores_as_its_quaternion(tmp_path, pitch, attitude):
    ref, q = _scores(_orientation_log(tmp_path / "q.csv", "quaternion", pitch, attitude))
    assert ref.frame == ("euler" if attitude else "6d") and ref.wrap_abs
    _, e = _scores(_orientation_log(tmp_path / "e.csv", "euler", pitch, attitude))
    for label, s in q.items():
        for key in ("drift", "rmse", "rmse_abs", "heading_offset"):
            assert e[label][key] == pytest.approx(s[key], abs=1e-6), (label, key)
        assert s["rmse_abs"] < 1.0, label  # not hundreds of degrees


@pytest.mark.parametrize(("column", "value", "says"), [
    ("truth_qw", 0.0, "truth_qw is zero throughout"),
    ("truth_qy", float("nan"), "truth_qy is NaN throughout"),
    ("truth_qx", 3.0, "has length"),
])
def test_a_bad_truth_quaternion_is_one_line_naming_file_and_column(run, logs, tmp_path, column, value, says):
    import pandas as pd

    frame = pd.read_csv(logs["turned"])
    frame[column] = value
    path = tmp_path / "bad.csv"
    frame.to_csv(path, index=False)
    code, out, err = run("replay", path)
    assert code == 2 and len(err.strip().splitlines()) <= 2, err
    assert str(path) in " ".join(err.split()) and says in " ".join(err.split()), err


def test_the_mapping_options_are_checked(run, logs, tmp_path):
    for text, says in (('quaternion = "zyxw"', "quaternion must be"), ('truth_frame = "east"', "truth_frame must be")):
        (tmp_path / "m.toml").write_text(f"[options]\n{text}\n")
        code, _, err = run("replay", logs["turned"], "--mapping", tmp_path / "m.toml")
        assert code == 2 and says in err, err


def test_a_reference_kind_in_the_meta_names_the_truth(logs):
    """A log whose truth is an onboard estimator (a ULog) says so wherever the reference is named."""
    from yawtune import load_log
    from yawtune.replay import PreparedLog

    log = load_log(logs["turned"])
    log.meta.update(reference_kind="onboard estimator", truth_frame=None)
    ref = PreparedLog(log).reference()
    assert ref.label == "truth: onboard estimator (earth-frame heading)" and ref.find_offset
