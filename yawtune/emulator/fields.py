"""Magnetic fields at the sensor: the Earth's, magnets, tools, the floor, the vehicle.

Frames and units (design §1): world = magnetic NED (north, east, down; x = magnetic north,
so a heading measured from it is a *magnetic* heading), positions in m, fields in gauss
(1 G = 100 µT), magnetic moments in A·m². Body-frame quantities (vehicle iron, motor
fields) are in the sensor's x forward / y right / z down frame.

Sources of field at the sensor, all superposed (thesis §2.3.1, superposition):

- :class:`EarthField` — Würzburg 2014 (design §8): 48.6 µT total, 20.2 µT horizontal,
  44.2 µT down (inclination 65.5°), declination +2.3° (east).
- :class:`Magnet` — a permanent magnet as a point dipole moved along a path
  (:func:`dipole_field`, the analytic dipole formula).
- :class:`Tool` — a ferromagnetic tool (pliers, screwdriver) as an *induced* dipole: the
  Earth field magnetises the elongated steel body mainly along its long axis, so its
  field at the sensor is roughly perpendicular to the Earth field for the poses used and
  bends the direction far more than it changes the magnitude (thesis §2.7.2, Abb. 11).
- :class:`FixedDipole` — steel fixed in the building (floor reinforcement of the flight
  hall): the indoor inhomogeneity the thesis is about (Aufgabenstellung).
- :class:`VehicleIron` — hard iron (an offset) and soft iron (a matrix) of the vehicle,
  which rotate with the sensor (thesis §2.7.1/§2.7.2).
- :class:`MotorSpec` / :func:`motor_fields` — brushless motors: an AC field at the
  electrical commutation frequency, sampled (and aliased) by the magnetometer, whose
  amplitude grows with the motor current, plus a static field proportional to the
  current in the power wiring (thesis §2.7.3, Abb. 12/13).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._params import P

def _length(v) -> float:
    """|v| of a 3-vector, added in a fixed order: ``np.linalg.norm`` goes through BLAS, whose
    kernels round the last digit differently on different processors (the shipped logs'
    sidecars did not reproduce on another machine)."""
    v = np.asarray(v, dtype=np.float64)
    return math.sqrt(float(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]))


MU0 = 4e-7 * math.pi          # vacuum permeability, T·m/A
GAUSS_PER_TESLA = 1e4


# ---- the Earth field --------------------------------------------------------------------
@dataclass(frozen=True)
class EarthField:
    """The geomagnetic field at the test site, in the magnetic NED frame."""

    total: float = P(0.486, "G", "design §8: Würzburg 2014, 48.6 µT (IGRF/WMM model value)")
    horizontal: float = P(0.202, "G", "design §8: Würzburg 2014, 20.2 µT")
    down: float = P(0.442, "G", "design §8: Würzburg 2014, 44.2 µT")
    declination: float = P(2.3, "deg", "design §8: Würzburg 2014, +2.3° east; truth_yaw is magnetic, so "
                                      "this only converts to true north")

    @property
    def ned(self) -> np.ndarray:
        """(3,) G: (horizontal, 0, down) — x points to magnetic north."""
        return np.array([self.horizontal, 0.0, self.down])

    @property
    def inclination(self) -> float:
        """deg below the horizon (65.4° for the values above)."""
        return math.degrees(math.atan2(self.down, self.horizontal))


WUERZBURG_2014 = EarthField()


# ---- dipoles ------------------------------------------------------------------------------
def dipole_field(moment, r) -> np.ndarray:
    """Field (n, 3) G of point dipoles ``moment`` (3,) or (n, 3) A·m² at offsets ``r``
    (3,) or (n, 3) m from the dipole to the point of observation:

    B = μ0/(4π) · (3 (m·r̂) r̂ − m) / |r|³   (tesla), here converted to gauss.
    """
    m = np.atleast_2d(np.asarray(moment, dtype=np.float64))
    r = np.atleast_2d(np.asarray(r, dtype=np.float64))
    d = np.sqrt(np.einsum("ij,ij->i", r, r))[:, None]
    rhat = r / d
    mr = np.einsum("ij,ij->i", np.broadcast_to(m, r.shape), rhat)[:, None]
    b_tesla = (MU0 / (4 * math.pi)) * (3.0 * mr * rhat - m) / d ** 3
    return b_tesla * GAUSS_PER_TESLA


# ---- paths --------------------------------------------------------------------------------
def minjerk(s):
    """Minimum-jerk profile 10s³ − 15s⁴ + 6s⁵ of s clipped to [0, 1] (a hand's motion)."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def minjerk_rate(s):
    """d/ds of :func:`minjerk` (0 outside [0, 1])."""
    inside = (s > 0.0) & (s < 1.0)
    s = np.clip(s, 0.0, 1.0)
    return np.where(inside, 30.0 * s * s * (1.0 - s) ** 2, 0.0)


@dataclass(frozen=True)
class Keyframes:
    """A position path (m, NED): minimum-jerk moves from keyframe to keyframe (a hand
    stops at each), holding the first point before and the last point after."""

    times: tuple[float, ...]
    points: tuple[tuple[float, float, float], ...]

    def __call__(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        times = np.asarray(self.times, dtype=np.float64)
        pts = np.asarray(self.points, dtype=np.float64)
        if len(times) == 1:
            return np.broadcast_to(pts[0], t.shape + (3,)).copy()
        k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
        s = minjerk((t - times[k]) / (times[k + 1] - times[k]))
        return pts[k] + (pts[k + 1] - pts[k]) * s[:, None]


@dataclass(frozen=True)
class Orbit:
    """A path around ``center`` (m, NED) at ``radius`` m in the horizontal plane, from
    azimuth ``start`` to ``end`` deg (clockwise seen from above) between ``t0`` and
    ``t1`` with a minimum-jerk progression."""

    center: tuple[float, float, float]
    radius: float
    t0: float
    t1: float
    start: float
    end: float

    def __call__(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        a = np.radians(self.start + (self.end - self.start) * minjerk((t - self.t0) / (self.t1 - self.t0)))
        c = np.asarray(self.center, dtype=np.float64)
        return np.stack([c[0] + self.radius * np.cos(a), c[1] + self.radius * np.sin(a),
                         np.full(t.shape, c[2])], axis=-1)


@dataclass(frozen=True)
class Track:
    """Pieces of paths: ``pieces`` = ((t0, t1, path), …), each used for t0 ≤ t < t1;
    the first piece before its start, the last one after its end."""

    pieces: tuple[tuple[float, float, object], ...]

    def __call__(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        out = np.empty(t.shape + (3,))
        starts = np.array([p[0] for p in self.pieces])
        k = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self.pieces) - 1)
        for j, (_, _, path) in enumerate(self.pieces):
            sel = k == j
            if sel.any():
                out[sel] = path(t[sel])
        return out


def far_point(direction_deg: float, distance: float = 0.6, down: float = 0.0) -> tuple[float, float, float]:
    """A point ``distance`` m from the origin at azimuth ``direction_deg`` (NED)."""
    a = math.radians(direction_deg)
    return (distance * math.cos(a), distance * math.sin(a), down)


# ---- external bodies ----------------------------------------------------------------------
@dataclass(frozen=True)
class Magnet:
    """A permanent magnet held in the hand: moment fixed in the world, position on a path."""

    moment: tuple[float, float, float]   # A·m², world frame
    path: object                         # callable t (n,) s -> (n, 3) m
    label: str = "magnet"


@dataclass(frozen=True)
class Tool:
    """A ferromagnetic tool, an induced (plus a small remanent) dipole.

    The Earth field B (T) magnetises the tool: m = (V/μ0)·χ·B with the effective
    susceptibility tensor χ = χ_t·I + (χ_a − χ_t)·a·aᵀ of an elongated body with long axis
    ``axis`` (world frame). For high-permeability steel the effective values are set by
    the demagnetising factors: χ_a ≈ 1/N_axial, χ_t ≈ 1/N_transverse.
    """

    volume: float                        # m³ of steel
    chi_axial: float                     # – (effective, along the long axis)
    chi_transverse: float                # – (effective, across)
    axis: tuple[float, float, float]     # unit vector, world frame
    path: object                         # callable t -> (n, 3) m
    remanent: float = 0.0                # A·m² along the axis
    label: str = "tool"

    def moment(self, earth_ned) -> np.ndarray:
        """(3,) A·m² induced by ``earth_ned`` (3,) G, plus the remanent moment."""
        a = np.asarray(self.axis, dtype=np.float64)
        a = a / _length(a)
        chi = self.chi_transverse * np.eye(3) + (self.chi_axial - self.chi_transverse) * np.outer(a, a)
        b_tesla = np.asarray(earth_ned, dtype=np.float64) / GAUSS_PER_TESLA
        return self.volume / MU0 * chi @ b_tesla + self.remanent * a


# Pliers: 160 mm steel pliers of 150 g (V = 1.9e-5 m³). Aspect ratio ≈ 8: N_axial ≈ 0.03,
# N_transverse ≈ 0.48 (ellipsoid tables), so χ_a ≈ 30, χ_t ≈ 2 (assumption, typical values).
PLIERS = dict(volume=1.9e-5, chi_axial=30.0, chi_transverse=2.0, remanent=0.0, label="pliers")
# Screwdriver: 6 mm × 150 mm steel shaft (V = 4.2e-6 m³), aspect 25: χ_a ≈ 150 (assumption).
SCREWDRIVER = dict(volume=4.2e-6, chi_axial=150.0, chi_transverse=2.0, remanent=0.0, label="screwdriver")
# A small neodymium disc magnet (N35, 5 mm × 2 mm: Br·V/μ0 ≈ 0.04 A·m²) — the "small
# commercial permanent magnet" of §2.8.1/§5.2.3 (assumption: the thesis gives no size).
SMALL_MAGNET_MOMENT = 0.04


@dataclass(frozen=True)
class FixedDipole:
    """Steel fixed in the building (e.g. floor reinforcement): a constant dipole."""

    position: tuple[float, float, float]  # m, world
    moment: tuple[float, float, float]    # A·m², world
    label: str = "floor"


def external_field(t, sensor_pos, earth: EarthField, magnets=(), tools=(), fixed=()) -> np.ndarray:
    """Field (n, 3) G in the world frame of all external bodies at the sensor positions
    ``sensor_pos`` (n, 3) m at times ``t`` (n,) s — everything except the Earth field."""
    t = np.asarray(t, dtype=np.float64)
    pos = np.asarray(sensor_pos, dtype=np.float64).reshape(-1, 3)
    b = np.zeros((t.shape[0], 3))
    for mg in magnets:
        b += dipole_field(np.asarray(mg.moment, dtype=np.float64), pos - mg.path(t))
    for tl in tools:
        b += dipole_field(tl.moment(earth.ned), pos - tl.path(t))
    for fd in fixed:
        b += dipole_field(np.asarray(fd.moment, dtype=np.float64), pos - np.asarray(fd.position))
    return b


# ---- the vehicle's own iron -----------------------------------------------------------
@dataclass(frozen=True)
class VehicleIron:
    """Hard and soft iron that turn with the sensor: measured = soft · B_body + hard."""

    hard: tuple[float, float, float] = P((0.0, 0.0, 0.0), "G", "assumption")
    soft: tuple[tuple[float, float, float], ...] = P(((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), "-",
                                                     "assumption")

    def apply(self, b_body: np.ndarray) -> np.ndarray:
        """(n, 3) G seen by the sensor for a body-frame field ``b_body`` (n, 3) G."""
        return np.asarray(b_body) @ np.asarray(self.soft).T + np.asarray(self.hard)


# ---- brushless motors ------------------------------------------------------------------
@dataclass(frozen=True)
class MotorSpec:
    """Brushless motors and their wiring as seen by the magnetometer (§2.7.3)."""

    count: int = P(4, "-", "quadrocopter")
    pole_pairs: int = P(7, "-", "assumption: 12N14P outrunner, usual for quadrocopters")
    kv: float = P(1000.0, "rpm/V", "assumption: typical quadrocopter outrunner")
    battery: float = P(11.1, "V", "assumption: 3S LiPo")
    current_full: float = P(10.0, "A", "assumption: per motor at full throttle")
    current_exponent: float = P(2.0, "-", "assumption: propeller torque ∝ speed², speed ∝ throttle")
    reference_throttle: float = P(0.45, "-", "assumption: the throttle of the bench/tether tests (§5.3), "
                                           "the reference of the vibration and AC figures")
    ac_noise_increase: float = P(0.25, "-", "thesis Abb. 13 (§2.7.3): motors on raise the magnetometer noise "
                                          "by 20–30 %; the AC amplitude is derived from it at the reference "
                                          "throttle")
    dc_per_amp: tuple[float, float, float] = P((3.0e-4, -2.0e-4, 1.5e-4), "G/A",
                                               "assumption: residual field of the power wiring (0.4 mG/A)")
    rpm_jitter: float = P(0.01, "-", "assumption: relative speed fluctuation of each motor (ESC control)")
    rpm_jitter_tau: float = P(0.05, "s", "assumption: correlation time of the speed fluctuation")

    def current(self, throttle) -> np.ndarray:
        """Per-motor current (n,) A for throttle (n,) 0..1."""
        return self.current_full * np.clip(throttle, 0.0, 1.0) ** self.current_exponent

    def ac_amplitude(self, noise_sigma_axes) -> np.ndarray:
        """Per-motor, per-axis AC amplitude (3,) G at the reference throttle that raises the
        per-axis noise ``noise_sigma_axes`` (3,) G by ``ac_noise_increase``.

        A sinusoid of amplitude A adds A²/2 to the variance, so
        count · A²/2 = ((1 + increase)² − 1) · σ².
        """
        sigma = np.asarray(noise_sigma_axes, dtype=np.float64)
        return np.sqrt(2.0 * ((1.0 + self.ac_noise_increase) ** 2 - 1.0) / self.count) * sigma


def motor_fields(spec: MotorSpec, t, lag, throttle, noise_sigma_axes, rng: np.random.Generator):
    """Motor fields at the magnetometer's sample instants.

    t (n,) s firmware sample times (uniform), lag (n,) s how much earlier the magnetometer
    sample read at t was taken, throttle (n,) 0..1 (0 = motors off),
    noise_sigma_axes (3,) G the magnetometer's noise without motors.
    Returns (ac (n, 3) G, dc (n, 3) G, current (n,) A total); the AC part is the sum
    over the motors of (I/I_ref)·A·sin(φ_m(t − lag) + φ_axis), with φ_m the electrical
    phase of motor m integrated from its (jittering) speed — sampling it at the
    magnetometer instants aliases it into the band the firmware sees.
    """
    from ._iir import lfilter  # numba loads with the first emulation, not the listing

    t = np.asarray(t, dtype=np.float64)
    n = t.shape[0]
    dt = float(t[1] - t[0]) if n > 1 else 0.01
    throttle = np.clip(np.asarray(throttle, dtype=np.float64), 0.0, 1.0)
    current = spec.current(throttle)
    i_ref = float(spec.current(spec.reference_throttle))
    amp = spec.ac_amplitude(noise_sigma_axes)
    f_full = spec.pole_pairs * spec.kv * spec.battery / 60.0   # electrical Hz at full throttle
    a = math.exp(-dt / spec.rpm_jitter_tau)
    ac = np.zeros((n, 3))
    for _ in range(spec.count):
        jitter = lfilter([math.sqrt(1 - a * a) * spec.rpm_jitter], [1.0, -a], rng.standard_normal(n))
        f = f_full * throttle * (1.0 + jitter)
        phase = 2 * math.pi * (np.cumsum(f) * dt + rng.uniform()) - 2 * math.pi * f * lag
        scale = current / i_ref
        for k in range(3):
            # each axis sees the motor's field with its own phase (the field is not aligned
            # with one axis): a random, fixed phase per motor and axis
            ac[:, k] += scale * amp[k] * np.sin(phase + rng.uniform(0, 2 * math.pi))
    total = current * spec.count
    dc = total[:, None] * np.asarray(spec.dc_per_amp)[None, :]
    return ac, dc, total
