"""Peer filters (vqf, fusion, madgwick): frames converted right, shown on a noise-free rotation."""

import numpy as np
import pytest
from test_attitude import synthetic_log

from yawtune.attitude import quat_conj, quat_from_euler, quat_mul
from yawtune.calibration import Calibration
from yawtune.errors import YawtuneError
from yawtune.filters import FILTERS, run_filter
from yawtune.filters.params import FilterParams
from yawtune.filters.peers import PEERS, orientation_of, quat_from_acc_mag
from yawtune.log import log_from_arrays
from yawtune.replay import PreparedLog
from yawtune.tilt import wrap


@pytest.fixture(scope="module")
def tumbling():
    """60 s at 200 Hz: yaw ±150°, pitch and roll up to ±80°, turn rates up to 47°/s."""
    log = synthetic_log(pitch_amp=80.0, roll_amp=80.0)
    return log, PreparedLog(log, Calibration(gyro_bias=[0.0, 0.0, 0.0]))


@pytest.mark.parametrize("name", PEERS)
def test_peer_heading_equals_the_truth(tumbling, name):
    log, p = tumbling
    assert name in FILTERS
    out = run_filter(name, p, FilterParams())
    truth = log.array("truth_yaw")
    assert np.abs(log.array("truth_roll")).max() > 79.9 and np.abs(log.array("truth_pitch")).max() > 79.9
    # 0.5°: one sample of the fastest turn is 0.24° (the peers differ in whether a sample's
    # rate is integrated into that sample's orientation), plus float32 inside Fusion and the
    # filters' own corrections; measured max 0.36° (vqf), 0.43° (fusion), 0.31° (madgwick).
    # A wrong frame (NWU/ENU read as NED, a flipped gravity) is off by tens of degrees.
    assert np.abs(wrap(out["yaw"] - truth)).max() < 0.5
    # the full orientation too: error angle of q ⊗ q_true⁻¹
    q_true = quat_from_euler(truth, log.array("truth_pitch"), log.array("truth_roll"))
    err = quat_mul(orientation_of(out), quat_conj(q_true))
    assert np.degrees(2 * np.arccos(np.clip(np.abs(err[:, 0]), 0, 1))).max() < 0.6
    assert out["ready"][-1]


def test_triad_start():
    q = quat_from_acc_mag(np.array([0.0, 0.0, -1.0]), np.array([0.0, -0.2, 0.43]))  # level, facing east
    np.testing.assert_allclose(q, [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=1e-12)


def test_peers_need_an_accelerometer():
    log = log_from_arrays(t=[0.0, 0.01], gyro_z=[0.0, 0.0], mag_x=[0.2, 0.2], mag_y=[0.0, 0.0], mag_z=[0.4, 0.4])
    with pytest.raises(YawtuneError, match="need accelerometer columns"):
        run_filter("vqf", PreparedLog(log), FilterParams())
