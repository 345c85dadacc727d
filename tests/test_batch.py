"""The batch evaluator gives, bit for bit, what tuning.Evaluator gives set by set."""

import math
from pathlib import Path

import numpy as np
import pytest

from yawtune import tuning
from yawtune.errors import YawtuneError
from yawtune.filters.batch import BatchEvaluator, score_pass
from yawtune.filters.params import FilterParams
from yawtune.io import load_log
from yawtune.log import Log

LOGS = Path(__file__).resolve().parents[1] / "logs"
NAMES = ["flight_static", "gyro_drift", "rotations_magnet", "quad_external_turns", "static_strong_drift"]


def short(name: str, n: int = 2500, drop=()) -> Log:
    log = load_log(LOGS / f"{name}.csv")
    data = log.data.iloc[:n].drop(columns=list(drop)).reset_index(drop=True)
    return Log(data, source=f"{name}[:{n}]", meta=dict(log.meta))


@pytest.fixture(scope="module")
def truth_logs():
    return [tuning.tuning_log(short(n), n, "train") for n in NAMES]


@pytest.fixture(scope="module")
def mixed_logs(truth_logs):
    # one log scored at checkpoints (the Python path) and one against clean-window mag
    cp = tuning.tuning_log(short("rotations", 3000, drop=["truth_yaw"]), "rotations cp", "train",
                           checkpoints=[(5.0, 0.0), (15.0, 90.0), (25.0, 180.0)])
    mag = tuning.tuning_log(short("static", 2000, drop=["truth_yaw"]), "static mag", "train", clean=[(0.0, 15.0)])
    return truth_logs[:3] + [cp, mag]


def random_sets(k: int, seed: int, tilt: str = "corrected") -> list[FilterParams]:
    rng = np.random.default_rng(seed)
    out = []
    for j in range(k):
        out.append(FilterParams(
            th_gyro=float(np.exp(rng.uniform(np.log(0.01), np.log(30)))),
            th_norm=float(np.exp(rng.uniform(np.log(0.001), np.log(3)))),
            th_diff=float(np.exp(rng.uniform(np.log(0.01), np.log(30)))),
            mean_size=int(np.round(np.exp(rng.uniform(0, np.log(300))))),
            period=int(rng.integers(1, 31)), alpha_max=float(rng.uniform(0, 1)),
            trust_step=float(rng.uniform(0.05, 1)), heading=("relative", "absolute")[j % 2],
            hold=bool(j % 3 == 0), tilt=tilt, name=f"s{j}"))
    return out


def assert_same(got: np.ndarray, want: list[tuple]) -> None:
    want = np.array(want, dtype=np.float64)
    assert got.shape == want.shape
    # bit for bit, NaN where the Evaluator has NaN
    assert np.array_equal(got.view(np.int64), want.view(np.int64)) or (
        np.array_equal(np.isnan(got), np.isnan(want)) and np.array_equal(got[~np.isnan(got)], want[~np.isnan(want)]))


@pytest.mark.parametrize("filter_name, objective, second", [
    ("thesis", "rmse", None), ("thesis", "drift", "not_ready"), ("thesis", "max_abs", "lag"),
    ("reject", "rmse", "lag"), ("concept1", "drift", None)])
def test_batch_equals_evaluator_on_truth_logs(truth_logs, filter_name, objective, second):
    sets = random_sets(24, seed=hash((filter_name, objective)) % 1000)
    ev = tuning.Evaluator(truth_logs, filter_name, objective, second)
    want = [ev.values(p) for p in sets]
    batch = BatchEvaluator.from_logs(truth_logs, filter_name, objective, second)
    got = batch.values(sets)
    assert_same(got, want)
    assert np.isfinite(got).all()  # these sets and logs all have scored samples
    # and the same whatever the batch size and thread count
    for threads in (1, 2):
        b = BatchEvaluator.from_logs(truth_logs, filter_name, objective, second, threads=threads)
        parts = np.concatenate([b.values(sets[a:a + k]) for a, k in ((0, 1), (1, 7), (8, 16))])
        assert_same(parts, want)


