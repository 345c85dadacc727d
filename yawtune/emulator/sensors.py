"""Sensor models of the MinIMU-9 v2 (L3G4200D gyro, LSM303DLHC magnetometer and
accelerometer) with the AQopter firmware's register settings, and of the flight
vehicle's gyro/accelerometer (§5.4).

Every array here is sampled on the firmware's grid (100 Hz, ``SAMPLE_TIME 10``);
where a part runs at another output data rate (ODR) that is modelled explicitly:

- the gyro's noise is generated at its ODR, low-pass filtered as by its digital filter
  and decimated to what the firmware reads, so the low-frequency noise — which sets the
  error of the 2000-sample bias calibration — is that of the datasheet's noise density;
- the magnetometer runs at 220 Hz: the firmware reads the latest sample, taken up to
  4.5 ms earlier (:func:`mag_sample_lag`); 220 Hz > 100 Hz, so two reads never see the
  same sample and the noise of consecutive reads is independent.

Readings are quantised to the parts' digits and converted to engineering units the way
the firmware does (digits × sensitivity). The firmware computes in single precision
(AVR32, float32: about 7 significant digits); the emulated firmware hands its values on
rounded to a fixed resolution of that order — gyro 1e-6 dps, accelerometer 1e-6 g,
magnetometer 1e-7 G (float32 resolves 6e-8 G at 0.5 G) — far below one digit of the
sensor, so the CSV stays short and a replay sees exactly what the firmware used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._params import P

GYRO_DECIMALS = 6   # dps
ACC_DECIMALS = 6    # g
MAG_DECIMALS = 7    # G


# ---- gyroscopes --------------------------------------------------------------------------
@dataclass(frozen=True)
class GyroSpec:
    """A 3-axis MEMS gyroscope and its error budget. Rates in deg/s (dps)."""

    part: str = P("L3G4200D", "-", "thesis §4.3: Pololu MinIMU-9 v2")
    lsb_num: int = P(70, "mdps", "datasheet L3G4200D: 70 mdps/digit at FS = 2000 dps (design §8)")
    lsb_den: int = P(1000, "-", "(dps = digits · lsb_num / lsb_den)")
    full_scale: float = P(2000.0, "dps", "design §8: the firmware sets 2000 dps full scale (16-bit output)")
    odr: float = P(200.0, "Hz", "design §8: firmware sets 200 Hz ODR")
    cutoff: float = P(50.0, "Hz", "assumption: digital low-pass of the 200 Hz ODR setting (12.5…70 Hz possible)")
    noise_density: float = P(0.03, "dps/√Hz", "datasheet L3G4200D: rate noise density, typ. (design §8)")
    turn_on_bias: float = P(1.5, "dps", "assumption: 1σ zero-rate level per run and axis (datasheet bound "
                                       "±75 dps at FS 2000); removed by the calibration")
    temp_coeff: tuple[float, float, float] = P(
        (0.010, -0.008, 0.0152), "dps/°C",
        "z: set so that, with the warm-up below, the unfiltered yaw at rest drifts ≈5° in 300 s "
        "(thesis Abb. 8 and §5.2.2, ≈1°/min); x/y assumption; datasheet bound ±0.04 dps/°C")
    bias_instability: float = P(0.001, "dps", "assumption: 1σ of a first-order Gauss–Markov bias")
    bias_tau: float = P(100.0, "s", "assumption: correlation time of the bias instability")
    rate_random_walk: float = P(5e-5, "dps/√s", "assumption")
    vibration_bias: tuple[float, float, float] = P(
        (0.0, 0.0, 0.0), "dps", "bias shift with the motors at the reference throttle (vibration "
                                "rectification); 0 without motors")
    vibration_scatter: float = P(0.1, "-", "assumption: run-to-run 1σ spread of the vibration bias")
    vibration_noise: float = P(0.0, "dps", "RMS of the motor-vibration noise per sample at the reference throttle")

    @property
    def lsb(self) -> float:
        return self.lsb_num / self.lsb_den


L3G4200D = GyroSpec()

# The test quadrocopter of §5.3 carries the same MinIMU-9 v2 (the firmware still runs on
# the test board, §5.3). With the motors on, the unfiltered yaw drifts much more
# (§5.3.1: the vehicle turned ≈90° in 5 min under unfiltered yaw control, §5.3.6: "stark
# zugenommen"): modelled as the vibration-induced bias shift of a MEMS gyro.
L3G4200D_ON_QUAD = GyroSpec(
    vibration_bias=(0.05, -0.04, 0.285),
    vibration_noise=0.5,
)
_QUAD_VIB_SOURCE = ("z: thesis §5.3.1 (≈90° in 5 min under unfiltered control ⇒ ≈0.3 dps in total with "
                    "the static drift); x/y assumption")

# The flight vehicle of §5.4 has "gyro and accelerometer of another manufacturer" with a
# much smaller drift (§5.4.1: 1.1° in 5 min). Assumed: InvenSense MPU-6050 (a common
# combined part on quadrocopter boards of 2013); datasheet PS-MPU-6000A rev. 3.4.
MPU6050_GYRO = GyroSpec(
    part="MPU-6050 (assumed)",
    lsb_num=10, lsb_den=164,                 # 16.4 LSB/dps at ±2000 dps
    full_scale=2000.0,
    odr=1000.0, cutoff=42.0,                 # 1 kHz internal rate, DLPF 42 Hz
    noise_density=0.005,
    turn_on_bias=1.0,
    temp_coeff=(0.004, -0.003, 0.0030),
    bias_instability=0.0005, bias_tau=100.0,
    rate_random_walk=2e-5,
    vibration_bias=(0.004, -0.003, 0.005),
    vibration_noise=0.3,
)
_MPU_SOURCES = {
    "lsb_num": "datasheet MPU-6050: 16.4 LSB/dps at ±2000 dps",
    "odr": "datasheet MPU-6050: 1 kHz gyro rate with the DLPF on",
    "cutoff": "assumption: DLPF setting 42 Hz",
    "noise_density": "datasheet MPU-6050: 0.005 dps/√Hz",
    "temp_coeff": "z: set so that the unfiltered yaw at rest drifts ≈1.1° in 300 s (thesis §5.4.1, Abb. 44) "
                  "with the warm-up below; x/y assumption",
    "vibration_bias": "z: assumption, consistent with the unfiltered 2.0° at the 245 s checkpoint of §5.4.2",
}


@dataclass(frozen=True)
class Warmup:
    """Self-heating of the board after power-on: ΔT(t) = ΔT∞·(1 − exp(−(t − t_on)/τ)).
    The gyro bias follows through ``temp_coeff``; the calibration sees the start of it."""

    delta: float = P(2.0, "°C", "assumption: board temperature rise after power-on")
    tau: float = P(120.0, "s", "assumption: thermal time constant of the board")
    scatter: float = P(0.05, "-", "assumption: run-to-run 1σ spread of ΔT∞ (same lab, same board)")
    boot: float = P(2.0, "s", "assumption: time from power-on to the start of the bias calibration")


def temperature_rise(t_since_on, warm: Warmup, scale: float = 1.0) -> np.ndarray:
    """ΔT (n,) °C at ``t_since_on`` (n,) s after power-on."""
    return scale * warm.delta * (1.0 - np.exp(-np.maximum(np.asarray(t_since_on), 0.0) / warm.tau))


def gyro_error(spec: GyroSpec, n: int, dt: float, temperature, vibration, rng: np.random.Generator) -> np.ndarray:
    """Additive gyro error (n, 3) dps on a uniform grid of ``n`` samples ``dt`` s apart.

    temperature (n,) °C rise since power-on; vibration (n,) the vibration level
    (throttle/reference throttle)², 0 with the motors off.

    Sum of: turn-on bias (constant per run), temperature drift, bias instability
    (Gauss–Markov), rate random walk, vibration bias and noise, and the white rate noise
    generated at the ODR with density ``noise_density``, low-pass filtered at ``cutoff``
    (unity DC gain, so its low-frequency level is the datasheet's) and decimated.
    """
    from ._iir import lfilter  # numba loads with the first emulation, not the listing

    ratio = spec.odr * dt
    k = int(round(ratio))
    if abs(ratio - k) > 1e-9 or k < 1:
        raise ValueError(f"gyro ODR {spec.odr} Hz is not a multiple of the firmware rate {1 / dt} Hz")
    fine = n * k
    # white noise of one-sided density d at rate odr: σ² = d²·odr/2
    white = rng.standard_normal((fine, 3)) * (spec.noise_density * math.sqrt(spec.odr / 2.0))
    a = math.exp(-2.0 * math.pi * spec.cutoff / spec.odr)
    noise = lfilter([1.0 - a], [1.0, -a], white)[k - 1::k][:n]
    err = noise
    err += rng.standard_normal(3) * spec.turn_on_bias
    err += np.asarray(temperature)[:, None] * np.asarray(spec.temp_coeff)[None, :]
    g = math.exp(-dt / spec.bias_tau)
    gm0 = rng.standard_normal(3) * spec.bias_instability
    drive = rng.standard_normal((n, 3)) * spec.bias_instability * math.sqrt(1.0 - g * g)
    gm = lfilter([1.0], [1.0, -g], drive, zi=(g * gm0)[None, :])
    err += gm
    err += np.cumsum(rng.standard_normal((n, 3)), axis=0) * (spec.rate_random_walk * math.sqrt(dt))
    vib = np.asarray(vibration, dtype=np.float64)[:, None]
    vbias = np.asarray(spec.vibration_bias) * (1.0 + spec.vibration_scatter * rng.standard_normal(3))
    err += vib * vbias[None, :]
    err += vib * rng.standard_normal((n, 3)) * spec.vibration_noise
    return err


def quantise_gyro(rate, spec: GyroSpec) -> np.ndarray:
    """Reading (n, 3) dps of a true rate ``rate`` (n, 3) dps: digits clipped to 16 bit,
    converted back as the firmware does (digits · sensitivity)."""
    digits = np.clip(np.rint(np.asarray(rate) * spec.lsb_den / spec.lsb_num), -32768, 32767)
    return np.round(digits * spec.lsb_num / spec.lsb_den, GYRO_DECIMALS)


# ---- magnetometer -----------------------------------------------------------------------
@dataclass(frozen=True)
class MagSpec:
    """LSM303DLHC magnetometer with the firmware's settings (design §8)."""

    part: str = P("LSM303DLHC", "-", "thesis §4.3")
    gain_xy: float = P(400.0, "LSB/G", "datasheet LSM303DLHC: GN = 101 (±4.7 G), x and y")
    gain_z: float = P(355.0, "LSB/G", "datasheet LSM303DLHC: GN = 101 (±4.7 G), z")
    range: float = P(4.7, "G", "design §8: the firmware selects ±4.7 G")
    overflow: int = P(-4096, "digits", "datasheet LSM303DLHC: an axis beyond its range reads −4096")
    odr: float = P(220.0, "Hz", "design §8: firmware sets 220 Hz ODR")
    noise: float = P(3.4e-3, "G", "design §8 / thesis Abb. 30: white noise per axis giving ≈1° RMS heading "
                                  "noise at the Würzburg horizontal field (0.202 G) together with the "
                                  "quantisation (2.5 mG steps)")

    @property
    def gains(self) -> np.ndarray:
        return np.array([self.gain_xy, self.gain_xy, self.gain_z])

    def sigma_axes(self) -> np.ndarray:
        """(3,) G: RMS noise per axis at rest, white noise and quantisation together."""
        return np.sqrt(self.noise ** 2 + (1.0 / self.gains) ** 2 / 12.0)


LSM303DLHC_MAG = MagSpec()


def mag_reading(b, spec: MagSpec, quantise: bool = True) -> np.ndarray:
    """Reading (n, 3) G of the field ``b`` (n, 3) G at the sensor (noise already added).

    Each axis is converted to digits (gain_xy, gain_z); an axis beyond ±range reads the
    overflow code −4096 (so the firmware sees −10.24 G on x/y, −11.54 G on z)."""
    b = np.asarray(b, dtype=np.float64)
    if not quantise:
        return b.copy()
    gains = spec.gains
    counts = np.rint(b * gains)
    counts = np.where(np.abs(b) > spec.range, float(spec.overflow), counts)
    return np.round(counts / gains, MAG_DECIMALS)


def mag_sample_lag(n: int, dt: float, spec: MagSpec, rng: np.random.Generator) -> np.ndarray:
    """(n,) s: age of the latest magnetometer sample when the firmware reads at i·dt,
    for ODR samples at φ + k/odr with a random phase φ."""
    period = 1.0 / spec.odr
    phase = rng.uniform(0.0, period)
    t = np.arange(n) / (1.0 / dt)
    return np.mod(t - phase, period)


# ---- accelerometers ---------------------------------------------------------------------
@dataclass(frozen=True)
class AccSpec:
    """3-axis accelerometer. Specific force in g (at rest level: (0, 0, −1) g)."""

    part: str = P("LSM303DLHC", "-", "thesis §4.3")
    lsb_num: int = P(1, "mg", "datasheet LSM303DLHC: 1 mg/digit at ±2 g (12 bit)")
    lsb_den: int = P(1000, "-", "(g = digits · lsb_num / lsb_den)")
    full_scale: float = P(2.0, "g", "assumption: firmware's ±2 g setting")
    noise_density: float = P(220e-6, "g/√Hz", "assumption: typical of the LSM303 family (not in the datasheet)")
    offset: float = P(0.005, "g", "assumption: 1σ residual zero-g offset after the firmware's calibration "
                                  "(datasheet: ±60 mg uncalibrated)")
    temp_coeff: float = P(0.0005, "g/°C", "datasheet LSM303DLHC: zero-g level change ±0.5 mg/°C")
    vibration_rms: float = P(0.15, "g", "assumption: motor vibration at the reference throttle, per axis")

    @property
    def lsb(self) -> float:
        return self.lsb_num / self.lsb_den


LSM303DLHC_ACC = AccSpec()
MPU6050_ACC = AccSpec(part="MPU-6050 (assumed)", lsb_num=1, lsb_den=4096, full_scale=8.0,
                      noise_density=400e-6, offset=0.004, temp_coeff=0.0005, vibration_rms=0.2)
_MPU_ACC_SOURCES = {"lsb_num": "datasheet MPU-6050: 4096 LSB/g at ±8 g", "noise_density":
                    "datasheet MPU-6050: 400 µg/√Hz"}


def acc_error(spec: AccSpec, n: int, dt: float, temperature, vibration, offset, rng) -> np.ndarray:
    """Additive accelerometer error (n, 3) g: residual offset ``offset`` (3,) g (a
    property of the hardware), temperature drift, white noise and motor vibration."""
    sigma = spec.noise_density * math.sqrt(0.5 / dt)
    err = rng.standard_normal((n, 3)) * sigma
    err += np.asarray(offset)[None, :]
    err += np.asarray(temperature)[:, None] * spec.temp_coeff
    err += np.asarray(vibration)[:, None] * rng.standard_normal((n, 3)) * spec.vibration_rms
    return err


def quantise_acc(f, spec: AccSpec) -> np.ndarray:
    """Reading (n, 3) g of specific force ``f`` (n, 3) g, clipped to the full scale."""
    full = spec.full_scale * spec.lsb_den / spec.lsb_num
    digits = np.clip(np.rint(np.asarray(f) * spec.lsb_den / spec.lsb_num), -full, full - 1)
    return np.round(digits * spec.lsb_num / spec.lsb_den, ACC_DECIMALS)


SENSOR_SOURCE_OVERRIDES = {
    "L3G4200D_ON_QUAD": {"vibration_bias": _QUAD_VIB_SOURCE,
                         "vibration_noise": "assumption: 0.5 dps RMS with the motors at the reference throttle"},
    "MPU6050_GYRO": _MPU_SOURCES,
    "MPU6050_ACC": _MPU_ACC_SOURCES,
}
