"""The time-constant blend: ``blend=time_constant`` with ``tau_mag`` and
``gate``, a variant of the one thesis kernel.

Per sample ``Ψ ← Ψ + Δψ_gyro − b/period + w·(dt/τ)·wrap180(Ψ_mag_raw + offset − Ψ)``. The
behaviour is checked on hand-made sensor steps over index ranges (as vqf's tests do): a
constant gyro bias, a magnetic step with and without the gate, two sample rates; then the
parameter's catalogue, TOML and C header, and the kernel's other callers (chunked filter,
batch evaluator, emulator firmware)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from yawtune.errors import YawtuneError
from yawtune.filters.batch import BatchEvaluator
from yawtune.filters.header import c_header, parse_c_header
from yawtune.filters.params import PARAMETERS, VARIANT_ON, VARIANT_SWITCHES, FilterParams
from yawtune.filters.thesis import SensorSteps, ThesisFilter, filter_steps, log_sample_time

TAB4 = FilterParams.preset("tab4")
OPEN = TAB4.replace(blend="time_constant", tau_mag=20.0, heading="absolute")
GATED = OPEN.replace(gate=True)


def steps_of(t_end: float, rate: float, *, gyro_bias: float = 0.0, mag=None, d_norm=None) -> SensorSteps:
    """A still sensor at heading 0 for ``t_end`` s at ``rate`` Hz: the gyro reads
    ``gyro_bias`` deg/s, the raw magnetic heading is ``mag(t)`` deg (default 0), the field
    changes by ``d_norm(t)`` G per sample (default 0)."""
    dt = 1.0 / rate
    t = np.arange(int(round(t_end * rate))) * dt
    d_yaw = np.full(t.shape, gyro_bias * dt)
    d_yaw[0] = 0.0
    psi = np.zeros_like(t) if mag is None else mag(t).astype(np.float64)
    db = np.zeros_like(t) if d_norm is None else d_norm(t).astype(np.float64)
    return SensorSteps(db, psi, d_yaw, sample_time=log_sample_time(t))  # as sensor_steps takes it


def at(t_s: float, rate: float) -> int:
    return int(round(t_s * rate))


# ---- behaviour -----------------------------------------------------------------------------
def test_constant_gyro_bias_stays_bounded_near_bias_times_tau():
    # de/dt = b − e/τ: the error settles at b·τ = 0.1 deg/s × 20 s = 2°, never beyond it
    bias, tau, rate = 0.1, 20.0, 100.0
    steps = steps_of(300.0, rate, gyro_bias=bias)
    blend = filter_steps(steps, OPEN)["yaw"]
    gyro = filter_steps(steps, OPEN)["yaw_gyro"]
    assert gyro[-1] == pytest.approx(bias * 300.0, rel=1e-3)  # the gyro alone drifts 30°
    assert np.max(np.abs(blend)) <= bias * tau * 1.001
    assert blend[at(200.0, rate):].min() == pytest.approx(bias * tau, rel=0.01)  # t ≥ 10τ
    # on the way: e(t) = b·τ·(1 − exp(−t/τ)), at t = τ 63 % of it
    assert blend[at(tau, rate)] == pytest.approx(bias * tau * (1 - math.exp(-1.0)), rel=0.02)


def test_bias_estimation_removes_the_blends_standing_error():
    # the learned drift b (deg per period) is taken off every sample as b/period
    steps = steps_of(600.0, 100.0, gyro_bias=0.1)
    plain = filter_steps(steps, OPEN)["yaw"]
    est = filter_steps(steps, OPEN.replace(bias_estimation=True, bias_gain=0.01, bias_max=0.05))["yaw"]
    assert abs(plain[-1]) == pytest.approx(2.0, rel=0.01)
    assert abs(est[-1]) < 0.2 * abs(plain[-1])


def _step(t):
    return np.where((t >= 50.0) & (t < 150.0), 10.0, 0.0)


def _field_moves(t):
    # a magnet: the field changes by 0.05 G per sample while it is there, so Σ|ΔB| fails criterion 2
    return np.where((t >= 50.0) & (t < 150.0), 0.05, 0.0)


def test_magnetic_step_moves_the_open_blend_by_one_minus_exp():
    rate, tau = 100.0, 20.0
    steps = steps_of(200.0, rate, mag=_step, d_norm=_field_moves)
    out = filter_steps(steps, OPEN)
    yaw = out["yaw"]
    assert np.all(yaw[: at(50.0, rate)] == 0.0)
    for t in (5.0, tau, 2 * tau):
        assert yaw[at(50.0 + t, rate)] == pytest.approx(10.0 * (1.0 - math.exp(-t / tau)), rel=0.01), t
    # the test fails throughout (criterion 2, then not ready for mean_size samples, again …)
    assert not out["passed"][at(51.0, rate):at(150.0, rate)].any()
    assert (out["failed"][at(51.0, rate):at(150.0, rate)] == 2).mean() >= 0.05


def test_gated_blend_holds_while_the_test_fails():
    rate = 100.0
    steps = steps_of(200.0, rate, mag=_step, d_norm=_field_moves)
    out = filter_steps(steps, GATED)
    yaw, passed = out["yaw"], out["passed"]
    held = ~passed[at(50.0, rate):at(150.0, rate)]
    assert held[at(0.2, rate):].all()  # failed from the first period that sees the field move
    # not a hundredth of a degree while the magnet is there (only the samples before its
    # first failed period pull, by dt/τ each)
    assert np.max(np.abs(yaw[at(50.0, rate):at(150.0, rate)])) < 0.1
    # afterwards the magnetometer is back (heading 0 again): nothing to pull
    assert np.max(np.abs(yaw[at(150.0, rate):])) < 0.1
    # the open blend followed the magnet there: 10·(1 − e^−5) ≈ 9.9°
    assert filter_steps(steps, OPEN)["yaw"][at(149.9, rate)] > 9.8


def test_gated_blend_pulls_only_after_a_passed_test():
    # not ready for the first mean_size samples: the gated blend does not pull there
    steps = steps_of(30.0, 100.0, mag=lambda t: np.full(t.shape, 5.0))
    p = GATED.replace(heading="relative")
    out = filter_steps(steps, p)
    first_pass = int(np.argmax(out["passed"]))
    assert first_pass >= 99 and np.all(out["yaw"][:first_pass + 1] == 0.0)


def test_dt_over_tau_scales_with_the_sample_rate():
    # the same physical log at 100 Hz and 286 Hz: the same heading at the same times
    # (the discrete (1 − dt/τ)^n against exp(−t/τ): within 0.5 % of the step)
    outs = {}
    for rate in (100.0, 286.0):
        steps = steps_of(200.0, rate, gyro_bias=0.05, mag=_step)
        outs[rate] = filter_steps(steps, OPEN)["yaw"]
    for t in (10.0, 30.0, 55.0, 70.0, 120.0, 180.0):
        a, b = outs[100.0][at(t, 100.0)], outs[286.0][at(t, 286.0)]
        assert abs(a - b) < 0.05, (t, a, b)


def test_hold_outputs_the_heading_of_the_last_period():
    steps = steps_of(60.0, 100.0, gyro_bias=1.0)
    p = OPEN.replace(period=10)
    free = filter_steps(steps, p)["yaw"]
    held = filter_steps(steps, p.replace(hold=True))["yaw"]
    ends = np.arange(9, len(free), 10)  # the samples that end a period
    assert np.array_equal(held[ends], free[ends])
    assert np.array_equal(held[ends[:-1] + 5], free[ends[:-1]])  # held between them
    assert not np.array_equal(held, free)


def test_the_guard_bounds_the_pull_per_period():
    steps = steps_of(100.0, 100.0, mag=_step)
    p = OPEN.replace(guard=True, guard_rate=0.01, tau_mag=2.0)
    out = filter_steps(steps, p)
    d = np.diff(out["yaw"])
    assert np.max(np.abs(d)) <= 0.01 / p.period * (1 + 1e-9)
    assert out["guard_trips"][-1] > 100


def test_relative_heading_keeps_the_start_and_pulls_towards_start_plus_offset():
    # raw heading 123°: relative starts at 0 and the offset −123° keeps it there
    steps = steps_of(100.0, 100.0, mag=lambda t: np.where(t < 50.0, 123.0, 133.0))
    out = filter_steps(steps, OPEN.replace(heading="relative"))
    assert out["offset"][-1] == pytest.approx(-123.0)
    assert np.all(out["offset"][10:] == out["offset"][-1])  # fixed after the first period
    assert np.max(np.abs(out["yaw"][: at(50.0, 100.0)])) < 1e-9
    assert out["yaw"][at(70.0, 100.0)] == pytest.approx(10.0 * (1 - math.exp(-1.0)), rel=0.01)


def test_wraps_only_the_difference():
    # raw heading unwrapped past 180°: the heading follows continuously
    steps = steps_of(200.0, 100.0, mag=lambda t: np.where(t < 20.0, 175.0, 195.0))
    out = filter_steps(steps, OPEN)
    assert out["yaw"][-1] == pytest.approx(195.0, abs=0.01)


# ---- off is the plain filter; the kernel's callers ------------------------------------------
def test_blend_thesis_with_tau_and_gate_set_is_the_plain_filter_bit_for_bit():
    steps = steps_of(60.0, 100.0, gyro_bias=0.3, mag=_step, d_norm=_field_moves)
    for base in (TAB4, TAB4.replace(hold=True, heading="absolute", mean_size=17, period=3)):
        plain = filter_steps(steps, base)
        off = filter_steps(steps, base.replace(blend="thesis", tau_mag=0.37, gate=True))
        for k in plain:
            assert plain[k].tobytes() == off[k].tobytes(), k


def test_the_blend_needs_the_sample_time():
    steps = steps_of(1.0, 100.0)
    bare = SensorSteps(steps.d_norm, steps.mag_heading, steps.d_yaw_gyro)
    with pytest.raises(YawtuneError, match="sample time"):
        filter_steps(bare, OPEN)
    assert np.array_equal(filter_steps(bare, OPEN, sample_time=0.01)["yaw"], filter_steps(steps, OPEN)["yaw"])
    filter_steps(bare, TAB4)  # the thesis blend does not


def test_chunked_blend_equals_one_pass():
    from yawtune.emulator import emulate
    from yawtune.replay import PreparedLog

    pl = PreparedLog(emulate("rotations_magnet", seed=2))
    cal = dataclasses.replace(pl.calibration, gyro_bias=pl.bias)
    dt = log_sample_time(pl.t)  # the whole log's (the chunks' medians differ in the last bit)
    bounds = [0, 1] + list(range(334, len(pl), 333)) + [len(pl)]
    for p in (GATED.replace(heading="relative", bias_estimation=True, guard=True, guard_rate=0.02, hold=True),
              OPEN.replace(tau_mag=3.0, lag_align=True, mean_reset=True)):
        one = ThesisFilter(p, cal, sample_time=dt).update(pl.t, pl.gyro, pl.mag, pl.roll, pl.pitch)
        f = ThesisFilter(p, cal, sample_time=dt)
        parts = [f.update(pl.t[a:b], pl.gyro[a:b], pl.mag[a:b], pl.roll[a:b], pl.pitch[a:b])
                 for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
        for k in one:
            assert np.array_equal(one[k], np.concatenate([q[k] for q in parts])), k
        assert not np.array_equal(one["yaw"], ThesisFilter(TAB4, cal).update(pl.t, pl.gyro, pl.mag, pl.roll,
                                                                               pl.pitch)["yaw"])


def test_chunked_from_one_sample():
    # a sample time exact in binary (1/128 s): every chunk's step is the log's median
    steps_t = np.arange(2000) / 128.0
    rng = np.random.default_rng(3)
    gyro = np.column_stack([np.zeros(2000), np.zeros(2000), 0.2 + rng.normal(0, 0.1, 2000)])
    mag = np.column_stack([np.full(2000, 0.2), np.full(2000, 0.05), np.full(2000, 0.4)])
    from yawtune.calibration import Calibration

    cal = Calibration(gyro_bias=[0.0, 0.0, 0.0])
    one = ThesisFilter(OPEN, cal).update(steps_t, gyro, mag)
    f = ThesisFilter(OPEN, cal)
    parts = [f.update(steps_t[i:i + 1], gyro[i:i + 1], mag[i:i + 1]) for i in range(2000)]
    assert np.array_equal(one["yaw"], np.concatenate([q["yaw"] for q in parts]))
    assert f.sample_time == 1.0 / 128.0


def test_batch_evaluator_equals_filter_steps_per_log_rate():
    # two logs at 100 Hz and 286 Hz: the batch kernel sets dt/τ per log
    from yawtune.filters.batch import BatchLog
    from yawtune.scoring import make_reference, score_heading

    logs = []
    for rate in (100.0, 286.0):
        steps = steps_of(120.0, rate, gyro_bias=0.05, mag=_step, d_norm=_field_moves)
        t = np.arange(len(steps)) / rate
        logs.append(BatchLog({"corrected": steps}, t, make_reference(t, kind="truth", truth_yaw=np.zeros_like(t))))
    sets = [OPEN.replace(heading="relative", tau_mag=tau, gate=g) for tau in (3.0, 40.0) for g in (False, True)]
    sets.append(TAB4)
    got = BatchEvaluator(logs, "thesis", "rmse").values(sets)[:, 0]
    serial = BatchEvaluator(logs, "thesis", "rmse", threads=1).values(sets)[:, 0]
    want = []
    for p in sets:
        per_log = []
        for lg in logs:
            out = filter_steps(lg.steps["corrected"], p)
            per_log.append(score_heading(lg.t, out["yaw"], out["ready"], lg.reference)["rmse"])
        want.append(float(np.mean(per_log)))
    assert np.array_equal(got, np.array(want)) and np.array_equal(serial, got)
    assert len(set(got.tolist())) == len(sets)


def test_emulator_firmware_runs_the_blend():
    from yawtune.emulator import emulate
    from yawtune.replay import PreparedLog

    log = emulate("rotations_magnet", seed=1, params=GATED.replace(heading="relative"))
    pl = PreparedLog(log)
    replayed = filter_steps(pl.steps("corrected"), GATED.replace(heading="relative"))["yaw"]
    onboard = log.array("yaw_filtered") if log.has("yaw_filtered") else None
    assert np.isfinite(replayed).all()
    if onboard is not None:  # the firmware's own heading is the same kernel's
        assert np.max(np.abs(onboard - replayed)) < 1.0


# ---- parameters ---------------------------------------------------------------------------
def test_catalogue_switches_and_toml_round_trip(tmp_path):
    assert VARIANT_SWITCHES["blend"] == "thesis" and VARIANT_ON["blend"] == "time_constant"
    assert PARAMETERS["tau_mag"].unit == "s" and PARAMETERS["blend"].choices == ("thesis", "time_constant")
    p = TAB4.replace(blend="time_constant", tau_mag=12.5, gate=True, name="blended")
    assert p.variants_on == ("blend",)
    assert TAB4.replace(gate=True).variants_on == ()  # the gate alone changes nothing
    path = tmp_path / "blended.toml"
    path.write_text(p.to_toml(annotated=True))
    assert FilterParams.from_toml(path) == p
    assert "# tau_mag [s; ≥ 0.1]" in p.to_toml(annotated=True)
    assert FilterParams.from_dict(parse_c_header(c_header(p))) == p


@pytest.mark.parametrize("settings, message", [
    (["tau_mag=0"], "parameter tau_mag = 0.0 is out of range: it must be a finite number ≥ 0.1 s (the sample"),
    (["tau_mag=-3"], "parameter tau_mag = -3.0 is out of range"),
    (["tau_mag=inf"], "parameter tau_mag = inf is out of range"),
    (["blend=kalman"], "parameter blend = 'kalman': choose one of thesis, time_constant"),
    (["gate=maybe"], "parameter gate = 'maybe' is not a valid value: give true or false"),
])
def test_bad_values_give_one_line(settings, message):
    with pytest.raises(YawtuneError) as exc:
        TAB4.with_settings(settings)
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_params_lists_the_blend(run):
    code, out, err = run("params")
    assert code == 0, err
    rows = {line.split()[0]: line for line in out.splitlines() if line and not line.startswith((" ", "─"))}
    assert rows["tau_mag"].split()[:3] == ["tau_mag", "s", "20"]
    assert rows["blend"].split()[:3] == ["blend", "choice", "thesis"]
    assert "gate" in rows


# ---- where variants go: the search space and the compared configurations ----------------------
def test_search_space_of_the_blend():
    from yawtune.tuning import Choice, parse_space
    from yawtune.tuning.variants import TIME_CONSTANT, TIME_CONSTANT_GATED, configurations

    space = parse_space(["variants=blend"])
    by = {r.name: r for r in space.ranges}
    assert by["blend"].choices == ("thesis", "time_constant") and by["gate"].choices == (False, True)
    assert (by["tau_mag"].low, by["tau_mag"].high, by["tau_mag"].log) == (1.0, 200.0, True)
    gate_only = parse_space(["blend=time_constant", "gate=false|true"])
    assert [r.name for r in gate_only.ranges if isinstance(r, Choice)] == ["gate"]
    assert [r.name for r in TIME_CONSTANT.space().ranges] == ["tau_mag"]  # the open blend: one parameter
    assert dict(TIME_CONSTANT.space().fixed)["gate"] is False
    gated = TIME_CONSTANT_GATED.space()
    assert {r.name for r in gated.ranges} == {"th_gyro", "th_norm", "th_diff", "mean_size", "tau_mag"}
    assert gated.params({"th_gyro": 1.0, "th_norm": 0.2, "th_diff": 0.5, "mean_size": 50, "tau_mag": 7.0}).gate
    labels = [c.label for c in configurations()]
    assert {"tuned + blend", TIME_CONSTANT.label, TIME_CONSTANT_GATED.label} <= set(labels)
    assert TIME_CONSTANT.label not in [c.label for c in configurations(["guard"])]
    assert labels[-1] == "tuned + all variants"
    with pytest.raises(YawtuneError, match=r"tau_mag = 0.0 is out of range: it must be a finite number ≥ 0.1 s"):
        parse_space(["tau_mag=0:10"])


def test_a_tuned_open_blend_finds_tau_on_emulated_drift():
    # a short study over the open blend's one parameter, on the long drift board: the
    # batch evaluator's dt/τ per log and the Optuna loop together
    from yawtune import tuning
    from yawtune.emulator import emulate
    from yawtune.tuning.variants import TIME_CONSTANT, tune

    logs = [tuning.tuning_log(emulate("static_strong_drift", seed=s, duration=120.0), f"d#{s}", "train")
            for s in (1, 2)]
    best = tune(BatchEvaluator.from_logs(logs, "thesis", "rmse"), TIME_CONSTANT.space(), 16, seed=0)
    assert best.blend == "time_constant" and not best.gate
    # a strong drift wants a short τ (the error is drift·τ): far below the default 20 s
    assert best.tau_mag < 10.0