def test_batch_equals_evaluator_with_checkpoint_and_mag_references(mixed_logs):
    sets = random_sets(20, seed=7) + random_sets(3, seed=8, tilt="off")  # two tilt groups in one batch
    for objective, second in (("rmse", "not_ready"), ("max_abs", None)):
        ev = tuning.Evaluator(mixed_logs, "thesis", objective, second)
        got = BatchEvaluator.from_logs(mixed_logs, "thesis", objective, second).values(sets)
        assert_same(got, [ev.values(p) for p in sets])


def test_presets_score_as_the_evaluator_and_tab4_is_not_trivial(truth_logs):
    sets = [FilterParams.preset(n) for n in ("tab3", "tab4", "tab5", "tab6")]
    ev = tuning.Evaluator(truth_logs, "thesis", "rmse")
    got = BatchEvaluator.from_logs(truth_logs, "thesis", "rmse").values(sets)
    assert_same(got, [ev.values(p) for p in sets])
    assert 0.01 < got[1, 0] < 100.0  # deg: a real heading error, not a zero or a NaN


def test_no_scored_sample_gives_nan(truth_logs):
    tl = truth_logs[0]
    empty = tuning.TuningLog(tl.label, tl.split, tl.prepared,
                             type(tl.reference)(tl.reference.kind, tl.reference.label, tl.reference.values,
                                                np.zeros_like(tl.reference.mask)), tl.rate)
    got = BatchEvaluator.from_logs([empty, truth_logs[1]], "thesis", "rmse").values([FilterParams()])
    assert math.isnan(got[0, 0])


def test_score_pass_hand_worked():
    # errors 1, 2, then a wrap: Ψ − R jumps by −360 + 1 → unwrapped e = 0, 1, 2 (minus the first)
    yaw = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    ref = np.array([0.0, -1.0, 0.0, 0.0, 361.0])
    ready = np.array([False, True, True, False, True])
    mask = np.array([True, True, True, True, True])
    work = np.empty((2, 5))
    t = np.arange(5.0)
    n, drift, s2, mx, ln, ld, nnr, nst, s2a, slope, offset = score_pass(yaw, ready, ref, mask, np.zeros(5), False,
                                                                         False, False, work, t, True)
    # scored from sample 0, ready or not: p = 0, 2, 2, 3, −357 → unwrapped 0, 2, 2, 3, 3 →
    # e = 0, 2, 2, 3, 3; absolute: the first value's whole turns (none) removed → the same
    assert (n, drift, s2, mx, nnr, nst, s2a, offset) == (5, 3.0, 26.0, 3.0, 2, 5, 26.0, 0.0)
    # e = 0, 2, 2, 3, 3 at t = 0…4: the least-squares line has slope 0.7 deg/s
    assert slope == pytest.approx(0.7, rel=1e-15)
    # north-aligned (the benchmark's error): each sample wrapped
    ref_turned = ref - 360.0
    *_, s2a_unwrapped, _, _ = score_pass(yaw, ready, ref_turned, mask, np.zeros(5), False, False, False, work, t,
                                         False)
    *_, s2a_wrapped, _, _ = score_pass(yaw, ready, ref_turned, mask, np.zeros(5), False, True, False, work, t, False)
    assert s2a_wrapped == 26.0 and s2a_unwrapped == 26.0  # whole turns of the first value are removed too
    ref_half = np.array([0.0, -1.0, 0.0, 0.0, 183.0])  # the last error −179 wrapped, +181 unwrapped
    *_, s2a_unwrapped, _, _ = score_pass(yaw, ready, ref_half, mask, np.zeros(5), False, False, False, work, t, False)
    *_, s2a_wrapped, _, _ = score_pass(yaw, ready, ref_half, mask, np.zeros(5), False, True, False, work, t, False)
    assert s2a_unwrapped == 4 + 4 + 9 + 181.0 ** 2 and s2a_wrapped == 4 + 4 + 9 + 179.0 ** 2


