"""The variants beyond the thesis (design §10), each on an emulated case built to show its
benefit, and the plain filter kept bit for bit with every variant off.

The cases are emulator scenarios registered for these tests only (the emulator's own
building blocks: test board, hand turns, magnets); the numbers asserted are measured on
seed 1 (and the margins leave room for the other seeds, measured: see each test)."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from yawtune.calibration import Calibration, fit_ellipsoid, hard_iron_minmax
from yawtune.emulator import emulate
from yawtune.emulator import builders as SB
from yawtune.emulator import scenarios as S
from yawtune.emulator.engine import _mag_tumble
from yawtune.emulator.fields import SMALL_MAGNET_MOMENT, Keyframes, Magnet, far_point
from yawtune.emulator.vehicle import QUAD_TEST, TEST_BOARD, Moves, VehicleIron
from yawtune.errors import YawtuneError
from yawtune.filters.params import VARIANT_SWITCHES, FilterParams
from yawtune.filters.thesis import VARIANTS, ThesisFilter, filter_steps
from yawtune.replay import PreparedLog
from yawtune.scoring import score_heading
from yawtune.tuning import Choice, parse_space

TAB4 = FilterParams.preset("tab4")
TAB6 = FilterParams.preset("tab6")


# ---- the emulated cases -----------------------------------------------------------------
def _build_turn_with_jolt(t, rng, psi0):
    """A slow turn (120° in 60 s, ≤ 3°/s: passes criterion 1) with a hand jolt of 5° in
    0.5 s in the middle: the test fails in the turn and the offset takes in the mean
    filter's lag."""
    s = SB._base(t, TEST_BOARD)
    SB._hand_yaw(s, t, Moves(((10.0, 60.0, 120.0), (35.0, 0.5, 5.0))))
    return s


def _build_long_not_ready(t, rng, psi0):
    """The strong-drift board (a wrong gyro bias, §5.2.2), undisturbed for 60 s, then a
    magnet brought to 6 cm every 3 s until 230 s: ~170 s in which the test keeps failing."""
    s = SB.build_strong_drift(t, rng, psi0)
    for k, t0 in enumerate(np.arange(62.0, 230.0, 3.0)):
        s.magnets.append(SB._magnet_visit(rng, t0, t0 + 1.0, distance=0.06, label=f"magnet {k}"))
    return s


def _build_creeping(t, rng, psi0):
    """A magnet that creeps from 1.5 m to 9 cm in 100 s (20–120 s) and stays: every
    period's change is far below th_norm and th_diff."""
    s = SB._base(t, TEST_BOARD)
    u = np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])
    path = Keyframes((20.0, 120.0), (far_point(40.0, 1.5, 0.02), far_point(40.0, 0.09, 0.02)))
    s.magnets.append(Magnet(moment=tuple(SMALL_MAGNET_MOMENT * u), path=path, label="creeping magnet"))
    return s


SOFT_VEHICLE = dataclasses.replace(QUAD_TEST, iron=VehicleIron(
    hard=QUAD_TEST.iron.hard, soft=((1.18, 0.06, 0.0), (0.06, 0.84, 0.03), (0.0, 0.03, 1.0))))


def _build_soft_iron(t, rng, psi0):
    """The quadrocopter turned through the compass by hand (§5.3.5) with a strong soft
    iron (±18 % on the horizontal axes, coupled): min/max cannot remove it."""
    s = SB.build_quad_calibration(t, rng, psi0)
    s.vehicle = SOFT_VEHICLE
    s.mag_calibration = "current"
    return s


CASES = {"v_turn_jolt": (_build_turn_with_jolt, 90.0, "test_board"),
         "v_long_not_ready": (_build_long_not_ready, 240.0, "test_board"),
         "v_creeping": (_build_creeping, 160.0, "test_board"),
         "v_soft_iron": (_build_soft_iron, 90.0, "quad_test")}


@pytest.fixture(scope="module")
def case():
    base = S.SCENARIOS["static"]
    saved = dict(S.SCENARIOS)
    for name, (build, duration, vehicle) in CASES.items():
        S.SCENARIOS[name] = dataclasses.replace(base, name=name, duration=duration, short_duration=duration,
                                                build=build, vehicle=vehicle)
    cache: dict = {}

    def get(name: str, seed: int = 1):
        if (name, seed) not in cache:
            cache[name, seed] = emulate(name, seed=seed)
        return cache[name, seed]

    yield get
    S.SCENARIOS.clear()
    S.SCENARIOS.update(saved)


