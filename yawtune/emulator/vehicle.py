"""Motion and the vehicles: the test board, the tethered test quadrocopter (§5.3), the
flight quadrocopter (§5.4); their yaw control and the compiled physics step.

Motion is given as profiles of minimum-jerk moves (a hand turning the sensor, a pilot's
roll/pitch set points), Ornstein–Uhlenbeck wobble, and — when the yaw controller flies
the vehicle — integrated yaw dynamics::

    ψ̈ = k_rate·(r_cmd − r̂) − c·ψ̇ + τ_noise (+ a hand's spring k_h·(ψ_hand − ψ) − d_h·ψ̇)
    r_cmd = clip(k_heading·(0 − ψ̂), ±r_max)

where ψ̂ is the yaw estimate the firmware uses for control — the unfiltered yaw in the
thesis's DEBUG mode (§5.3.1), the filtered one otherwise — and r̂ the bias-corrected
gyro z rate. The controller holds ψ̂ at its start value, so the true yaw ψ follows the
estimate's error: ψ ≈ −(ψ̂ − ψ).

:func:`advance` is the per-sample physics (compiled): from the true attitude it makes the
body rates, the gyro and magnetometer readings, and steps the yaw dynamics; the engine
calls it chunk by chunk, between two runs of the firmware.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from ._params import P
from .fields import MotorSpec, VehicleIron, minjerk, minjerk_rate
from .sensors import (
    GYRO_DECIMALS,
    L3G4200D,
    L3G4200D_ON_QUAD,
    LSM303DLHC_ACC,
    LSM303DLHC_MAG,
    MAG_DECIMALS,
    MPU6050_ACC,
    MPU6050_GYRO,
    AccSpec,
    GyroSpec,
    MagSpec,
    Warmup,
)

_D2R = math.pi / 180.0
HAND_STIFFNESS = 200.0  # 1/s², assumption: a hand turning the vehicle overpowers its yaw control
HAND_DAMPING = 30.0  # 1/s, assumption


# ---- motion profiles ---------------------------------------------------------------------
@dataclass(frozen=True)
class Moves:
    """A sum of minimum-jerk moves ((t0 s, duration s, change deg), …) — e.g. a hand
    turning the sensor, or a pilot moving a set point."""

    moves: tuple[tuple[float, float, float], ...] = ()

    def value(self, t) -> np.ndarray:
        """(n,) deg: accumulated change at ``t`` (n,) s."""
        t = np.asarray(t, dtype=np.float64)
        out = np.zeros(t.shape)
        for t0, dur, d in self.moves:
            out += d * minjerk((t - t0) / dur)
        return out

    def rate(self, t) -> np.ndarray:
        """(n,) deg/s."""
        t = np.asarray(t, dtype=np.float64)
        out = np.zeros(t.shape)
        for t0, dur, d in self.moves:
            out += d / dur * minjerk_rate((t - t0) / dur)
        return out


def ou_process(n: int, dt: float, sigma: float, tau: float, rng: np.random.Generator) -> np.ndarray:
    """(n,) stationary Ornstein–Uhlenbeck process of RMS ``sigma`` and time constant ``tau``."""
    from ._iir import lfilter  # numba loads with the first emulation, not the listing

    if sigma == 0.0 or n == 0:
        return np.zeros(n)
    a = math.exp(-dt / tau)
    x0 = rng.standard_normal() * sigma
    drive = rng.standard_normal(n) * sigma * math.sqrt(1.0 - a * a)
    return lfilter([1.0], [1.0, -a], drive, zi=[a * x0])


# ---- vehicles ----------------------------------------------------------------------------
@dataclass(frozen=True)
class YawControl:
    """Heading hold of the quadrocopter firmware (a P heading loop around a P rate loop)."""

    k_heading: float = P(1.5, "1/s", "assumption: heading loop gain")
    k_rate: float = P(8.0, "1/s", "assumption: rate loop gain (per unit of inertia)")
    damping: float = P(1.0, "1/s", "assumption: aerodynamic yaw damping")
    max_rate: float = P(60.0, "deg/s", "assumption: commanded yaw rate limit")
    torque_noise: float = P(
        4.0, "deg/s²", "assumption: RMS yaw disturbance (prop wash, motor asymmetry) with the motors on"
    )
    torque_tau: float = P(0.3, "s", "assumption: its correlation time")
    ground_damping: float = P(50.0, "1/s", "assumption: friction holding the yaw with the motors off")


@dataclass(frozen=True)
class Vehicle:
    """One piece of test hardware: its sensors, iron, motors and control."""

    name: str
    description: str
    gyro: GyroSpec
    acc: AccSpec
    mag: MagSpec
    iron: VehicleIron
    acc_offset: tuple[float, float, float] = P(
        (0.0, 0.0, 0.0), "g", "assumption: residual accelerometer offset of this hardware after calibration"
    )
    level: tuple[float, float] = P((0.0, 0.0), "deg", "assumption: (roll, pitch) at rest on its support")
    motors: MotorSpec | None = None
    yaw_control: YawControl | None = None
    warmup: Warmup = field(default_factory=Warmup)
    wobble: float = P(0.0, "deg", "assumption: RMS roll/pitch wobble with the motors on")
    wobble_tau: float = P(1.0, "s", "assumption: its time constant")
    sensor_height: float = P(0.1, "m", "assumption: height of the sensor above the floor at rest")


TEST_BOARD = Vehicle(
    name="test_board",
    description="Atmel EVK1100 with the Pololu MinIMU-9 v2 on the desk (thesis §4.3, Abb. 26–28)",
    gyro=L3G4200D,
    acc=LSM303DLHC_ACC,
    mag=LSM303DLHC_MAG,
    iron=VehicleIron(hard=(0.035, -0.022, 0.048), soft=((1.01, 0.004, 0.0), (0.004, 0.99, 0.002), (0.0, 0.002, 1.0))),
    acc_offset=(0.003, -0.002, 0.004),
    level=(0.3, -0.4),
    sensor_height=0.8,
)

QUAD_TEST = Vehicle(
    name="quad_test",
    description="test quadrocopter on a ball joint (±30° roll/pitch, free yaw), MinIMU-9 v2, firmware on "
    "the test board (thesis §5.3, Abb. 36)",
    gyro=L3G4200D_ON_QUAD,
    acc=LSM303DLHC_ACC,
    mag=LSM303DLHC_MAG,
    # the board's own offset plus the frame's (motor magnets, screws): the calibration of
    # §5.2 (without the frame) leaves ≈0.16 G horizontally, i.e. heading errors > 50° (Abb. 41)
    iron=VehicleIron(
        hard=(0.035 + 0.120, -0.022 - 0.110, 0.048 + 0.060),
        soft=((1.04, 0.02, 0.01), (0.02, 0.97, 0.015), (0.01, 0.015, 1.02)),
    ),
    acc_offset=(0.004, 0.003, -0.003),
    level=(0.0, 0.0),
    motors=MotorSpec(),
    yaw_control=YawControl(),
    wobble=0.4,
    wobble_tau=1.0,
    sensor_height=0.9,
)

FLIGHT_QUAD = Vehicle(
    name="flight_quad",
    description="flight-ready quadrocopter (thesis §5.4, Abb. 43): LSM303DLHC magnetometer, gyro and "
    "accelerometer of another manufacturer (assumed MPU-6050), telemetry via Bluetooth/WLAN",
    gyro=MPU6050_GYRO,
    acc=MPU6050_ACC,
    mag=LSM303DLHC_MAG,
    iron=VehicleIron(hard=(-0.060, 0.085, -0.045), soft=((1.03, -0.015, 0.0), (-0.015, 0.98, 0.01), (0.0, 0.01, 1.01))),
    acc_offset=(-0.003, 0.002, 0.003),
    level=(0.6, -0.5),
    motors=MotorSpec(kv=900.0, current_full=12.0, reference_throttle=0.5),
    yaw_control=YawControl(k_heading=1.2, torque_noise=6.0),
    wobble=0.6,
    wobble_tau=0.5,
    sensor_height=0.15,
)

VEHICLES = {v.name: v for v in (TEST_BOARD, QUAD_TEST, FLIGHT_QUAD)}
VEHICLE_SOURCES = {
    "test_board.iron": "assumption: LSM303DLHC offset and the board's parts (≈0.06 G)",
    "quad_test.iron": "hard: board + frame, set so that the §5.2 calibration leaves ≈0.16 G horizontally "
    "(heading errors > 50°, thesis §5.3.5, Abb. 41); soft: assumption (±4 %)",
    "flight_quad.iron": "assumption",
}


# ---- rotations ---------------------------------------------------------------------------
def euler_rates_to_body(droll, dpitch, dyaw, roll, pitch) -> np.ndarray:
    """Body rates (n, 3) deg/s (p, q, r) from Euler angle rates (deg/s) at roll/pitch (deg):
    p = Φ̇ − Ψ̇ sinΘ, q = Θ̇ cosΦ + Ψ̇ sinΦ cosΘ, r = −Θ̇ sinΦ + Ψ̇ cosΦ cosΘ."""
    phi = np.radians(roll)
    th = np.radians(pitch)
    sp, cp, st, ct = np.sin(phi), np.cos(phi), np.sin(th), np.cos(th)
    return np.stack([droll - dyaw * st, dpitch * cp + dyaw * sp * ct, -dpitch * sp + dyaw * cp * ct], axis=-1)


def specific_force_body(roll, pitch, accel_level) -> np.ndarray:
    """Specific force (n, 3) g in the body frame for roll/pitch (n,) deg and the
    acceleration ``accel_level`` (n, 3) g of the vehicle in its heading frame (x along the
    heading, z down; gravity not included): f = Rᵀ(a − g)."""
    phi = np.radians(roll)
    th = np.radians(pitch)
    sp, cp, st, ct = np.sin(phi), np.cos(phi), np.sin(th), np.cos(th)
    fx, fy, fz = accel_level[:, 0], accel_level[:, 1], accel_level[:, 2] - 1.0
    # Rᵀ = Rx(Φ)ᵀ · Ry(Θ)ᵀ applied to (fx, fy, fz)
    x = ct * fx - st * fz
    y = sp * st * fx + cp * fy + sp * ct * fz
    z = cp * st * fx - sp * fy + cp * ct * fz
    return np.stack([x, y, z], axis=-1)


# ---- the compiled physics step -----------------------------------------------------------
@functools.cache
def _compiled_advance():
    """:func:`_advance` compiled, on the first emulation: the vehicles and scenarios are
    listed without numba."""
    from numba import njit

    return njit(cache=True)(_advance)


def _advance(
    i0,
    i1,
    dt,
    dynamic,
    ctrl_on,
    hand_on,
    hand_target,
    hand_rel,
    psi_start,
    hand_k,
    hand_d,
    k_head,
    k_rate,
    damp,
    max_rate,
    ground_damp,
    torque,
    prescribed,
    prescribed_rate,
    roll,
    pitch,
    droll,
    dpitch,
    roll_m,
    pitch_m,
    lag_frac,
    gyro_err,
    g_num,
    g_den,
    g_full,
    g_scale,
    quantise,
    b_world,
    soft,
    hard,
    b_motor,
    mag_noise,
    gains,
    m_range,
    m_overflow,
    m_scale,
    bias_z,
    state,
    out_psi,
    out_gyro,
    out_mag,
):
    psi = state[0]
    rate = state[1]
    psi_hat = state[2]
    psi_prev = state[3]
    psi_grab = state[4]
    for i in range(i0, i1):
        if dynamic == 0:
            psi = prescribed[i]
            rate = prescribed_rate[i]
            if i == 0:
                psi_prev = psi
        out_psi[i] = psi
        # body rates from the Euler rates
        phi = roll[i] * _D2R
        th = pitch[i] * _D2R
        sp = math.sin(phi)
        cp = math.cos(phi)
        st = math.sin(th)
        ct = math.cos(th)
        p = droll[i] - rate * st
        q = dpitch[i] * cp + rate * sp * ct
        r = -dpitch[i] * sp + rate * cp * ct
        for k in range(3):
            w = (p, q, r)[k] + gyro_err[i, k]
            if quantise:
                d = round(w * g_den / g_num)
                if d > g_full - 1:
                    d = g_full - 1
                elif d < -g_full:
                    d = -g_full
                w = np.rint(d * g_num / g_den * g_scale) / g_scale
            out_gyro[i, k] = w
        # the magnetometer sample was taken lag_frac·dt earlier: attitude at that instant
        yaw_m = (psi - lag_frac[i] * (psi - psi_prev)) * _D2R
        phi = roll_m[i] * _D2R
        th = pitch_m[i] * _D2R
        sy = math.sin(yaw_m)
        cy = math.cos(yaw_m)
        sp = math.sin(phi)
        cp = math.cos(phi)
        st = math.sin(th)
        ct = math.cos(th)
        bn = b_world[i, 0]
        be = b_world[i, 1]
        bd = b_world[i, 2]
        # b_body = R_nbᵀ · b_world, R_nb = Rz(Ψ)·Ry(Θ)·Rx(Φ)
        bx = cy * ct * bn + sy * ct * be - st * bd
        by = (cy * st * sp - sy * cp) * bn + (sy * st * sp + cy * cp) * be + ct * sp * bd
        bz = (cy * st * cp + sy * sp) * bn + (sy * st * cp - cy * sp) * be + ct * cp * bd
        for k in range(3):
            v = soft[k, 0] * bx + soft[k, 1] * by + soft[k, 2] * bz + hard[k] + b_motor[i, k] + mag_noise[i, k]
            if quantise:
                v = m_overflow / gains[k] if abs(v) > m_range else np.rint(v * gains[k]) / gains[k]
                v = np.rint(v * m_scale) / m_scale
            out_mag[i, k] = v
        if dynamic == 0:
            psi_prev = psi
            continue
        # --- yaw control on the firmware's estimate, propagated with this sample's gyro
        r_meas = out_gyro[i, 2] - bias_z
        psi_hat += r_meas * dt
        if ctrl_on[i]:
            cmd = -k_head * psi_hat
            if cmd > max_rate:
                cmd = max_rate
            elif cmd < -max_rate:
                cmd = -max_rate
            u = k_rate * (cmd - r_meas) - damp * rate + torque[i]
        else:
            u = -ground_damp * rate
        if hand_on[i]:
            if i == 0 or not hand_on[i - 1]:
                psi_grab = psi if hand_rel else psi_start
            u += hand_k * (psi_grab + hand_target[i] - psi) - hand_d * rate
        rate += u * dt
        psi_prev = psi
        psi += rate * dt
    state[0] = psi
    state[1] = rate
    state[2] = psi_hat
    state[3] = psi_prev
    state[4] = psi_grab


@dataclass
class Plant:
    """Everything the physics step needs, precomputed over the whole log (n samples).

    Angles deg, rates deg/s, fields G, times s. ``prescribed``/``prescribed_rate`` are
    the true yaw when a hand (or the bench) sets it (``dynamic`` False); otherwise the
    yaw starts at ``prescribed[0]`` and is integrated.
    """

    dt: float
    dynamic: bool
    prescribed: np.ndarray  # (n,) deg, true yaw (magnetic)
    prescribed_rate: np.ndarray  # (n,) deg/s
    roll: np.ndarray  # (n,) deg, truth
    pitch: np.ndarray  # (n,) deg, truth
    droll: np.ndarray  # (n,) deg/s
    dpitch: np.ndarray  # (n,) deg/s
    roll_m: np.ndarray  # (n,) deg, truth at the magnetometer's sample instants
    pitch_m: np.ndarray  # (n,) deg
    lag_frac: np.ndarray  # (n,) magnetometer sample age / dt
    gyro_err: np.ndarray  # (n, 3) dps
    b_world: np.ndarray  # (n, 3) G, Earth + external bodies at the sensor (NED)
    b_motor: np.ndarray  # (n, 3) G, motor AC + DC (body)
    mag_noise: np.ndarray  # (n, 3) G
    ctrl_on: np.ndarray  # (n,) bool, yaw controller active
    hand_on: np.ndarray  # (n,) bool, a hand holds the vehicle
    hand_target: np.ndarray  # (n,) deg, the change the hand turns it by
    hand_relative: bool  # changes from the heading at the grab, else from the start
    torque: np.ndarray  # (n,) deg/s², yaw disturbance
    vehicle: Vehicle
    quantise: bool = True
    hand_k: float = HAND_STIFFNESS  # 1/s²
    hand_d: float = HAND_DAMPING  # 1/s
    state: np.ndarray = field(default_factory=lambda: np.zeros(5))
    out_psi: np.ndarray | None = None
    out_gyro: np.ndarray | None = None
    out_mag: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = self.prescribed.shape[0]
        self.out_psi = np.empty(n)
        self.out_gyro = np.empty((n, 3))
        self.out_mag = np.empty((n, 3))
        self.state[0] = self.prescribed[0]
        self.state[3] = self.prescribed[0]
        v = self.vehicle
        self._ctrl = v.yaw_control or YawControl()
        self._soft = np.ascontiguousarray(np.asarray(v.iron.soft, dtype=np.float64))
        self._hard = np.asarray(v.iron.hard, dtype=np.float64)
        if not self.quantise:
            self._soft = np.eye(3)
            self._hard = np.zeros(3)
        self._gains = v.mag.gains
        self._g_full = 32768  # 16-bit output registers

    def set_estimate(self, psi_hat: float) -> None:
        """The firmware's control yaw (deg, its own frame, 0 at the start)."""
        self.state[2] = psi_hat

    def advance(self, i0: int, i1: int, bias_z: float) -> None:
        """Run samples i0…i1−1: true yaw, gyro and magnetometer readings into out_*."""
        _compiled_advance()(i0, i1, *self.advance_args(bias_z))

    def advance_args(self, bias_z: float) -> tuple:
        """The arguments of the physics step after (i0, i1): the plant's arrays and
        constants, its state and its outputs (the compiled control loop calls it with
        them, emulator._loop)."""
        c = self._ctrl
        g = self.vehicle.gyro
        m = self.vehicle.mag
        return (
            self.dt,
            1 if self.dynamic else 0,
            self.ctrl_on,
            self.hand_on,
            self.hand_target,
            self.hand_relative,
            float(self.prescribed[0]),
            self.hand_k,
            self.hand_d,
            c.k_heading,
            c.k_rate,
            c.damping,
            c.max_rate,
            c.ground_damping,
            self.torque,
            self.prescribed,
            self.prescribed_rate,
            self.roll,
            self.pitch,
            self.droll,
            self.dpitch,
            self.roll_m,
            self.pitch_m,
            self.lag_frac,
            self.gyro_err,
            float(g.lsb_num),
            float(g.lsb_den),
            self._g_full,
            10.0**GYRO_DECIMALS,
            self.quantise,
            self.b_world,
            self._soft,
            self._hard,
            self.b_motor,
            self.mag_noise,
            self._gains,
            float(m.range),
            float(m.overflow),
            10.0**MAG_DECIMALS,
            float(bias_z),
            self.state,
            self.out_psi,
            self.out_gyro,
            self.out_mag,
        )


