"""The BROAD benchmark: its metric on hand-made quaternions, and the VQF anchor figures."""

import json

import numpy as np
import pytest

from yawtune.attitude import quat_about_z, quat_from_euler, quat_mul
from yawtune.benchmark import (GROUP_DISTURBED, GROUP_UNDISTURBED, BenchmarkResult, GroupScore, TrialScore,
                               benchmark_broad, broad_trials, orientation_errors, rmse, score_trial, select_rows,
                               trial_group)
from yawtune.errors import YawtuneError


def about_x(deg):
    h = np.radians(np.asarray(deg, dtype=float)) / 2
    return np.stack([np.cos(h), np.sin(h), 0 * h, 0 * h], axis=-1)


def test_metric_separates_heading_and_inclination():
    q_true = quat_from_euler(np.array([40.0, -120.0]), np.array([30.0, 70.0]), np.array([-20.0, 10.0]))
    # an error rotation in the earth frame: 10° about the vertical after 4° about north
    q_err = quat_mul(quat_about_z([10.0, 10.0]), about_x([4.0, 4.0]))
    heading, inclination, total = orientation_errors(quat_mul(q_err, q_true), q_true)
    np.testing.assert_allclose(heading, [10.0, 10.0], atol=1e-9)
    np.testing.assert_allclose(inclination, [4.0, 4.0], atol=1e-9)
    # total: 2·acos(cos 5° · cos 2°) = 2·acos(0.995588) = 10.7684°
    np.testing.assert_allclose(total, 2 * np.degrees(np.arccos(np.cos(np.radians(5)) * np.cos(np.radians(2)))))
    assert total[0] == pytest.approx(10.7684, abs=1e-4)
    # heading only / tilt only; the sign and the quaternion's sign do not matter
    h, i, t = orientation_errors(-quat_mul(quat_about_z([-25.0]), q_true[:1]), q_true[:1])
    assert (h[0], i[0], t[0]) == pytest.approx((25.0, 0.0, 25.0), abs=1e-6)
    h, i, t = orientation_errors(quat_mul(about_x([7.0]), q_true[:1]), q_true[:1])
    assert (h[0], i[0], t[0]) == pytest.approx((0.0, 7.0, 7.0), abs=1e-6)


def test_rmse_leaves_out_nan_and_unmasked_samples():
    e = np.array([3.0, 4.0, np.nan, 100.0])
    assert rmse(e, np.array([True, True, True, False])) == pytest.approx(np.sqrt(12.5))
    assert np.isnan(rmse(e, np.zeros(4, dtype=bool)))
    q = np.array([[1.0, 0, 0, 0], [np.nan] * 4])
    h, _, _ = orientation_errors(q, q)
    assert h[0] == 0.0 and np.isnan(h[1])


def test_groups_from_names_and_info():
    assert trial_group("02_undisturbed_slow_rotation_B") == GROUP_UNDISTURBED
    assert trial_group("32_disturbed_attached_magnet_1cm") == GROUP_DISTURBED
    assert trial_group("trial", "Trial: 30_disturbed_stationary_magnet_C\n") == GROUP_DISTURBED
    assert trial_group("x") == "other"


def test_result_json_shape_and_best():
    r = BenchmarkResult([TrialScore("02", "undisturbed", "vqf", 1.0, 0.5, 1.2)],
                        [GroupScore("undisturbed", "vqf", 1.0, 0.5, 1.2, 1),
                         GroupScore("undisturbed", "gyro", 3.0, 0.5, 3.1, 1)])
    j = json.loads(json.dumps(r.to_json()))
    assert j == {"trials": [{"trial": "02", "group": "undisturbed", "filter": "vqf", "heading_rmse": 1.0,
                             "inclination_rmse": 0.5, "total_rmse": 1.2}],
                 "groups": [{"group": "undisturbed", "filter": "vqf", "heading_rmse": 1.0},
                            {"group": "undisturbed", "filter": "gyro", "heading_rmse": 3.0}]}
    assert r.best("undisturbed") == "vqf"
    # a trial whose movement phase has no valid truth scores NaN: null in JSON, never the best
    r.trials.append(TrialScore("09", "other", "vqf", np.nan, np.nan, np.nan))
    r.groups.append(GroupScore("other", "vqf", np.nan, np.nan, np.nan, 1))
    assert r.to_json()["trials"][1]["heading_rmse"] is None and r.to_json()["groups"][2]["heading_rmse"] is None
    assert r.best("other") is None


