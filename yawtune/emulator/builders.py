"""The physical runs the scenarios lay out (:class:`Setup`): the building blocks (the
hand's turns, motors, wobble, a magnet's or a tool's visit, the hall floor) and one
``build_*`` function per experiment, each ``(t (n,) s, rng, psi0 deg) → Setup``."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..geometry import G_STD
from .fields import (PLIERS, SCREWDRIVER, SMALL_MAGNET_MOMENT, FixedDipole, Keyframes, Magnet, Orbit, Tool, Track,
                     _length, far_point, minjerk)
from .vehicle import FLIGHT_QUAD, QUAD_TEST, TEST_BOARD, Moves, Vehicle, ou_process



G = G_STD  # m/s² per g
FLIGHT_HEIGHT = 1.5  # m above the floor
FLIGHT_DRAG = 0.5    # 1/s, linear drag of a small quadrocopter


@dataclass
class Setup:
    """One physical run laid out on the log grid t (n,) s. Angles deg, rates deg/s.

    yaw, yaw_rate     (n,) true yaw change from the start heading when a hand or the
                      bench sets it (``dynamic`` False); unused when the controller flies
    roll, pitch       (n,) true attitude; droll, dpitch (n,) their rates
    throttle          (n,) 0..1 per motor (0 = motors off)
    ctrl_on           (n,) bool, the yaw controller acts
    hand_on           (n,) bool, a hand holds the vehicle; hand_target (n,) deg, the
                      yaw change it turns the vehicle to: from the heading at the grab
                      (``hand_relative``) or from the start heading
    position          (n, 3) m NED of the sensor
    accel             (n, 3) g, acceleration of the vehicle in its heading frame
    cal_rotation      deg, how far the vehicle turned during the gyro calibration
    mag_calibration   'current' (calibrated on this vehicle) or 'old' (§5.2's, test board)
    events            [(label, t0, t1)] what happens when (for plots and the sidecar)
    """

    vehicle: Vehicle
    dynamic: bool
    yaw: np.ndarray
    yaw_rate: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    droll: np.ndarray
    dpitch: np.ndarray
    throttle: np.ndarray
    ctrl_on: np.ndarray
    hand_on: np.ndarray
    hand_target: np.ndarray
    position: np.ndarray
    accel: np.ndarray
    magnets: list = field(default_factory=list)
    tools: list = field(default_factory=list)
    fixed: list = field(default_factory=list)
    hand_relative: bool = True
    cal_rotation: float = 0.0
    mag_calibration: str = "current"
    events: list = field(default_factory=list)




# ---- building blocks ---------------------------------------------------------------------
def _smooth_noise(n: int, dt: float, sigma: float, tau: float, rng) -> np.ndarray:
    """(n,) smooth random wobble of RMS ``sigma``: white noise through two first-order
    lags of time constant ``tau`` (so its derivative exists — a wobbling vehicle, not a
    jittering one), started 5τ early so it is stationary from the first sample."""
    from ._iir import lfilter  # numba loads with the first emulation, not the listing

    a = math.exp(-dt / tau)
    burn = int(5 * tau / dt)
    w = rng.standard_normal(n + burn)
    if sigma == 0.0:
        return np.zeros(n)
    y = lfilter([(1 - a) ** 2], [1.0, -2 * a, a * a], w)[burn:]
    # variance of (1 − a)²/(1 − a z⁻¹)² driven by unit white noise
    var = (1 - a) ** 4 * (1 + a * a) / (1 - a * a) ** 3
    return y * (sigma / math.sqrt(var))


def _rate(x: np.ndarray, dt: float) -> np.ndarray:
    return np.gradient(x, dt) if x.shape[0] > 1 else np.zeros_like(x)


def _base(t: np.ndarray, vehicle: Vehicle, *, dynamic: bool = False) -> Setup:
    n = t.shape[0]
    z = np.zeros(n)
    pos = np.zeros((n, 3))
    pos[:, 2] = 0.0
    return Setup(vehicle=vehicle, dynamic=dynamic, yaw=z.copy(), yaw_rate=z.copy(),
                 roll=np.full(n, vehicle.level[0]), pitch=np.full(n, vehicle.level[1]), droll=z.copy(),
                 dpitch=z.copy(), throttle=z.copy(), ctrl_on=np.zeros(n, dtype=bool),
                 hand_on=np.zeros(n, dtype=bool), hand_target=z.copy(), position=pos, accel=np.zeros((n, 3)))


def _hand_yaw(s: Setup, t: np.ndarray, moves: Moves) -> None:
    s.yaw = moves.value(t)
    s.yaw_rate = moves.rate(t)


def _motors_on(s: Setup, t: np.ndarray, rng, level: float, t_on: float = 0.0, t_off: float = math.inf,
               ramp: float = 1.0, fluctuation: float = 0.02) -> None:
    gate = minjerk((t - t_on) / ramp) * (1.0 - minjerk((t - t_off) / ramp))
    fl = ou_process(t.shape[0], float(t[1] - t[0]) if t.shape[0] > 1 else 0.01, fluctuation, 0.5, rng)
    s.throttle = np.clip(gate * (level + fl), 0.0, 1.0)


def _wobble(s: Setup, t: np.ndarray, rng, mask=None) -> None:
    """Add the vehicle's roll/pitch wobble (motors on) to the attitude."""
    v = s.vehicle
    dt = float(t[1] - t[0]) if t.shape[0] > 1 else 0.01
    n = t.shape[0]
    w_r = _smooth_noise(n, dt, v.wobble, v.wobble_tau, rng)
    w_p = _smooth_noise(n, dt, v.wobble, v.wobble_tau, rng)
    m = s.throttle / max(v.motors.reference_throttle, 1e-9) if mask is None else mask
    m = np.clip(m, 0.0, 1.0)
    s.roll = s.roll + w_r * m
    s.pitch = s.pitch + w_p * m
    s.droll = _rate(s.roll, dt)
    s.dpitch = _rate(s.pitch, dt)


def _magnet_visit(rng, t_arrive: float, t_leave: float, distance: float = 0.05, approach: float = 1.2,
                  height: float = 0.0, azimuth: float | None = None, label: str = "magnet") -> Magnet:
    """A magnet brought from 1.5 m to ``distance`` m beside the sensor (arriving at
    ``t_arrive``), held there and taken away after ``t_leave``. Its moment points along
    the approach (the sensor sees its axial field), with a random sign and tilt."""
    az = rng.uniform(0.0, 360.0) if azimuth is None else azimuth
    d = distance * (1.0 + rng.uniform(-0.1, 0.1))
    near = far_point(az, d, height)
    far = far_point(az, 1.5, height)
    u = -np.asarray(near) / _length(near)
    tilt = np.radians(rng.uniform(-20.0, 20.0))
    u = u * math.cos(tilt) + np.array([0.0, 0.0, 1.0]) * math.sin(tilt)
    u = u / _length(u) * (1.0 if rng.uniform() < 0.5 else -1.0)
    path = Keyframes((t_arrive - approach, t_arrive, t_leave, t_leave + approach), (far, near, near, far))
    return Magnet(moment=tuple(SMALL_MAGNET_MOMENT * u), path=path, label=label)


def _tool_visit(rng, spec: dict, t_arrive: float, t_leave: float, distance: float, approach: float = 0.8,
                label: str = "tool") -> Tool:
    """A tool held broadside beside the sensor: long axis horizontal at ≈45° to magnetic
    north, the tool beside the sensor perpendicular to its axis (as a hand holds pliers
    next to a board)."""
    beta = rng.uniform(25.0, 65.0) * (1 if rng.uniform() < 0.5 else -1)
    axis = (math.cos(math.radians(beta)), math.sin(math.radians(beta)), 0.0)
    side = beta + (90.0 if rng.uniform() < 0.5 else -90.0)
    d = distance * (1.0 + rng.uniform(-0.15, 0.15))
    near = far_point(side, d, -0.01)
    far = far_point(side, 1.5, -0.01)
    path = Keyframes((t_arrive - approach, t_arrive, t_leave, t_leave + approach), (far, near, near, far))
    return Tool(volume=spec["volume"], chi_axial=spec["chi_axial"], chi_transverse=spec["chi_transverse"],
                axis=axis, path=path, remanent=spec["remanent"], label=label)


def _hall_floor() -> list[FixedDipole]:
    """Steel in the floor of the flight hall (the same hall for every run, so a fixed
    layout): 10 dipoles 0.1–0.3 m deep within ±8 m, 0.05–0.3 A·m² (assumption: rebar,
    induced plus remanent); none within 1.5 m of the take-off spot (0, 0)."""
    rng = np.random.default_rng(2014)
    out = []
    while len(out) < 10:
        x, y = rng.uniform(-8, 8, 2)
        if math.hypot(x, y) < 1.5:
            continue
        m = rng.standard_normal(3)
        m = m / _length(m) * rng.uniform(0.05, 0.3)
        out.append(FixedDipole(position=(x, y, rng.uniform(0.1, 0.3)), moment=tuple(m)))
    return out


HALL_FLOOR = _hall_floor()


def _on_floor(s: Setup) -> None:
    s.position[:, 2] = -s.vehicle.sensor_height
    s.fixed = list(HALL_FLOOR)


# ---- builders ----------------------------------------------------------------------------
def build_rest(t, rng, psi0):
    return _base(t, TEST_BOARD)


def build_strong_drift(t, rng, psi0):
    s = _base(t, TEST_BOARD)
    # the board still creeps/settles during the 20 s bias measurement (§5.2.2: "durch
    # Erschütterungen während der Kalibrierung nicht absolut still"): 1° ± 20 %, either way
    s.cal_rotation = (1.0 if rng.uniform() < 0.5 else -1.0) * rng.uniform(1.5, 2.5)
    s.events.append(("board moved during the gyro calibration", -20.0, 0.0))
    return s


def build_dcm_magnet(t, rng, psi0):
    """Abb. 16: at rest; a small magnet placed at ≈10 cm (the red interval), later a steel
    screwdriver (the orange interval). The thesis gives no times: 15–35 s and 50–70 s
    (assumption), each brought in and taken away in 1 s."""
    s = _base(t, TEST_BOARD)
    d = 0.10 * (1.0 + rng.uniform(-0.1, 0.1))
    s.magnets.append(_magnet_visit(rng, 15.0, 35.0, distance=d, approach=1.0, label="magnet at 10 cm"))
    s.events.append(("magnet at ≈10 cm", 14.0, 36.0))
    s.tools.append(_tool_visit(rng, SCREWDRIVER, 50.0, 70.0, distance=0.03, approach=1.0, label="screwdriver"))
    s.events.append(("steel screwdriver", 49.0, 71.0))
    return s


def build_static_magnet(t, rng, psi0):
    s = _base(t, TEST_BOARD)
    visits = [30.0, 65.0, 100.0, 135.0, 170.0, 205.0]
    for k, t0 in enumerate(visits):
        t_arrive = t0 + rng.uniform(-3.0, 3.0)
        hold = rng.uniform(2.0, 4.0)
        s.magnets.append(_magnet_visit(rng, t_arrive, t_arrive + hold, label=f"magnet {k + 1}"))
        s.events.append(("magnet in/out at 5 cm", t_arrive - 1.2, t_arrive + hold + 1.2))
    s.magnets.append(_magnet_visit(rng, 240.0, 260.0, label="magnet held 20 s"))
    s.events.append(("magnet held at 5 cm", 238.8, 261.2))
    return s


def _turns(rng, plan, jitter_deg=10.0, jitter_t=1.0, end=None, end_dur=4.0):
    moves = []
    total = 0.0
    for t0, dur, d in plan:
        d = d + rng.uniform(-jitter_deg, jitter_deg)
        moves.append((t0 + rng.uniform(-jitter_t, jitter_t), dur, d))
        total += d
    if end is not None:
        # back to the start orientation by eye (±0.5°)
        moves.append((end, end_dur, -total + rng.normal(0.0, 0.5)))
    return Moves(tuple(moves))


def build_rotations(t, rng, psi0):
    s = _base(t, TEST_BOARD)
    plan = [(8, 3, 90), (18, 3, 90), (28, 4, -135), (38, 2.5, 45), (48, 4, 180), (58, 4, -180), (66, 3, -90)]
    moves = _turns(rng, plan, end=72.0)
    _hand_yaw(s, t, moves)
    s.events += [("turn by hand", m[0], m[0] + m[1]) for m in moves.moves]
    return s


def build_rotations_magnet(t, rng, psi0):
    s = _base(t, TEST_BOARD)
    plan = [(5, 4, 120), (15, 4, -90), (25, 5, 150), (40, 5, -180)]
    moves = _turns(rng, plan, jitter_deg=8.0, jitter_t=0.5, end=52.0, end_dur=4.0)
    _hand_yaw(s, t, moves)
    a0 = rng.uniform(0.0, 360.0)
    r = 0.05 * (1.0 + rng.uniform(-0.1, 0.1))
    far = far_point(a0, 1.5)
    near = far_point(a0, r)
    # the magnet is moved around the sensor at ≈5 cm while it turns; at ≈34 s it goes
    # quickly against the turning direction (the opposite magnetic change of Abb. 35)
    pieces = (
        (0.0, 3.0, Keyframes((1.5, 3.0), (far, near))),
        (3.0, 12.0, Orbit((0, 0, 0), r, 3.0, 12.0, a0, a0 + 100.0)),
        (12.0, 24.0, Keyframes((12.0,), (far_point(a0 + 100.0, r),))),
        (24.0, 31.0, Orbit((0, 0, 0), r, 24.0, 31.0, a0 + 100.0, a0 - 60.0)),
        (31.0, 36.0, Orbit((0, 0, 0), r, 31.0, 36.0, a0 - 60.0, a0 + 60.0)),
        (36.0, 48.0, Orbit((0, 0, 0), r, 36.0, 48.0, a0 + 60.0, a0 + 200.0)),
        (48.0, math.inf, Keyframes((48.0, 50.0), (far_point(a0 + 200.0, r), far_point(a0 + 200.0, 1.5)))),
    )
    u = np.array([math.cos(math.radians(a0 + 90)), math.sin(math.radians(a0 + 90)), 0.3])
    u = u / _length(u)
    s.magnets.append(Magnet(moment=tuple(SMALL_MAGNET_MOMENT * u), path=Track(pieces), label="magnet moved around"))
    s.events += [("turn by hand", m[0], m[0] + m[1]) for m in moves.moves]
    s.events.append(("magnet moved around the sensor at 5 cm", 1.5, 50.0))
    return s


def _tethered(t, rng, *, motors: bool = True) -> Setup:
    s = _base(t, QUAD_TEST, dynamic=True)
    if motors:
        _motors_on(s, t, rng, QUAD_TEST.motors.reference_throttle, t_on=0.0, ramp=1.0)
        s.ctrl_on[:] = True
        s.events.append(("motors on, yaw control active", 0.0, float(t[-1])))
    _wobble(s, t, rng)
    return s


def build_quad_static(t, rng, psi0):
    return _tethered(t, rng)


def build_quad_unfiltered_control(t, rng, psi0):
    """§5.3.1: the DEBUG run. Near 180 s the thesis sees the magnetic angle rise faster
    than before and the test trip once, then a 10–15° gap between magnetic and filtered
    angle; it cannot tell a disturbance from a calibration error. Scripted here as a
    permanent field change: a magnet put down on the bench east or west of the vehicle
    (0.4 s move, then it stays), at the distance where its field turns the horizontal
    Earth field by 15.5–18.5° (see ASSUMPTIONS["bench_field_step"])."""
    s = _tethered(t, rng)
    t0 = 180.0 + rng.uniform(-4.0, 4.0)
    turn = math.radians(rng.uniform(15.5, 18.5))
    b_h = 20.2e-6  # T, horizontal Earth field at Würzburg (fields.WUERZBURG_2014)
    # an axial dipole field 2·μ0·m/(4π r³) perpendicular to north turns it by atan(B/B_h)
    r = (1e-7 * 2.0 * SMALL_MAGNET_MOMENT / (b_h * math.tan(turn))) ** (1.0 / 3.0)
    az = 90.0 if rng.uniform() < 0.5 else 270.0
    near = far_point(az, r, 0.0)
    far = far_point(az, 1.5, 0.0)
    u = -np.asarray(near) / _length(near)
    end = max(float(t[-1]), t0) + 10.0
    path = Keyframes((t0 - 0.4, t0, end), (far, near, near))
    s.magnets.append(Magnet(moment=tuple(SMALL_MAGNET_MOMENT * u), path=path, label="magnet put down on the bench"))
    s.events.append(("field change: a magnet put down beside the vehicle", t0 - 0.4, float(t[-1])))
    return s


def build_quad_tools(t, rng, psi0):
    s = _tethered(t, rng)
    s.tools.append(_tool_visit(rng, PLIERS, 16.0, 17.2, distance=0.06, label="pliers"))
    s.events.append(("pliers", 15.2, 18.0))
    for t0, t1 in ((21.0, 22.3), (50.0, 51.3)):
        s.magnets.append(_magnet_visit(rng, t0, t1, approach=0.7))
        s.events.append(("magnet at 5 cm", t0 - 0.7, t1 + 0.7))
    return s


def build_quad_external_turns(t, rng, psi0):
    s = _tethered(t, rng)
    dt = float(t[1] - t[0])
    contacts = [(15.0, 2.5, 90.0), (35.0, 3.0, -120.0), (55.0, 1.5, 45.0), (70.0, 3.5, 160.0), (92.0, 2.0, -70.0)]
    target = np.zeros_like(t)
    roll_moves, pitch_moves = [], []
    for t0, dur, d in contacts:
        t0 = t0 + rng.uniform(-1.0, 1.0)
        d = d + rng.uniform(-10.0, 10.0)
        hold = rng.uniform(0.8, 1.5)
        t1 = t0 + dur + hold
        on = (t >= t0) & (t < t1)
        s.hand_on |= on
        target = np.where(on, d * minjerk((t - t0) / dur), target)
        # the hand also tilts it on the ball joint (≤ ±30°), the controller levels it after
        rd, pd = rng.uniform(-25.0, 25.0), rng.uniform(-20.0, 20.0)
        roll_moves += [(t0, 1.0, rd), (t1, 1.0, -rd)]
        pitch_moves += [(t0 + 0.3, 1.0, pd), (t1, 1.0, -pd)]
        s.events.append(("turned (and tilted) by hand", t0, t1))
    # the hand turns from wherever the vehicle is: targets are changes from its heading
    # at the grab (hand_relative)
    s.hand_target = target
    s.roll = s.roll + Moves(tuple(roll_moves)).value(t)
    s.pitch = s.pitch + Moves(tuple(pitch_moves)).value(t)
    s.droll = np.gradient(s.roll, dt)
    s.dpitch = np.gradient(s.pitch, dt)
    return s


def build_quad_calibration(t, rng, psi0):
    s = _base(t, QUAD_TEST)
    # slow turns by hand through the compass (≈15–25°/s), so the heading error of the
    # calibration shows rather than the mean filter's lag
    plan = [(5, 6, 90), (16, 6, 90), (27, 6, 90), (38, 6, 90), (50, 8, -180), (63, 7, -135), (76, 5, 45)]
    moves = _turns(rng, plan, jitter_deg=5.0, jitter_t=0.5)
    _hand_yaw(s, t, moves)
    s.mag_calibration = "old"
    s.events += [("turned by hand (motors off)", m[0], m[0] + m[1]) for m in moves.moves]
    return s


def build_motor_noise(t, rng, psi0):
    s = _base(t, QUAD_TEST)
    # clamped on the bench: it cannot turn; motors off until 40 s (the red line of Abb. 12)
    _motors_on(s, t, rng, QUAD_TEST.motors.reference_throttle, t_on=40.0, ramp=1.0, fluctuation=0.0)
    s.events.append(("motors on", 40.0, float(t[-1])))
    return s


def build_flight_static(t, rng, psi0):
    s = _base(t, FLIGHT_QUAD)
    _on_floor(s)
    return s


def _flight_path(t, rng, t_up: float, t_down: float, height: float = FLIGHT_HEIGHT):
    """Position (n, 3) m of a flight in the hall (heading frame, z down): take off at
    t_up, hop between random waypoints within ±4 m, come back and land at the start
    (±0.1 m) at t_down. (The heading frame is taken as the world frame turned by the
    start heading; the yaw stays within a few degrees of it in flight.)"""
    times, pts = [t_up], [(0.0, 0.0, 0.0)]
    times.append(t_up + 3.0)
    pts.append((0.0, 0.0, -height))
    tt = t_up + 3.0
    x = y = 0.0
    while True:
        # gentle indoor hops: ≤ 2.5 m in 3–6 s (peak tilt ≈ 10°)
        hop = rng.uniform(3.0, 6.0)
        hold = rng.uniform(0.5, 4.0)
        if tt + hop + hold > t_down - 18.0:
            break
        step = rng.uniform(0.5, 2.5)
        a = rng.uniform(0.0, 2 * math.pi)
        x = float(np.clip(x + step * math.cos(a), -4.0, 4.0))
        y = float(np.clip(y + step * math.sin(a), -4.0, 4.0))
        h = height + rng.uniform(-0.3, 0.3)
        tt += hop
        times.append(tt)
        pts.append((x, y, -h))
        tt += hold
        times.append(tt)
        pts.append((x, y, -h))
    # back over the start (≥ 8 s for the way home), then down in 10 s
    home = (rng.normal(0, 0.1), rng.normal(0, 0.1))
    times += [t_down - 10.0, t_down]
    pts += [(home[0], home[1], -height), (home[0], home[1], 0.0)]
    return Keyframes(tuple(times), tuple(pts))(t)


def build_flight(t, rng, psi0):
    s = _base(t, FLIGHT_QUAD, dynamic=True)
    _on_floor(s)
    dt = float(t[1] - t[0])
    t_up, t_down = 10.0, 230.0
    p = _flight_path(t, rng, t_up, t_down)
    v = np.gradient(p, dt, axis=0)
    a = np.gradient(v, dt, axis=0)
    airborne = (t >= t_up) & (t < t_down)
    a_req = a + FLIGHT_DRAG * v
    a_req[:, 2] -= G  # thrust must hold gravity: a − g with g = (0, 0, +G)
    norm = np.linalg.norm(a_req, axis=1)
    zb = -a_req / norm[:, None]
    roll = np.degrees(np.arcsin(np.clip(-zb[:, 1], -1, 1)))
    pitch = np.degrees(np.arctan2(zb[:, 0], zb[:, 2]))
    lv = FLIGHT_QUAD.level
    s.roll = np.where(airborne, roll, lv[0])
    s.pitch = np.where(airborne, pitch, lv[1])
    # smooth the touch-down / lift-off between floor attitude and flight attitude
    c, sn = math.cos(math.radians(psi0)), math.sin(math.radians(psi0))
    s.position[:, 0] = c * p[:, 0] - sn * p[:, 1]   # heading frame → magnetic NED
    s.position[:, 1] = sn * p[:, 0] + c * p[:, 1]
    s.position[:, 2] = p[:, 2] - FLIGHT_QUAD.sensor_height
    s.accel = np.where(airborne[:, None], a / G, 0.0)
    # throttle: thrust ∝ throttle², hover at the reference throttle; idle 0.25 on the ground
    ref = FLIGHT_QUAD.motors.reference_throttle
    thr = ref * np.sqrt(norm / G)
    spin = (t >= t_up - 2.0) & (t < t_down + 2.0)
    s.throttle = np.where(airborne, thr, np.where(spin, 0.25, 0.0))
    s.ctrl_on = airborne.copy()
    _wobble(s, t, rng, mask=airborne.astype(float))
    # landed, motors off; at 245 s it is aligned by hand to the start orientation
    # (§5.4.2 "bei 245 s gerade ausgerichtet"; by eye, ±0.2°)
    on = (t >= 241.0) & (t < 245.0)
    s.hand_on = on
    s.hand_target = np.full(t.shape, rng.normal(0.0, 0.2))
    s.hand_relative = False
    s.events += [("motors spin up", t_up - 2.0, t_up), ("flight, roll/pitch set points", t_up, t_down),
                 ("landed, motors off", t_down + 2.0, float(t[-1])), ("aligned by hand to the start", 241.0, 245.0)]
    return s
