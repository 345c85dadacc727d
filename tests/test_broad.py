"""BROAD trials read as logs: the frame conversion is checked against the optical truth."""

import numpy as np
import pytest

from yawtune.io import load_log
from yawtune.replay import PreparedLog, replay
from yawtune.tilt import wrap

TRIALS = ["02_undisturbed_slow_rotation_B", "07_undisturbed_fast_rotation_B", "30_disturbed_stationary_magnet_C",
          "32_disturbed_attached_magnet_1cm"]


@pytest.mark.parametrize("trial", TRIALS)
def test_frames_agree_with_optical_truth_at_rest(broad_dir, trial):
    log = load_log(broad_dir / f"{trial}.hdf5")
    assert log.rate == pytest.approx(285.714, abs=1e-3)
    p = PreparedLog(log)
    rest = slice(0, 2000)  # every trial starts at rest
    heading = p.steps("corrected").mag_heading[rest]
    # body FRD / NED: the magnetic heading, the accelerometer tilt and the truth agree
    assert abs(np.nanmedian(wrap(heading - log.array("truth_yaw")[rest]))) < 1.5
    assert abs(np.nanmedian(p.roll[rest] - log.array("truth_roll")[rest])) < 0.5
    assert abs(np.nanmedian(p.pitch[rest] - log.array("truth_pitch")[rest])) < 0.5
    # level at rest: specific force ≈ (0, 0, −1 g)
    assert np.median(log.array("acc_z")[rest]) == pytest.approx(-1.0, abs=0.02)


def test_replay_scores_only_the_movement_phase(broad_dir):
    log = load_log(broad_dir / "02_undisturbed_slow_rotation_B.hdf5")
    r = replay(log, ["gyro"])
    moving = (log.array("movement") > 0.5) & np.isfinite(log.array("truth_yaw"))
    assert r.reference.kind == "truth"
    assert r.runs[0].scores["scored_samples"] == moving.sum()


def test_csv_options_are_refused_for_hdf5(broad_dir):
    from yawtune.errors import YawtuneError

    with pytest.raises(YawtuneError, match="rate is for CSV exports") as exc:
        load_log(broad_dir / f"{TRIALS[0]}.hdf5", rate=100.0)
    shown = exc.value.render(lambda name: f"--{name}")  # as the CLI names it
    assert shown.endswith("--rate is for CSV exports; a BROAD .hdf5 file needs none")
