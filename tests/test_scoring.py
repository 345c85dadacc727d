import numpy as np
import pytest

from yawtune.scoring import (detection_scores, disturbance_events, make_reference, moving_mean, parse_checkpoints,
                             parse_windows, score_heading)
from yawtune.errors import YawtuneError
from yawtune.tilt import wrap


def test_drift_scores_of_a_linear_drift():
    t = np.arange(0, 300, 0.01)
    truth = 40.0 + 10 * np.sin(t / 30)
    yaw = truth - 40.0 + 0.5 * t / 60 + 3.0   # relative heading: constant offset removed by c
    ref = make_reference(t, kind="truth", truth_yaw=truth)
    s = score_heading(t, yaw, None, ref)
    assert s["drift"] == pytest.approx(0.5 * t[-1] / 60)
    assert s["drift_rate"] == pytest.approx(0.5)
    e = 0.5 * t / 60
    assert s["rmse"] == pytest.approx(np.sqrt(np.mean(e * e)))
    assert s["max_abs"] == pytest.approx(e[-1])
    assert s["rmse_abs"] == pytest.approx(np.sqrt(np.mean((e - 37.0) ** 2)))


def test_scores_do_not_jump_when_headings_cross_180():
    t = np.arange(0, 100, 0.01)
    true = 170 + 0.2 * t               # crosses 180 at t = 50
    ref = make_reference(t, kind="truth", truth_yaw=wrap(true))  # logged wrapped
    s = score_heading(t, true + 0.01 * t, None, ref)     # filter output continuous
    assert s["drift"] == pytest.approx(0.01 * t[-1])
    assert s["max_abs"] < 1.01


def test_scoring_covers_the_warm_up_of_every_set():
    """The scored span starts with the reference, ready or not: the warm-up is scored as
    output and c is the error at the first sample, whatever the set."""
    t = np.arange(0, 10, 0.01)
    yaw = np.where(t < 1, 50.0, 0.1 * t)
    ready = t >= 1
    ref = make_reference(t, kind="truth", truth_yaw=np.zeros_like(t))
    s = score_heading(t, yaw, ready, ref)
    assert s["drift"] == pytest.approx(0.1 * t[-1] - 50.0)
    assert s["scored_samples"] == len(t)
    assert s["not_ready"] == pytest.approx(0.1)
    never = score_heading(t, yaw, np.zeros_like(ready), ref)
    assert never["scored_samples"] == len(t) and never["not_ready"] == 1.0
    assert never["rmse"] == s["rmse"]  # the same output on the same samples: the same score


def test_not_ready_counts_from_the_clean_window():
    t = np.arange(0, 10, 0.01)
    ref = make_reference(t, kind="truth", truth_yaw=np.zeros_like(t), clean=parse_windows("5:10"))
    s = score_heading(t, np.zeros_like(t), t >= 7.5, ref)
    assert s["scored_samples"] == ref.mask.sum() == 500  # (t = 10 s is not a sample)
    assert s["not_ready"] == pytest.approx(250 / 500)


def test_checkpoints_closer_than_a_sample_step_are_refused():
    t = np.arange(0, 10, 0.01)
    with pytest.raises(YawtuneError, match=r"5:0 and 5.0000001:3 are closer than one sample step"):
        make_reference(t, kind="checkpoint", checkpoints=[(5.0, 0.0), (5.0 + 1e-7, 3.0)], mag_heading=t)


def test_mag_reference_is_labelled_and_clean_windows_restrict_it():
    t = np.arange(0, 60, 0.01)
    mag = np.where((t > 20) & (t < 30), 30.0, 0.0)
    ref = make_reference(t, kind="auto", mag_heading=mag)
    assert ref.kind == "mag" and not ref.validated and "not validated" in ref.label
    clean = make_reference(t, kind="mag", mag_heading=mag, clean=parse_windows("0:19,35:60"))
    assert clean.validated and clean.mask.sum() == ((t <= 19) | ((t >= 35) & (t <= 60))).sum()
    s = score_heading(t, np.zeros_like(t), None, clean)
    assert s["max_abs"] < 1e-9  # the disturbance is outside the scored windows


def test_checkpoints():
    t = np.arange(0, 300, 0.01)
    yaw = 0.01 * t                   # 2.45° at 245 s
    ref = make_reference(t, kind="auto", checkpoints=parse_checkpoints(["245:0"]))
    s = score_heading(t, yaw, None, ref)
    assert ref.kind == "checkpoint"
    assert s["drift"] == pytest.approx(2.45)
    with pytest.raises(YawtuneError, match="outside the log"):
        make_reference(t, kind="checkpoint", checkpoints=[(400.0, 0.0)])