def score(log, params: FilterParams, calibration: Calibration | None = None) -> tuple[dict, dict]:
    pl = PreparedLog(log, calibration)
    ref = pl.reference()
    out = filter_steps(pl.steps(params.tilt), params)
    return score_heading(pl.t, out["yaw"], out["ready"], ref), out


# ---- every variant off is the plain filter ----------------------------------------------
def _all_off_but_tuned(p: FilterParams) -> FilterParams:
    """Every switch explicitly off, every variant parameter far from its default."""
    return p.replace(bias_estimation=False, bias_gain=0.3, bias_max=0.17, lag_align=False, guard=False,
                     guard_rate=0.001, ref_criterion=False, th_ref_norm=0.003, th_ref_dip=0.4, ref_gain=0.04,
                     ref_timeout=7, mean_reset=False, trust_weight="gyro", sum_db="absolute", blend="thesis",
                     tau_mag=0.37, gate=True)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_every_variant_off_is_the_plain_filter_bit_for_bit(variant):
    log = emulate("rotations_magnet", seed=3)
    steps = PreparedLog(log).steps("corrected")
    for base in (TAB4, FilterParams.preset("tab5").replace(mean_size=37, period=7, hold=True, heading="absolute")):
        plain = filter_steps(steps, base, variant)
        off = filter_steps(steps, _all_off_but_tuned(base), variant)
        assert set(off) == set(plain)  # no guard_trips column when the guard is off
        for k in plain:
            assert plain[k].dtype == off[k].dtype
            assert plain[k].tobytes() == off[k].tobytes(), k


def test_variants_switch_on_one_at_a_time_and_change_the_result():
    steps = PreparedLog(emulate("rotations_magnet", seed=3)).steps("corrected")
    # thresholds where each variant has something to change (signed sums matter when the
    # noise alone stays below th_norm)
    extra = {"sum_db": {"th_norm": 0.05}, "ref_criterion": {"th_ref_norm": 0.01}}
    for name in VARIANT_SWITCHES:
        base = TAB4.replace(**extra.get(name, {}))
        on = {"trust_weight": "mag", "sum_db": "signed", "blend": "time_constant"}.get(name, "true")
        p = base.with_settings([f"{name}={on}"])
        assert p.variants_on == (name,)
        assert not np.array_equal(filter_steps(steps, p)["yaw"], filter_steps(steps, base)["yaw"]), name


def test_chunked_with_every_variant_on_equals_one_pass():
    log = emulate("rotations_magnet", seed=2)
    pl = PreparedLog(log)
    p = TAB4.replace(bias_estimation=True, lag_align=True, guard=True, ref_criterion=True, mean_reset=True,
                     trust_weight="mag", sum_db="signed", ref_timeout=30)
    cal = dataclasses.replace(pl.calibration, gyro_bias=pl.bias)
    one = ThesisFilter(p, cal).update(pl.t, pl.gyro, pl.mag, pl.roll, pl.pitch)
    f = ThesisFilter(p, cal)
    parts = [f.update(pl.t[a:a + 777], pl.gyro[a:a + 777], pl.mag[a:a + 777], pl.roll[a:a + 777],
                      pl.pitch[a:a + 777]) for a in range(0, len(pl), 777)]
    for k in one:
        assert np.array_equal(one[k], np.concatenate([q[k] for q in parts])), k
    assert f.state.guard_trips == one["guard_trips"][-1] > 0
    assert f.state.ref_norm > 0.3  # G, the learned Earth field


# ---- each variant on its case -----------------------------------------------------------
def test_bias_estimation_de_drifts_a_long_not_ready_phase(case):
    # measured, seeds 1/2/3: RMSE 8.04/8.26/9.90° plain → 0.45/0.50/0.35° with the estimate,
    # drift 15.8/−15.1/18.5° → −0.73/−0.15/−0.57°
    plain, _ = score(case("v_long_not_ready"), TAB4)
    est, _ = score(case("v_long_not_ready"), TAB4.replace(bias_estimation=True))
    assert plain["rmse"] > 7.0
    assert est["rmse"] < 0.1 * plain["rmse"]
    assert abs(est["drift"]) < 0.1 * abs(plain["drift"])