def test_bad_directories_and_rows(tmp_path):
    with pytest.raises(YawtuneError, match="no such directory"):
        broad_trials(tmp_path / "missing")
    with pytest.raises(YawtuneError, match=r"no BROAD trials \(\*\.hdf5\)"):
        broad_trials(tmp_path)
    (tmp_path / "f.txt").write_text("x")
    with pytest.raises(YawtuneError, match="not a directory"):
        broad_trials(tmp_path / "f.txt")
    with pytest.raises(YawtuneError, match="filters = 'kalman'"):
        select_rows(["kalman"])
    assert select_rows(["thesis", "vqf"]) == ["thesis[tab4]", "thesis[tab6]", "vqf"]


# vqf 2.1.2 defaults, online updateBatch; ±0.05°
ANCHORS = {"02_undisturbed_slow_rotation_B": 1.31, "07_undisturbed_fast_rotation_B": 1.43,
           "30_disturbed_stationary_magnet_C": 2.25, "32_disturbed_attached_magnet_1cm": 7.65}


@pytest.mark.parametrize("trial", sorted(ANCHORS))
def test_vqf_row_reproduces_the_anchor(broad_dir, trial):
    (score,) = score_trial(broad_dir / f"{trial}.hdf5", ["vqf"])
    assert score.heading_rmse == pytest.approx(ANCHORS[trial], abs=0.05)
    assert score.inclination_rmse < score.total_rmse


def test_benchmark_on_trial_02(broad_dir, tmp_path):
    (tmp_path / "02_undisturbed_slow_rotation_B.hdf5").symlink_to(broad_dir / "02_undisturbed_slow_rotation_B.hdf5")
    seen = []
    r = benchmark_broad(tmp_path, ["thesis", "gyro"], progress=lambda k, n, t: seen.append((k, n, t)))
    assert seen == [(1, 1, "02_undisturbed_slow_rotation_B")]
    assert [t.filter for t in r.trials] == ["thesis[tab4]", "thesis[tab6]", "gyro"]
    # the yaw-only rows share the 6D tilt: one inclination error for all three
    assert len({round(t.inclination_rmse, 9) for t in r.trials}) == 1
    # measured: tab4 0.78°, gyro 3.42° heading RMSE (slow rotations: the magnetometer is clean)
    by = {t.filter: t for t in r.trials}
    assert by["thesis[tab4]"].heading_rmse < 1.0 < 3.0 < by["gyro"].heading_rmse < 4.0
    assert r.best(GROUP_UNDISTURBED) == "thesis[tab4]"


def test_params_named_like_a_preset_are_refused():
    from yawtune.filters.params import FilterParams

    with pytest.raises(YawtuneError, match="params: the set is named 'tab4' like a preset row"):
        select_rows(None, FilterParams.preset("tab4"))
    assert select_rows(["thesis"], FilterParams(name="best")) == ["thesis[tab4]", "thesis[tab6]", "thesis[best]"]


def test_an_euler_yaw_is_put_on_the_6d_tilt(monkeypatch):
    """A filter row with only an Euler yaw (no quaternion, no roll/pitch) keeps that yaw exactly."""
    from test_attitude import synthetic_log

    import yawtune.benchmark as benchmark
    from yawtune.attitude import yaw_of
    from yawtune.replay import PreparedLog

    p = PreparedLog(synthetic_log(duration=5.0, pitch_amp=40.0, roll_amp=30.0))
    monkeypatch.setattr(benchmark, "run_filter",
                        lambda name, prepared, params, **kw: {"yaw": np.full(len(prepared), 33.0)})
    q = benchmark.orientation_of_run(benchmark.run_row("yaw_only", p), p)
    np.testing.assert_allclose(yaw_of(q), 33.0, atol=1e-9)
    assert np.abs(q[:, 1:3]).max() > 0.1  # and the tilt is the 6D one, not level