# ---- the calibration tumble ----------------------------------------------------------------
def _axis_angle(axis, angle) -> np.ndarray:
    """Rotation matrices (n, 3, 3) about unit ``axis`` (3,) by ``angle`` (n,) rad."""
    x, y, z = axis
    c, s = np.cos(angle), np.sin(angle)
    C = 1 - c
    r = np.empty(angle.shape + (3, 3))
    r[:, 0, 0] = c + x * x * C
    r[:, 0, 1] = x * y * C - z * s
    r[:, 0, 2] = x * z * C + y * s
    r[:, 1, 0] = y * x * C + z * s
    r[:, 1, 1] = c + y * y * C
    r[:, 1, 2] = y * z * C - x * s
    r[:, 2, 0] = z * x * C - y * s
    r[:, 2, 1] = z * y * C + x * s
    r[:, 2, 2] = c + z * z * C
    return r


def calibration_tumble(
    rng: np.random.Generator, plane_error: float, seconds_per_axis: float = 20.0, dt: float = 0.01
) -> np.ndarray:
    """Orientations (n, 3, 3) body→NED of the min/max calibration of §2.5.1: each body
    axis in turn is brought parallel to gravity and the sensor is turned a full circle
    about a horizontal axis, so that axis sweeps a vertical plane; by hand that plane's
    azimuth is off the magnetic meridian by up to ``plane_error`` deg (so the extremes
    are found only approximately), and the turn wobbles by a few degrees."""
    mats = []
    n = int(round(seconds_per_axis / dt))
    s = 2 * math.pi * minjerk(np.linspace(0.0, 1.0, n)) * 1.05  # a little more than a full turn
    for k in range(3):
        az = math.radians(rng.uniform(-plane_error, plane_error))
        # body axis k starts pointing down; the turn is about the horizontal axis
        # perpendicular to the sweep plane (which contains 'down' and azimuth az)
        r0 = np.zeros((3, 3))
        others = [j for j in range(3) if j != k]
        r0[:, k] = (0.0, 0.0, 1.0)
        r0[:, others[0]] = (math.cos(az), math.sin(az), 0.0)
        r0[:, others[1]] = np.cross(r0[:, k], r0[:, others[0]])
        if np.linalg.det(r0) < 0:
            r0[:, others[1]] *= -1
        turn_axis = np.array([-math.sin(az), math.cos(az), 0.0])
        wobble = np.radians(2.0) * np.sin(np.linspace(0, 6 * math.pi, n) + rng.uniform(0, 6.3))
        rot = _axis_angle(turn_axis, s)
        tilt = _axis_angle(np.array([math.cos(az), math.sin(az), 0.0]), wobble)
        mats.append(tilt @ rot @ r0)
    return np.concatenate(mats, axis=0)