def test_lag_alignment_keeps_the_lag_out_of_the_offset(case):
    # measured, seeds 1/2/3: RMSE 1.30/1.32/0.98° plain → 0.61/0.33/1.03° aligned (seed 3:
    # no gain, the jolt fails there only when the mean filter has nearly caught up)
    plain, po = score(case("v_turn_jolt"), TAB4)
    aligned, _ = score(case("v_turn_jolt"), TAB4.replace(lag_align=True))
    assert (po["failed"] == 1).any()  # the jolt fails criterion 1 in the turn
    assert aligned["rmse"] < 0.6 * plain["rmse"]


def test_reference_criterion_catches_a_creeping_disturbance(case):
    # measured, seeds 1/2/3: RMSE 5.00/5.30/5.02° plain → 0.44/0.50/0.53° with the criterion
    p = TAB4.replace(ref_criterion=True, th_ref_norm=0.02, th_ref_dip=1.0)
    plain, po = score(case("v_creeping"), TAB4)
    ref, ro = score(case("v_creeping"), p)
    assert plain["rmse"] > 4.0
    assert ref["rmse"] < 0.15 * plain["rmse"]
    assert (ro["failed"] == 4).any() and not (po["failed"] == 4).any()


def test_worst_case_guard_on_the_free_flight_of_5_4_2():
    # the §5.4.2 flight (tab6): filtered worse than the gyro alone; measured, seeds 1/2/3:
    # plain 3.43/7.21/5.47°, gyro 1.31/1.62/0.36°, guard_rate 0.002: 1.90/1.58/0.26°
    log = emulate("flight", seed=1)
    plain, po = score(log, TAB6)
    guarded, go = score(log, TAB6.replace(guard=True, guard_rate=0.002))
    assert guarded["rmse"] < 0.6 * plain["rmse"]
    trips = go["guard_trips"]
    assert trips[-1] > 1000 and np.all(np.diff(trips) >= 0)
    # the bound itself: per period the heading leaves the gyro heading by ≤ guard_rate
    period = TAB6.period
    ends = np.arange(period - 1, len(log), period)
    departure = np.diff((go["yaw"] - go["yaw_gyro"])[ends])
    assert np.abs(departure).max() <= 0.002 + 1e-9


def test_guard_trips_are_scored_by_replay():
    from yawtune.replay import replay

    r = replay(emulate("flight_static", seed=1), ["thesis"], TAB6.replace(guard=True, guard_rate=0.0005))
    assert r.runs[0].scores["guard_trips"] > 0


def test_ellipsoid_fit_removes_the_soft_iron_error(case):
    # measured, seeds 1/2/3: magnetic heading RMS 7.2/7.6/8.4° (min/max) → 1.1/1.1/1.1° (ellipsoid)
    log = case("v_soft_iron")
    tumble = _mag_tumble(SOFT_VEHICLE, np.random.default_rng(1))
    hard, soft, _ = fit_ellipsoid(tumble)
    bias = log.calibration().gyro_bias
    errors = {}
    for name, cal in (("minmax", Calibration(gyro_bias=bias, hard_iron=hard_iron_minmax(tumble))),
                      ("ellipsoid", Calibration(gyro_bias=bias, hard_iron=hard, soft_iron=soft))):
        pl = PreparedLog(log, cal)
        e = pl.steps("corrected").mag_heading - pl.reference().values
        e = (e - np.median(e) + 180.0) % 360.0 - 180.0
        errors[name] = float(np.sqrt(np.mean(e ** 2)))
    assert errors["minmax"] > 5.0
    assert errors["ellipsoid"] < 0.25 * errors["minmax"]


# ---- the readings where the thesis contradicts itself -------------------------------------
def test_mean_reset_empties_the_mean_filter_on_a_failed_test():
    from yawtune.filters.thesis import SensorSteps

    # a 20° step of the magnetic heading at sample 52 (N = 10, period 5): plain, the first
    # test after the wait compares with a mean that still holds pre-step samples and fails
    # again; with the reset, the mean holds only new samples and the test passes.
    n = 200
    psi = np.where(np.arange(n) >= 52, 20.0, 0.0)
    steps = SensorSteps(np.zeros(n), psi, np.zeros(n))
    p = TAB4.replace(mean_size=10, period=5)
    plain = filter_steps(steps, p)
    reset = filter_steps(steps, p.replace(mean_reset=True))
    ends = np.arange(4, n, 5)
    assert int((plain["failed"][ends] == 3).sum()) == 2
    assert int((reset["failed"][ends] == 3).sum()) == 1


