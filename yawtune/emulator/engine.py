"""Run a scenario: physics, calibration, firmware and control loop → a :class:`Log`.

Order of a run (all seeded from ``(seed, scenario name)``):

1. the scenario lays out the run on the 100 Hz log grid (:mod:`.scenarios`);
2. sensor errors are generated over the calibration window *and* the log (the warm-up
   and the bias processes run through both, so the residual bias is physical);
3. before the log the firmware calibrates: gyro bias = mean of 2000 samples at rest
   (the vehicle may creep meanwhile, :data:`Setup.cal_rotation`), hard iron = min/max
   over a calibration rotation made with the vehicle's own iron present;
4. the log: chunk by chunk (one filter period), the compiled physics makes the true yaw
   and the raw readings, the firmware filters them, and the yaw controller acts on the
   estimate it is set to hold — the next chunk's truth depends on it;
5. the telemetry: raw readings, the firmware's roll/pitch and filter outputs, the truth,
   and a sidecar with everything needed to replay and to judge the run.
"""

from __future__ import annotations

import math
import zlib
from pathlib import Path

import numpy as np
import pandas as pd

from ..calibration import BIAS_SAMPLES, Calibration
from ..errors import YawtuneError
from ..filters.params import FilterParams
from ..log import Log
from ._params import document, sources
from .fields import WUERZBURG_2014, external_field, motor_fields
from .firmware import OUTPUT_DECIMALS, AttitudeFilter, Firmware, calibrate, filter_mode
from .scenarios import ASSUMPTIONS, SCENARIOS, Scenario, get_scenario
from .sensors import (SENSOR_SOURCE_OVERRIDES, acc_error, gyro_error, mag_reading, mag_sample_lag, quantise_acc,
                      quantise_gyro, temperature_rise)
from . import sensors as _sensors
from .vehicle import (HAND_DAMPING, HAND_STIFFNESS, TEST_BOARD, VEHICLE_SOURCES, Moves, Plant, Vehicle, YawControl,
                      calibration_tumble, euler_rates_to_body, ou_process, specific_force_body)

DT = 0.01                    # s, firmware SAMPLE_TIME 10 (design §2.1)
RATE = 100                   # Hz
MAX_DURATION = 3600.0        # s
MIN_DURATION = 1.0           # s
DISTURBED_THRESHOLD = 0.005  # G: external field above which truth_disturbed = 1 (≈1.4° at 0.202 G)
TRUTH_DECIMALS = 5           # deg resolution of the truth columns (0.04 arcsec)
TUMBLE_PLANE_ERROR = {"test_board": 10.0, "quad_test": 20.0, "flight_quad": 20.0}  # deg, by hand (assumption;
# the thesis finds calibrating on the vehicle hard, §6.2)
FORMAT = 1


def _streams(seed: int, name: str) -> dict[str, np.random.Generator]:
    """Independent generators per purpose, so that changing one model (or the duration)
    does not reshuffle the others."""
    keys = ("run", "scenario", "gyro", "acc", "mag", "motors", "calibration", "control")
    root = np.random.SeedSequence([int(seed), zlib.crc32(name.encode("utf-8"))])
    return {k: np.random.default_rng(s) for k, s in zip(keys, root.spawn(len(keys)), strict=True)}


def _check_seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise YawtuneError("the seed must be a non-negative integer", param="seed", value=repr(seed))
    return int(seed)


def _check_duration(sc: Scenario, duration) -> float:
    if duration is None:
        return sc.duration
    try:
        d = float(duration)
    except (TypeError, ValueError):
        raise YawtuneError("give a number of seconds", param="duration", value=repr(duration)) from None
    if not math.isfinite(d) or not (MIN_DURATION <= d <= MAX_DURATION):
        raise YawtuneError(f"give a number of seconds from {MIN_DURATION:g} "
                           f"to {MAX_DURATION:g} (the scenario {sc.name!r} lasts {sc.duration:g} s)",
                           param="duration", value=repr(duration))
    return d


