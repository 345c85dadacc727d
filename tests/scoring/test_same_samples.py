"""Every set is scored on the same samples (docs/scoring.md): the span starts with the
reference, whatever the filter's warm-up, in replay, the optimiser's two evaluators and the
benchmark; a set that is never ready scores as the gyro it is then, with a warning."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from yawtune import tuning
from yawtune.filters.batch import BatchEvaluator
from yawtune.filters.params import FilterParams
from yawtune.log import log_from_arrays
from yawtune.replay import replay
from yawtune.tilt import body_field

REPO = Path(__file__).resolve().parents[2]
FIELD_NED = np.array([0.202, 0.0, 0.442])  # G


def drifting_log(duration: float = 40.0, rate: float = 100.0):
    """Level, two turns, a clean field and a gyro whose bias creeps after the calibration:
    the magnetic correction is what keeps the heading."""
    rng = np.random.default_rng(5)
    n = int(duration * rate)
    t = np.arange(n) / rate
    yaw_rate = np.zeros(n)
    yaw_rate[int(25 * rate):int(29 * rate)] = 22.5
    truth = np.cumsum(yaw_rate) / rate
    m = body_field(truth, np.zeros(n), np.zeros(n), FIELD_NED) + rng.normal(0, 0.002, (n, 3))
    gz = yaw_rate + rng.normal(0, 0.05, n)
    gz[2000:] += 0.5 + 0.05 * (t[2000:] - 20.0)
    return log_from_arrays("drifting", t=t, gyro_z=gz, mag_x=m[:, 0], mag_y=m[:, 1], mag_z=m[:, 2],
                           truth_yaw=truth)


FAST = FilterParams.preset("tab6").replace(mean_size=20, name="fast")
LATE = FilterParams.preset("tab6").replace(mean_size=3950, name="late")  # ready in the last 0.5 s


@pytest.fixture(scope="module")
def log():
    return drifting_log()


def test_replay_scores_two_sets_on_identical_samples(log):
    r = replay(log, filters=["gyro", "thesis"], params=[FAST, LATE])
    gyro, fast, late = (run.scores for run in r.runs)
    assert fast["scored_samples"] == late["scored_samples"] == gyro["scored_samples"] == len(log)
    # the late set is the gyro until its last samples: it scores as such, not 0.0
    assert late["rmse"] == pytest.approx(gyro["rmse"], rel=0.02) and late["rmse"] > 3 * fast["rmse"]
    assert late["not_ready"] == pytest.approx((3950 - 1) / 4000, abs=0.01) and fast["not_ready"] < 0.2
    assert [w for w in r.warnings if "late" in w] == [
        f"drifting: thesis[late] not ready for {100 * late['not_ready']:.1f} % of the log (scored as gyro only "
        "there)"]
    assert not [w for w in r.warnings if "fast" in w]


def test_the_evaluators_score_two_sets_on_identical_samples(log):
    train = [tuning.tuning_log(log, "drifting", tuning.SPLIT_TRAIN)]
    stats = BatchEvaluator.from_logs(train, "thesis", "rmse", "not_ready", threads=1).stats([FAST, LATE])
    assert stats[0, 0, 0] == stats[1, 0, 0] == len(log)  # scored samples
    assert stats[0, 0, 7] == stats[1, 0, 7] == len(log)  # the span not_ready is counted over
    ev = tuning.Evaluator(train, "thesis", "rmse", "not_ready")
    (fast, fast_nr), (late, late_nr) = ev.values(FAST), ev.values(LATE)
    assert late > 3 * fast and late_nr > 0.95 and fast_nr < 0.2
    batch = BatchEvaluator.from_logs(train, "thesis", "rmse", "not_ready", threads=1).values([FAST, LATE])
    assert tuple(batch[0]) == (fast, fast_nr) and tuple(batch[1]) == (late, late_nr)
    # the library's canonical scores (replay's) are the same numbers
    r = replay(log, filters=["thesis"], params=[FAST, LATE])
    assert [run.scores["rmse"] for run in r.runs] == [fast, late]


def test_a_study_cannot_win_by_never_becoming_ready(log, tmp_path):
    train = [tuning.tuning_log(log, "drifting", tuning.SPLIT_TRAIN)]
    space = tuning.parse_space(["mean_size=20:3990", "th_gyro=0.5", "th_norm=0.5", "th_diff=1.5"])
    s = tuning.optimise(train, [], trials=8, space=space, storage=f"journal:{tmp_path / 'study.log'}",
                        study_name="late", seed=2)
    best = FilterParams.from_dict(s["best"]["params"]) if isinstance(s["best"]["params"], dict) else None
    mean_size = s["best"]["params"]["mean_size"]
    run = replay(log, filters=["thesis"], params=space.params({"mean_size": mean_size}, name="best")).runs[0]
    assert run.scores["not_ready"] < 0.5, (mean_size, run.scores)
    assert best is None or best.mean_size == mean_size


def test_benchmark_broad_scores_a_never_ready_set_as_its_gyro_and_warns(tmp_path):
    sys.path.insert(0, str(REPO / "tests"))
    from broad_synthetic import write_trials

    from yawtune.benchmark import benchmark_broad

    d = write_trials(tmp_path / "b", 1)
    never = FilterParams.preset("tab6").replace(mean_size=100000, name="never")
    res = benchmark_broad(d, filters=["thesis[never]", "gyro"], params=never)
    by = {t.filter: t for t in res.trials}
    assert np.isfinite(by["thesis[never]"].heading_rmse) and by["thesis[never]"].heading_rmse > 0.0
    assert by["thesis[never]"].not_ready == 1.0
    assert res.to_json()["warnings"] == [
        "thesis[never] not ready for over half of 1 of 1 trials (up to 100.0 %, 01_undisturbed_2_sweeps_65deg; "
        "scored as gyro only there)"]