def test_trust_weight_mag_damps_the_magnetometer_after_a_disturbance():
    from yawtune.filters.thesis import SensorSteps

    # magnetometer 1° off the gyro after the start: Glg. 18 as printed (trust scales α)
    # takes the magnetometer at full weight at once; the §4.2.2 reading moves in by trust
    n = 300
    steps = SensorSteps(np.zeros(n), np.full(n, 0.0), np.zeros(n))
    p = TAB4.replace(mean_size=10, period=10, alpha_max=0.1)
    g = filter_steps(steps, p)
    m = filter_steps(steps, p.replace(trust_weight="mag"))
    # the first passed test: trust 0 → α = 0 (magnetometer) vs α = 1 (gyro)
    first = int(np.argmax(g["passed"]))
    assert g["alpha"][first] == 0.0 and m["alpha"][first] == 1.0


def test_sum_db_signed_lets_a_change_and_its_return_cancel():
    from yawtune.filters.thesis import SensorSteps

    # |B| goes up 0.3 G and back within one period: absolute Σ|ΔB| = 0.6 fails criterion 2,
    # the signed sum is 0 and passes
    n = 100
    norm = np.full(n, 0.5)
    norm[43:45] = 0.8
    d = np.abs(np.diff(norm, prepend=norm[0]))
    steps = SensorSteps(d, np.zeros(n), np.zeros(n), norm, np.zeros(n))
    p = TAB4.replace(mean_size=10, period=10)
    assert filter_steps(steps, p)["failed"][49] == 2
    assert filter_steps(steps, p.replace(sum_db="signed"))["failed"][49] == 0


# ---- parameters: CLI, TOML, validation, search space -------------------------------------
def test_variant_parameters_are_validated():
    for bad in ({"bias_gain": 0.0}, {"guard_rate": -1.0}, {"th_ref_norm": 0.0}, {"trust_weight": "alpha"},
                {"sum_db": "abs"}, {"ref_timeout": -1}):
        with pytest.raises(YawtuneError, match=next(iter(bad))):
            TAB4.replace(**bad)
    with pytest.raises(YawtuneError, match="ref_criterion"):
        filter_steps(__import__("yawtune.filters.thesis", fromlist=["SensorSteps"]).SensorSteps(
            np.zeros(3), np.zeros(3), np.zeros(3)), TAB4.replace(ref_criterion=True))


def test_variants_from_toml_and_the_cli(tmp_path):
    p = TAB4.replace(bias_estimation=True, guard=True, guard_rate=0.01, trust_weight="mag", name="v")
    path = tmp_path / "v.toml"
    path.write_text(p.to_toml())
    assert FilterParams.from_toml(path) == p
    out = subprocess.run([sys.executable, "-m", "yawtune", "replay", "logs/flight_static.csv", "--json", "-f",
                          "thesis", "--params", str(path), "--set", "lag_align=true"],
                         capture_output=True, text=True, check=True)
    res = json.loads(out.stdout)["results"][0]
    assert res["params"]["lag_align"] is True and res["params"]["guard_rate"] == 0.01
    assert "guard_trips" in res["scores"]
    bad = subprocess.run([sys.executable, "-m", "yawtune", "replay", "logs/flight_static.csv", "--set",
                          "guard=maybe"], capture_output=True, text=True)
    assert bad.returncode != 0 and "guard" in bad.stderr and "Traceback" not in bad.stderr


def test_search_space_of_the_variants():
    space = parse_space(["variants=all", "guard_rate=0.001:0.1", "mean_reset=false"])
    choices = {r.name: r.choices for r in space.ranges if isinstance(r, Choice)}
    assert choices == {"bias_estimation": (False, True), "lag_align": (False, True), "guard": (False, True),
                       "ref_criterion": (False, True), "trust_weight": ("gyro", "mag"),
                       "sum_db": ("absolute", "signed"), "blend": ("thesis", "time_constant"),
                       "gate": (False, True)}
    assert {r.name for r in space.ranges} >= {"bias_gain", "th_ref_dip", "ref_timeout", "tau_mag"}
    assert next(r for r in space.ranges if r.name == "guard_rate").high == 0.1
    assert dict(space.fixed)["mean_reset"] is False
    one = parse_space(["trust_weight=gyro|mag"])
    assert [r.name for r in one.ranges if isinstance(r, Choice)] == ["trust_weight"]
    for bad in (["variants=nope"], ["th_gyro=0.1|0.2"], ["guard=true|true"]):
        with pytest.raises(YawtuneError):
            parse_space(bad)
