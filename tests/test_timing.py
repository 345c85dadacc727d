"""Rate-aware parameters: ``timing = "seconds"`` sets, converted for each
log's sample rate where a set meets a log (``FilterParams.for_times``), bit for bit the
per-sample presets at 100 Hz, and seen converted by replay, optimise, benchmark and the
emulator."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from yawtune import load_log, replay
from yawtune.errors import YawtuneError
from yawtune.filters.params import PARAMETERS, PRESETS, SECONDS_PARAMETERS, FilterParams
from yawtune.filters.timing import TIMING_RULES
from yawtune.geometry import sample_rate
from yawtune.log import Log

REPO = Path(__file__).resolve().parents[1]
LOGS = sorted((REPO / "logs").glob("*.csv"))
FILTERS = ("gyro", "concept1", "reject", "thesis")
BROAD_RATE = 285.714286  # what sample_rate gives for BROAD's 3.5 ms steps (9 significant digits)


def _seconds(name: str) -> FilterParams:
    return PRESETS[name].in_seconds().replace(name=f"{name}_s")


# ---- the conversion ------------------------------------------------------------------------
def test_the_thesis_presets_written_in_seconds():
    s = PRESETS["tab4"].in_seconds()
    assert (s.timing, s.th_gyro, s.th_norm, s.th_diff, s.mean_size, s.period) == ("seconds", 5.0, 1.0, 2.0, 1.0, 0.1)
    s = PRESETS["tab6"].in_seconds()
    assert (s.th_gyro, s.th_norm, s.th_diff, s.bias_gain, s.bias_max, s.guard_rate, s.ref_gain) == (
        2.0, 3.0, 8.5, 0.05, 0.5, 0.5, 0.02)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_at_100_hz_a_preset_in_seconds_is_the_preset_bit_for_bit(name):
    back = PRESETS[name].in_seconds().at_rate(100.0)
    assert back == PRESETS[name] and back.timing == "samples"
    for k in PARAMETERS:  # the same floats, not only equal ones
        assert repr(getattr(back, k)) == repr(getattr(PRESETS[name], k)), k
    with_variants = PRESETS[name].replace(bias_estimation=True, guard=True, ref_criterion=True, ref_timeout=30)
    assert with_variants.in_seconds().at_rate(100.0) == with_variants


def test_the_conversion_at_broads_rate():
    p = PRESETS["tab4"].in_seconds().replace(bias_estimation=True, ref_criterion=True, ref_timeout=2.0)
    q = p.at_rate(BROAD_RATE)
    assert q.timing == "samples"
    assert (q.mean_size, q.period) == (286, 29)  # 285.71 and 28.57 samples, rounded
    assert q.th_gyro == 5.0 * 29 / BROAD_RATE and q.th_norm == 1.0 * 29 / BROAD_RATE
    assert q.th_diff == 2.0 * 29 / BROAD_RATE
    assert math.isclose(q.th_gyro, 0.5075, rel_tol=1e-6)
    assert q.bias_gain == 0.05 * 29 / BROAD_RATE and q.bias_max == 0.5 * 29 / BROAD_RATE
    assert q.guard_rate == 0.5 * 29 / BROAD_RATE and q.ref_gain == 0.02 * 29 / BROAD_RATE
    assert q.ref_timeout == 20  # 2 s = 19.7 periods of 29 samples
    # what has no time in it stays
    assert (q.alpha_max, q.trust_step, q.th_ref_norm, q.th_ref_dip) == (p.alpha_max, p.trust_step, p.th_ref_norm,
                                                                         p.th_ref_dip)


def test_the_conversion_at_50_hz():
    q = PRESETS["tab6"].in_seconds().at_rate(50.0)
    assert (q.mean_size, q.period) == (50, 5)
    # per period of 5 samples at 50 Hz is per 0.1 s, as at 100 Hz: the preset's thresholds
    assert (q.th_gyro, q.th_norm, q.th_diff) == (0.2, 0.3, 0.85)
    assert PRESETS["tab4"].replace(timing="seconds", period=0.03).at_rate(50.0).period == 2  # 1.5 rounds half up


def test_every_time_bearing_parameter_is_decided():
    """The catalogue's units with a time in them (per period, samples, periods) are exactly
    the parameters with a conversion rule; the rest keep their unit in seconds."""
    timed = {k for k, s in PARAMETERS.items() if "period" in s.unit or s.unit == "samples"}
    assert timed == set(TIMING_RULES)
    for k, s in PARAMETERS.items():
        assert (SECONDS_PARAMETERS[k].unit != s.unit) == (k in TIMING_RULES), k


def test_a_samples_set_is_the_same_at_any_rate():
    p = PRESETS["tab4"]
    assert p.at_rate(BROAD_RATE) is p and p.for_times(np.arange(10) / 50.0) is p


def test_sample_rate_reads_the_timestamps_as_meant():
    assert sample_rate(np.arange(1000) * 0.01) == 100.0
    assert sample_rate(np.arange(1000) * 0.0035) == BROAD_RATE
    assert sample_rate(load_log(REPO / "logs" / "static.csv").t) == 100.0


# ---- validation ----------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["period", "mean_size"])
def test_a_count_that_rounds_to_zero_samples_names_the_parameter_and_the_rate(name):
    p = FilterParams().replace(timing="seconds", **{name: 0.001})
    with pytest.raises(YawtuneError) as e:
        p.at_rate(BROAD_RATE)
    msg = str(e.value)
    assert f"parameter {name} = 0.001 s" in msg and "285.714 Hz" in msg and "rounds to 0" in msg
    assert "\n" not in msg


def test_a_ref_timeout_below_half_a_period_and_a_gain_above_one_are_refused_at_the_rate():
    with pytest.raises(YawtuneError, match=r"ref_timeout = 0.01 s .* filter periods of 29 samples at 285.714 Hz"):
        FilterParams().replace(timing="seconds", ref_timeout=0.01).at_rate(BROAD_RATE)
    with pytest.raises(YawtuneError, match=r"bias_gain = 20 1/s is 2.03 -/period at 285.714 Hz \(period 29 samples\): "
                                           r"it must be in \(0, 1\]"):
        FilterParams().replace(timing="seconds", bias_gain=20.0).at_rate(BROAD_RATE)
    with pytest.raises(YawtuneError, match=r"mean_size = 1000 s is 285714 samples at 285.714 Hz .*: "
                                           r"it must be an integer from 1 to 100000"):
        FilterParams().replace(timing="seconds", mean_size=1000.0).at_rate(BROAD_RATE)


def test_seconds_have_their_own_ranges_and_the_integer_check_is_for_samples_only():
    assert FilterParams().replace(timing="seconds", mean_size=0.35, period=0.035).mean_size == 0.35
    with pytest.raises(YawtuneError, match="mean_size = 1.5 is not a valid value: give an integer"):
        FilterParams().replace(mean_size=1.5)
    with pytest.raises(YawtuneError, match="period = 0.0 is out of range: it must be a number of seconds > 0"):
        FilterParams().replace(timing="seconds", period=0)
    with pytest.raises(YawtuneError, match="mean_size = 2000.0 is out of range"):
        FilterParams().replace(timing="seconds", mean_size=2000)
    with pytest.raises(YawtuneError, match="timing = 'minutes': choose one of samples, seconds"):
        FilterParams().replace(timing="minutes")


def test_switching_the_timing_keeps_the_meaning_at_100_hz_and_takes_the_values_beside_it_in_its_units():
    p = FilterParams().replace(timing="seconds", th_gyro=4)
    assert (p.th_gyro, p.mean_size, p.period, p.th_norm) == (4.0, 1.0, 0.1, 1.0)
    assert PRESETS["tab4"].with_settings(["th_gyro=4", "timing=seconds"]).th_gyro == 4.0  # timing first
    assert p.replace(timing="samples") == FilterParams(th_gyro=0.4)


def test_the_kernels_refuse_a_set_in_seconds():
    from yawtune.filters.thesis import ThesisFilter

    with pytest.raises(YawtuneError, match="is in seconds .* convert it for the log's sample rate"):
        ThesisFilter(PRESETS["tab4"].in_seconds())


# ---- TOML, header, listing ------------------------------------------------------------------
@pytest.mark.parametrize("annotated", [False, True])
def test_a_set_in_seconds_round_trips_through_toml(tmp_path, annotated):
    p = _seconds("tab6").replace(bias_estimation=True, ref_timeout=12.5)
    path = tmp_path / "s.toml"
    text = p.to_toml(annotated=annotated)
    path.write_text(text, encoding="utf-8")
    back = FilterParams.from_toml(path)
    assert back == p and back.timing == "seconds" and back.name == "tab6_s"
    assert 'timing = "seconds"' in text and "thresholds per second" in text.splitlines()[0]
    if annotated:
        assert "# th_gyro [deg/s; " in text and "# mean_size [s; > 0 … 1000]" in text and "# ref_timeout [s; " in text


def test_a_samples_set_writes_as_before_and_a_partial_seconds_file_reads_the_defaults_in_seconds(tmp_path):
    assert "timing" not in PRESETS["tab4"].to_toml() and "timing" not in PRESETS["tab4"].to_dict()
    assert 'timing = "samples"' in PRESETS["tab4"].to_toml(annotated=True)
    path = tmp_path / "mine.toml"
    path.write_text('[filter]\nth_diff = 10\ntiming = "seconds"\n', encoding="utf-8")
    p = FilterParams.from_toml(path)  # the defaults (tab4) in seconds, th_diff in deg/s wherever timing stands
    assert (p.timing, p.th_gyro, p.th_norm, p.th_diff, p.mean_size, p.period) == ("seconds", 5.0, 1.0, 10.0, 1.0, 0.1)


def test_the_c_header_is_in_samples_at_its_sample_time():
    s = PRESETS["tab6"].in_seconds()
    text = s.to_c_header()
    assert 'given in seconds (timing = "seconds"): written here converted at SAMPLE_TIME 10 ms (100 Hz)' in text
    assert text.split("#ifndef", 1)[1] == PRESETS["tab6"].to_c_header().split("#ifndef", 1)[1]
    assert "#define YAW_FILTER_PERIOD            20 " in s.to_c_header(5)


def test_params_lists_both_timings_units(run, tmp_path):
    code, out, _ = run("params", "--json")
    assert code == 0
    rows = {r["name"]: r for r in json.loads(out)["parameters"]}
    assert (rows["th_gyro"]["unit"], rows["th_gyro"]["unit_seconds"]) == ("deg/period", "deg/s")
    assert (rows["mean_size"]["unit"], rows["mean_size"]["unit_seconds"]) == ("samples", "s")
    assert (rows["ref_timeout"]["unit_seconds"], rows["th_ref_norm"]["unit_seconds"]) == ("s", "G")
    path = tmp_path / "s.toml"
    path.write_text(_seconds("tab4").to_toml(), encoding="utf-8")
    code, out, _ = run("params", "--params", path)
    assert code == 0 and "tab4_s is in seconds" in out
    line = next(x for x in out.splitlines() if x.startswith("mean_size"))
    assert line.split()[:4] == ["mean_size", "s", "1", "1"]  # the defaults in seconds beside it


# ---- bit for bit at 100 Hz, on every shipped log and an emulated one -----------------------------
def _outputs(result) -> dict[str, bytes]:
    return {f"{r.filter}.{k}": np.ascontiguousarray(v).tobytes() for r in result.runs for k, v in r.outputs.items()}


@pytest.mark.parametrize("path", LOGS, ids=[p.stem for p in LOGS])
def test_presets_in_seconds_replay_bit_for_bit_on_every_shipped_log(path):
    log = load_log(path)
    assert sample_rate(log.t) == 100.0
    for name in ("tab4", "tab6"):
        samples = replay(log, FILTERS, PRESETS[name].replace(name="x"))
        seconds = replay(log, FILTERS, PRESETS[name].in_seconds().replace(name="x"))
        assert _outputs(seconds) == _outputs(samples)
        assert [r.scores for r in seconds.runs] == [r.scores for r in samples.runs]


@pytest.mark.parametrize("scenario", ["static_magnet", "flight"])  # flight: yaw control, chunks of a period
def test_the_emulator_firmware_runs_a_set_in_seconds_as_the_preset(scenario):
    from yawtune.emulator import emulate

    a = emulate(scenario, seed=3, duration=30.0, params=PRESETS["tab4"])
    b = emulate(scenario, seed=3, duration=30.0, params=PRESETS["tab4"].in_seconds())
    pd.testing.assert_frame_equal(a.data, b.data, check_exact=True)
    assert b.meta["firmware_params"]["timing"] == "seconds"
    ra, rb = replay(a, FILTERS), replay(b, FILTERS)  # the sidecar's set, converted on replay
    assert _outputs(ra) == _outputs(rb)


# ---- every command sees the converted set (a 200 Hz log) ------------------------------------------
@pytest.fixture(scope="module")
def log_200hz() -> Log:
    """logs/rotations.csv resampled to 200 Hz (linear interpolation of every column)."""
    src = load_log(REPO / "logs" / "rotations.csv")
    t = np.arange(src.t[0], src.t[-1], 0.005)
    data = {c: np.interp(t, src.t, src.data[c].to_numpy(dtype=float)) for c in src.columns if c != "t"}
    frame = pd.DataFrame({"t": t, **data})
    meta = {k: v for k, v in src.meta.items() if k in ("calibration",)}
    return Log(frame, source="rotations_200hz", meta=meta)


HAND_200 = FilterParams(th_gyro=0.5, th_norm=0.1, th_diff=0.2, mean_size=200, period=20, name="x")


def test_replay_runs_a_seconds_set_as_the_hand_converted_set(log_200hz):
    assert sample_rate(log_200hz.t) == 200.0
    assert PRESETS["tab4"].in_seconds().at_rate(200.0) == HAND_200
    seconds = replay(log_200hz, FILTERS, PRESETS["tab4"].in_seconds().replace(name="x"))
    hand = replay(log_200hz, FILTERS, HAND_200)
    assert _outputs(seconds) == _outputs(hand)
    assert [r.scores for r in seconds.runs] == [r.scores for r in hand.runs]
    run = seconds.to_json()["results"][-1]
    assert run["params"]["period"] == 20 and run["params_given"]["period"] == 0.1


def test_the_optimisers_evaluators_see_the_converted_set_per_log(log_200hz):
    from yawtune import tuning
    from yawtune.filters.batch import BatchEvaluator
    from yawtune.tuning.objective import Evaluator

    logs = [tuning.tuning_log(log_200hz, "200", "train"),
            tuning.tuning_log(load_log(REPO / "logs" / "rotations.csv"), "100", "train")]
    seconds = PRESETS["tab4"].in_seconds()
    ev = BatchEvaluator.from_logs(logs, "thesis", "rmse")
    got = ev.stats([seconds, PRESETS["tab6"]])
    # log 0 at 200 Hz: the hand-converted set; log 1 at 100 Hz: tab4 itself
    assert np.array_equal(got[0, 0], ev.stats([HAND_200])[0, 0])
    assert np.array_equal(got[0, 1], ev.stats([PRESETS["tab4"]])[0, 1])
    assert np.array_equal(got[1], ev.stats([PRESETS["tab6"]])[0])
    slow = Evaluator(logs, "thesis", "rmse")
    assert list(slow.values(seconds)) == list(ev.values([seconds])[0])
    assert slow.values(seconds) != slow.values(PRESETS["tab4"])  # the 200 Hz log runs another filter


def test_the_benchmark_runs_a_seconds_set_converted_at_broads_rate(tmp_path):
    from broad_synthetic import write_trials

    from yawtune.benchmark import benchmark_broad

    directory = write_trials(tmp_path, 2)
    seconds = PRESETS["tab4"].in_seconds().replace(name="tab4_s")
    hand = PRESETS["tab4"].in_seconds().at_rate(BROAD_RATE).replace(name="tab4_s")
    assert (hand.mean_size, hand.period) == (286, 29)
    a = benchmark_broad(directory, filters=["thesis[tab4_s]"], params=seconds)
    b = benchmark_broad(directory, filters=["thesis[tab4_s]"], params=hand)
    assert [t.heading_rmse for t in a.trials] == [t.heading_rmse for t in b.trials]
    c = benchmark_broad(directory, filters=["thesis[tab4]"])
    assert [t.heading_rmse for t in a.trials] != [t.heading_rmse for t in c.trials]


# ---- the optimiser's space in seconds -------------------------------------------------------------
def test_the_seconds_space_is_the_samples_space_at_100_hz():
    from yawtune.tuning.space import parse_space

    samples, seconds = parse_space(), parse_space(["timing=seconds"])
    assert seconds.base().at_rate(100.0) == samples.base()
    by_name = {r.name: r for r in seconds.ranges}
    for r in samples.ranges:
        s = by_name[r.name]
        lo = FilterParams().replace(**{r.name: r.low}) if r.name != "mean_size" else None
        if lo is not None:  # the thresholds: per second = per period · 100 Hz / 10 samples
            assert (s.low, s.high) == (r.low * 10, r.high * 10)
    assert (by_name["mean_size"].low, by_name["mean_size"].high, by_name["mean_size"].integer) == (0.01, 3.0, False)
    with pytest.raises(YawtuneError, match="counts samples; with items timing=seconds give the period in seconds"):
        parse_space(["timing=seconds"], period=10)


def test_optimise_tunes_in_seconds_and_writes_a_seconds_set(run, tmp_path, monkeypatch, log_200hz):
    from yawtune.emulator.engine import write_log

    monkeypatch.chdir(tmp_path)
    write_log(log_200hz, tmp_path / "r200.csv")
    code, out, err = run("optimise", "r200.csv", "--param", "timing=seconds", "--trials", "10", "--seed", "1",
                         "--storage", "s.db", "--study", "sec", "--out", "best.toml")
    assert code == 0, err
    assert "optimised (s)" in out and "a set marked (s): per second" in out
    best = FilterParams.from_toml(tmp_path / "best.toml")
    assert best.timing == "seconds" and best.period == 0.1
    assert isinstance(best.mean_size, float) and 0.01 <= best.mean_size <= 3.0