def _at_mag_instants(x: np.ndarray, frac: np.ndarray) -> np.ndarray:
    """Linear interpolation of a grid signal x (n,) or (n, k) to the magnetometer's
    sample instants, ``frac`` (n,) sample periods before each grid point."""
    prev = np.concatenate([x[:1], x[:-1]], axis=0)
    f = frac if x.ndim == 1 else frac[:, None]
    return x - f * (x - prev)


def _mag_tumble(vehicle: Vehicle, rng: np.random.Generator) -> np.ndarray:
    """Readings (m, 3) G of an emulated min/max calibration rotation of ``vehicle`` in the
    Earth field (motors off, no other bodies), with its iron, noise and digits."""
    r_nb = calibration_tumble(rng, TUMBLE_PLANE_ERROR.get(vehicle.name, 15.0), dt=DT)
    b_body = np.einsum("nji,j->ni", r_nb, WUERZBURG_2014.ned)
    b = vehicle.iron.apply(b_body) + rng.standard_normal(b_body.shape) * vehicle.mag.noise
    return mag_reading(b, vehicle.mag)


def _emulator_meta(vehicle: Vehicle, run: dict, ideal: bool) -> dict:
    src = {f"vehicle.{k}": v for k, v in sources(vehicle).items()}
    for attr in ("gyro", "acc", "mag"):
        spec = getattr(vehicle, attr)
        for const, over in SENSOR_SOURCE_OVERRIDES.items():
            if spec is getattr(_sensors, const):
                for k, v in over.items():
                    key = f"vehicle.{attr}.{k}"
                    unit = src.get(key, " — ").split(" — ")[0]
                    src[key] = f"{unit} — {v}"
    for k, v in VEHICLE_SOURCES.items():
        if k.startswith(vehicle.name + "."):
            src["vehicle." + k.split(".", 1)[1]] = f"G (hard), – (soft) — {v}"
    src.update({f"earth.{k}": v for k, v in sources(WUERZBURG_2014).items()})
    src.update({f"firmware.attitude.{k}": v for k, v in sources(AttitudeFilter()).items()})
    src["timing"] = "s — design §2.1: SAMPLE_TIME 10 ms, BIAS_SAMPLES 2000 (the calibration precedes the log)"
    src["tumble_plane_error_deg"] = ("deg — assumption: by hand, the min/max calibration turns miss the "
                                     "magnetic meridian by up to this (on the vehicle more, §6.2)")
    src["hand"] = f"{HAND_STIFFNESS:g} 1/s², {HAND_DAMPING:g} 1/s — assumption: a hand overpowers the yaw control"
    layout = {}
    for k, (value, unit, source) in ASSUMPTIONS.items():
        layout[k] = value
        src[f"layout.{k}"] = f"{unit} — {source}"
    return {"format": FORMAT, "ideal": ideal, "sample_time": DT, "vehicle": document(vehicle),
            "earth": document(WUERZBURG_2014), "attitude_filter": document(AttitudeFilter()),
            "disturbed_threshold_G": DISTURBED_THRESHOLD, "tumble_plane_error_deg": TUMBLE_PLANE_ERROR,
            "hand": {"stiffness": HAND_STIFFNESS, "damping": HAND_DAMPING}, "layout": layout,
            "run": run, "sources": src}


def controlled_yaw(sc, control_yaw: str = "scenario") -> str | None:
    """The yaw the controller of scenario ``sc`` holds under ``control_yaw`` (as
    :func:`emulate` takes it): 'filtered', 'unfiltered' or None (no yaw control)."""
    if control_yaw == "scenario":
        return sc.control_yaw
    if control_yaw not in ("filtered", "unfiltered") or sc.control_yaw is None:
        raise YawtuneError(f"control_yaw {control_yaw!r}: give 'scenario', 'filtered' or 'unfiltered' for a "
                           f"scenario with yaw control ({sc.name!r} has {sc.control_yaw!r})")
    return control_yaw