def test_bad_input_is_refused(truth_logs):
    with pytest.raises(YawtuneError, match="^filter_name = "):
        BatchEvaluator.from_logs(truth_logs, "gyro", "rmse")
    with pytest.raises(YawtuneError, match="^objective = "):
        BatchEvaluator.from_logs(truth_logs, "thesis", "mean")
    with pytest.raises(YawtuneError, match="no training logs"):
        BatchEvaluator.from_logs([], "thesis", "rmse")


def _child(batch, sets, queue):
    queue.put(batch.values(sets).tolist())


def test_a_process_forked_after_the_parallel_kernel_still_evaluates(truth_logs):
    import multiprocessing

    sets = random_sets(4, seed=11)
    batch = BatchEvaluator.from_logs(truth_logs[:2], "thesis", "rmse", threads=2)
    parent = batch.values(sets)  # starts numba's thread pool in this process
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    p = ctx.Process(target=_child, args=(batch, sets, queue))
    p.start()
    child = queue.get(timeout=30)
    p.join(timeout=60)
    assert p.exitcode == 0
    assert child == parent.tolist()


def variant_sets(k: int, seed: int) -> list[FilterParams]:
    """Random threshold sets with random variants (design §10) switched on, and their own
    parameters drawn wide."""
    rng = np.random.default_rng(seed)
    out = []
    for j, p in enumerate(random_sets(k, seed)):
        out.append(p.replace(
            bias_estimation=bool(rng.integers(2)), bias_gain=float(rng.uniform(0.001, 0.5)),
            bias_max=float(rng.uniform(0, 0.2)), lag_align=bool(rng.integers(2)), guard=bool(rng.integers(2)),
            guard_rate=float(rng.uniform(0, 0.5)), ref_criterion=bool(rng.integers(2)),
            th_ref_norm=float(rng.uniform(0.005, 0.2)), th_ref_dip=float(rng.uniform(0.5, 10)),
            ref_gain=float(rng.uniform(0, 0.05)), ref_timeout=int(rng.integers(0, 50)),
            mean_reset=bool(rng.integers(2)), trust_weight=("gyro", "mag")[int(rng.integers(2))],
            sum_db=("absolute", "signed")[int(rng.integers(2))], name=f"v{j}"))
    return out


@pytest.mark.parametrize("filter_name, objective, second", [
    ("thesis", "rmse", None), ("thesis", "max_abs", "lag"), ("reject", "drift", "not_ready")])
def test_batch_equals_evaluator_with_variants(truth_logs, filter_name, objective, second):
    sets = variant_sets(24, seed=5) + [FilterParams.preset("tab4")]  # a plain set among them
    assert {v for p in sets for v in p.variants_on} == {"bias_estimation", "lag_align", "guard", "ref_criterion",
                                                         "mean_reset", "trust_weight", "sum_db"}
    ev = tuning.Evaluator(truth_logs, filter_name, objective, second)
    want = [ev.values(p) for p in sets]
    got = BatchEvaluator.from_logs(truth_logs, filter_name, objective, second).values(sets)
    assert_same(got, want)
    assert np.isfinite(got).all()
    serial = BatchEvaluator.from_logs(truth_logs, filter_name, objective, second, threads=1)
    assert_same(np.concatenate([serial.values(sets[:5]), serial.values(sets[5:])]), want)


def test_batch_equals_evaluator_with_variants_and_checkpoints(mixed_logs):
    sets = variant_sets(12, seed=9)
    ev = tuning.Evaluator(mixed_logs, "thesis", "rmse", "not_ready")
    got = BatchEvaluator.from_logs(mixed_logs, "thesis", "rmse", "not_ready").values(sets)
    assert_same(got, [ev.values(p) for p in sets])