def test_detection_precision_recall():
    n = 1000
    t = np.arange(n) * 0.01
    disturbed = np.zeros(n)
    disturbed[100:200] = 1
    disturbed[600:650] = 1
    failed = np.zeros(n, dtype=np.int8)
    failed[109] = 3      # inside the first event
    failed[209] = 2      # just after it, within the lag
    failed[899] = 3      # a false alarm
    ready = np.ones(n, dtype=bool)
    ready[109:150] = False
    s = detection_scores(t, failed, ready, disturbed, period=10, lag_samples=20)
    assert disturbance_events(disturbed) == [(100, 199), (600, 649)]
    assert s["detections"] == 3
    assert s["precision"] == pytest.approx(2 / 3)
    assert s["recall"] == pytest.approx(0.5)
    assert s["not_ready"] == pytest.approx(41 / 1000)


def test_moving_mean_matches_definition():
    x = np.arange(10.0)
    m = moving_mean(x, 3)
    assert list(m[:3]) == [0.0, 0.5, 1.0]
    assert m[-1] == pytest.approx(8.0)


def test_bad_windows():
    with pytest.raises(YawtuneError, match="START:END"):
        parse_windows("0-120")
    with pytest.raises(YawtuneError, match="after START"):
        parse_windows("50:10")


def test_not_ready_counts_agree_with_the_compiled_pass():
    """The "not ready" share, counted in Python (scoring.not_ready_counts: the objective on
    checkpoint logs, the detection scores) and in the compiled score pass, is one number."""
    from yawtune.scoring import not_ready_counts
    from yawtune.scoring._pass import score_pass

    rng = np.random.default_rng(3)
    ready = rng.random(500) > 0.3
    ready[:40] = False  # the warm-up counts: the span starts with the reference
    heading = rng.normal(0.0, 1.0, 500)
    ref = np.zeros(500)
    empty = np.zeros(1)
    mask = np.ones(500, bool)
    mask[:25] = False  # the reference starts at sample 25
    stats = score_pass(heading, ready, ref, mask, empty, False, False, False, np.empty((2, 500)), empty, False)
    nnr, nst = not_ready_counts(ready, 25)
    assert (nnr, nst) == (int(stats[6]), int(stats[7]))
    assert nst == 475 and nnr == int((~ready[25:]).sum()) and int(stats[0]) == 475


def test_not_ready_counts_and_the_first_scored_sample_at_the_edges():
    # counted over the span from its first sample: a log never ready, ready from the start,
    # ready only at the end, and no samples at all; readiness never changes what is scored
    from yawtune.scoring import not_ready_counts

    assert not_ready_counts(np.zeros(5, bool)) == (5, 5)
    assert not_ready_counts(np.zeros(0, bool)) == (0, 0)
    assert not_ready_counts(np.array([True, False, True])) == (1, 3)
    assert not_ready_counts(np.array([False, False, True])) == (2, 3)
    assert not_ready_counts(np.array([False, False, True]), 2) == (0, 1)
    t = np.arange(6) * 0.01
    ref = make_reference(t, kind="truth", truth_yaw=np.zeros(6))
    assert score_heading(t, np.zeros(6), np.zeros(6, bool), ref)["scored_samples"] == 6
    assert score_heading(t, np.zeros(6), np.r_[np.zeros(5, bool), True], ref)["scored_samples"] == 6
    ref.mask[4:] = False  # ready only where the reference scores nothing
    assert score_heading(t, np.zeros(6), np.r_[np.zeros(4, bool), True, True], ref)["scored_samples"] == 4
    assert score_heading(t, np.arange(6.0), None, ref)["scored_samples"] == 4
    ref.mask[:] = False
    assert score_heading(t, np.arange(6.0), np.ones(6, bool), ref)["scored_samples"] == 0


def test_detection_scores_take_the_sample_step_of_a_caller_that_knows_it():
    n = 300
    t = np.arange(n) * 0.01
    failed = np.zeros(n, np.int8)
    ready = np.r_[np.zeros(50, bool), np.ones(n - 50, bool)]
    ready[100:120] = False
    disturbed = np.zeros(n)
    alone = detection_scores(t, failed, ready, disturbed, period=10, lag_samples=20)
    given = detection_scores(t, failed, ready, disturbed, period=10, lag_samples=20, step=float(np.median(np.diff(t))))
    assert alone == given and alone["time_not_ready"] == 70 * np.median(np.diff(t))  # warm-up too