def emulate(name: str, seed: int = 0, duration: float | None = None, *, params: FilterParams | None = None,
            ideal: bool = False, control_yaw: str | None = "scenario") -> Log:
    """Emulate scenario ``name`` → a :class:`~yawtune.log.Log` in canonical units, with
    the sidecar metadata in ``log.meta`` (see :func:`write_log`).

    seed      non-negative int; the same seed gives the same log, bit for bit
    duration  s (default: the scenario's, as in the thesis); events after it do not happen
    params    the firmware's filter parameters (default: the scenario's thesis preset)
    ideal     noise-free, error-free sensors and perfect calibration, Earth field only,
              no sampling delay — for checks of the geometry (tilt compensation)
    control_yaw  which yaw the controller holds: 'scenario' (the scenario's, default),
              'filtered' or 'unfiltered' — a counterfactual run of the same physics and
              seed (e.g. the flight under unfiltered control, to see what the
              controller's reaction to filter jumps does); only for scenarios with yaw control
    """
    sc = get_scenario(name)
    seed = _check_seed(seed)
    dur = _check_duration(sc, duration)
    params = params if params is not None else FilterParams.preset(sc.preset)
    n = int(round(dur * RATE))
    t = np.arange(n) / RATE
    rng = _streams(seed, name)
    psi0 = float(rng["run"].uniform(0.0, 360.0))
    warm_draw = float(rng["run"].standard_normal())
    setup = sc.build(t, rng["scenario"], psi0)
    v = setup.vehicle
    q = not ideal

    # ---- sensor errors over calibration window + log --------------------------------------
    n_cal = BIAS_SAMPLES
    t_all = np.arange(-n_cal, n) / RATE
    t_on = -n_cal * DT - v.warmup.boot
    warm_scale = max(0.0, 1.0 + v.warmup.scatter * warm_draw)
    temp = temperature_rise(t_all - t_on, v.warmup, warm_scale)
    ref = v.motors.reference_throttle if v.motors else 1.0
    vib = np.concatenate([np.zeros(n_cal), (setup.throttle / ref) ** 2])
    gerr = gyro_error(v.gyro, n_cal + n, DT, temp, vib, rng["gyro"])
    aerr = acc_error(v.acc, n_cal + n, DT, temp, vib, np.asarray(v.acc_offset), rng["acc"])
    if ideal:
        gerr[:] = 0.0
        aerr[:] = 0.0

    # ---- calibration before the log -------------------------------------------------------
    level_r, level_p = setup.roll[0], setup.pitch[0]
    t_cal = t_all[:n_cal]
    cal_moves = Moves(((-17.0, 15.0, setup.cal_rotation),)) if setup.cal_rotation else Moves()
    z = np.zeros(n_cal)
    rates_cal = euler_rates_to_body(z, z, cal_moves.rate(t_cal), np.full(n_cal, level_r), np.full(n_cal, level_p))
    gyro_cal = rates_cal + gerr[:n_cal]
    f_cal = specific_force_body(np.full(n_cal, level_r), np.full(n_cal, level_p), np.zeros((n_cal, 3)))
    acc_cal = f_cal + aerr[:n_cal]
    if q:
        gyro_cal = quantise_gyro(gyro_cal, v.gyro)
        acc_cal = quantise_acc(acc_cal, v.acc)
    tumble_current = _mag_tumble(v, rng["calibration"])
    tumble_old = _mag_tumble(TEST_BOARD, rng["calibration"])
    if ideal:
        cal_current = cal_old = Calibration(gyro_bias=np.zeros(3), hard_iron=np.zeros(3))
    else:
        cal_current = calibrate(gyro_cal, tumble_current)
        cal_old = calibrate(gyro_cal, tumble_old)
    calibration = cal_old if setup.mag_calibration == "old" else cal_current

    # ---- the log's physics ----------------------------------------------------------------
    lag = np.zeros(n) if ideal else mag_sample_lag(n, DT, v.mag, rng["mag"])
    frac = lag / DT
    pos_m = _at_mag_instants(setup.position, frac)
    if ideal:
        b_ext = np.zeros((n, 3))
    else:
        b_ext = external_field(t - lag, pos_m, WUERZBURG_2014, setup.magnets, setup.tools, setup.fixed)
    disturbed = np.linalg.norm(b_ext, axis=1) > DISTURBED_THRESHOLD
    b_world = np.ascontiguousarray(WUERZBURG_2014.ned[None, :] + b_ext)
    mag_noise = rng["mag"].standard_normal((n, 3)) * (0.0 if ideal else v.mag.noise)
    if v.motors is not None and not ideal and np.any(setup.throttle > 0):
        ac, dc, _ = motor_fields(v.motors, t, lag, setup.throttle, v.mag.sigma_axes(), rng["motors"])
        b_motor = ac + dc
    else:
        b_motor = np.zeros((n, 3))
    ctrl = v.yaw_control or YawControl()
    torque = ou_process(n, DT, ctrl.torque_noise, ctrl.torque_tau, rng["control"])
    torque *= np.clip(setup.throttle / ref, 0.0, 1.0)
    if ideal:
        torque[:] = 0.0
    plant = Plant(dt=DT, dynamic=setup.dynamic, prescribed=psi0 + setup.yaw, prescribed_rate=setup.yaw_rate,
                  roll=setup.roll, pitch=setup.pitch, droll=setup.droll, dpitch=setup.dpitch,
                  roll_m=_at_mag_instants(setup.roll, frac), pitch_m=_at_mag_instants(setup.pitch, frac),
                  lag_frac=frac, gyro_err=np.ascontiguousarray(gerr[n_cal:]), b_world=b_world,
                  b_motor=b_motor, mag_noise=mag_noise, ctrl_on=setup.ctrl_on, hand_on=setup.hand_on,
                  hand_target=setup.hand_target, hand_relative=setup.hand_relative, torque=torque, vehicle=v,
                  quantise=q)
    acc = specific_force_body(setup.roll, setup.pitch, setup.accel) + aerr[n_cal:]
    if q:
        acc = quantise_acc(acc, v.acc)
    acc = np.ascontiguousarray(acc)

    # ---- firmware and control loop --------------------------------------------------------
    fw = Firmware(params, calibration, AttitudeFilter(), acc_cal.mean(axis=0), DT)
    control = controlled_yaw(sc, control_yaw)
    key = {"filtered": "yaw", "unfiltered": "yaw_gyro"}.get(control or "")
    # the firmware's period in samples (a set in seconds runs converted at 1/DT: Firmware)
    chunk = fw.yaw_filter.params.period if (setup.dynamic and key) else n
    from ._loop import ESTIMATE_FILTERED, ESTIMATE_NONE, ESTIMATE_UNFILTERED, run_loop

    estimate = {"yaw": ESTIMATE_FILTERED, "yaw_gyro": ESTIMATE_UNFILTERED}.get(key or "", ESTIMATE_NONE)
    fo = run_loop(plant, fw, t, acc, chunk, estimate)

    # ---- telemetry ------------------------------------------------------------------------
    cols = {"t": t}
    for j, ax in enumerate("xyz"):
        cols[f"gyro_{ax}"] = plant.out_gyro[:, j]
    for j, ax in enumerate("xyz"):
        cols[f"mag_{ax}"] = plant.out_mag[:, j]
    for j, ax in enumerate("xyz"):
        cols[f"acc_{ax}"] = acc[:, j]
    cols["roll"] = fo["roll"]
    cols["pitch"] = fo["pitch"]
    cols["yaw_unfiltered"] = np.round(fo["yaw_gyro"], OUTPUT_DECIMALS)
    cols["yaw_filtered"] = np.round(fo["yaw"], OUTPUT_DECIMALS)
    cols["mag_angle"] = np.round(fo["mag_angle"], OUTPUT_DECIMALS)
    cols["filter_mode"] = filter_mode(fo["passed"], fo["failed"])
    cols["trust"] = np.round(fo["trust"], 9)
    cols["truth_yaw"] = np.round(plant.out_psi, TRUTH_DECIMALS)
    cols["truth_pitch"] = np.round(setup.pitch, TRUTH_DECIMALS)
    cols["truth_roll"] = np.round(setup.roll, TRUTH_DECIMALS)
    cols["truth_disturbed"] = disturbed.astype(np.float64)
    df = pd.DataFrame(cols)

    run = {"initial_heading_deg": psi0, "warmup_scale": warm_scale, "calibration_rotation_deg": setup.cal_rotation,
           "mag_calibration": setup.mag_calibration,
           "bodies": [_body_meta(b) for b in (*setup.magnets, *setup.tools, *setup.fixed)]}
    meta = {
        "scenario": {**sc.summary(), "duration": dur, "nominal_duration": sc.duration,
                     "events": [{"label": e[0], "t0": float(e[1]), "t1": float(e[2])} for e in setup.events
                                if e[1] < dur]},
        "seed": seed,
        "calibration": calibration.to_dict(),
        "calibrations": {"firmware": setup.mag_calibration, "current": cal_current.to_dict(),
                         "old": cal_old.to_dict(),
                         "note": "old = the calibration of §5.2 (test board, without the vehicle's iron)"},
        "firmware_params": params.to_dict(),
        "firmware": {"control_yaw": control, "preset": sc.preset, "sample_time": DT,
                     "bias_samples": BIAS_SAMPLES, "filter_period_s": fw.yaw_filter.params.period * DT,
                     "output_decimals": OUTPUT_DECIMALS,
                     "filter_mode": {"0": "not ready", "1": "failed test", "2": "passed"}},
        "emulator": _emulator_meta(v, run, ideal),
        "declination": WUERZBURG_2014.declination,
        "truth": {"yaw": "true heading from magnetic north, deg, continuous", "decimals": TRUTH_DECIMALS,
                  "disturbed": f"|external field| > {DISTURBED_THRESHOLD} G at the sensor"},
    }
    return Log(df, source=f"emulated:{name}:seed{seed}", meta=meta)


def _body_meta(b) -> dict:
    """A magnet, tool or fixed dipole for the sidecar (paths are not serialised)."""
    d = {"kind": type(b).__name__, "label": getattr(b, "label", "")}
    for k in ("volume", "chi_axial", "chi_transverse", "axis", "remanent", "position"):
        if hasattr(b, k):
            val = getattr(b, k)
            d[k] = [float(x) for x in val] if isinstance(val, (tuple, list, np.ndarray)) else float(val)
    m = b.moment(WUERZBURG_2014.ned) if callable(getattr(b, "moment", None)) else getattr(b, "moment", None)
    if m is not None:
        d["moment_Am2"] = [float(x) for x in m]
    return d


def write_log(log: Log, path, dialect: str = "de") -> Path:
    """Write an emulated log as I8QuatPlay CSV plus its JSON sidecar."""
    from ..io.i8quatplay import write_i8quatplay

    return write_i8quatplay(log, path, dialect=dialect)


def write_all(directory, seed: int = 0, dialect: str = "de", short: bool = True) -> list[Path]:
    """Emulate every scenario into ``directory`` as ``<name>.csv`` + ``<name>.yawtune.json``;
    ``short`` uses each scenario's short duration (the shipped logs/)."""
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise YawtuneError("not a directory", param="directory", value=directory)
    from ..fileio import unwritable_reason

    reason = unwritable_reason(directory / f"{next(iter(SCENARIOS))}.csv")
    if reason:
        raise YawtuneError(f"cannot write into it ({reason})", param="directory", value=directory)
    paths = []
    for sc in SCENARIOS.values():
        log = emulate(sc.name, seed=seed, duration=sc.short_duration if short else None)
        paths.append(write_log(log, directory / f"{sc.name}.csv", dialect=dialect))
    return paths
