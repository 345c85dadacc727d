"""Write the bit-identity reference of the thesis filter kernels (tests/test_thesis_reference.py).

    python tests/data/make_thesis_reference.py

thesis_reference_inputs.npz   a varied 2400-sample log, stored as float32 values (exact
                              in float64), so the inputs never depend on numpy's random
                              streams or libm: t s, gyro (n, 3) deg/s, mag (n, 3) G,
                              roll/pitch (n,) deg, and the calibration used.
thesis_reference.json         SHA-256 digests (first 16 hex digits) of every output
                              array of ``sensor_steps`` (per tilt mode) and of
                              ``filter_steps`` over a grid of variants, heading modes,
                              hold, mean_size and period, computed by the kernels as
                              they were before their rewrite for speed.

Regenerate only to *deliberately* change the filter's numbers: the point of the
fixture is that a faster kernel must reproduce these digests bit for bit.

The log has what tends to break vectorised or fused code: heading wraps across
±180° (fast turns both ways), roll/pitch up to ±90° (cos Θ → 0), samples with a zero
field (atan2(0, 0)), a strong magnet, repeated time stamps (dt = 0), a 2 s gap, and
exact zeros.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

N = 2400
PARAM_GRID = [(1, 1), (37, 7), (100, 10), (300, 13)]  # (mean_size, period)


def make_inputs() -> dict[str, np.ndarray]:
    from yawtune.tilt import body_field

    rng = np.random.default_rng(20261214)
    dt = rng.uniform(0.008, 0.012, N)
    dt[500:505] = 0.0          # repeated time stamps
    dt[1600] = 2.0             # a gap
    t = np.cumsum(dt)
    rate = np.zeros(N)
    rate[200:400] = 400.0      # fast turn, wraps the heading
    rate[900:1000] = -700.0
    rate[1800:1900] = 90.0
    yaw = np.cumsum(rate * dt) + np.cumsum(rng.normal(0, 0.3, N))
    roll = 25 * np.sin(t / 1.7) + rng.normal(0, 1.0, N)
    pitch = 20 * np.cos(t / 2.3) + rng.normal(0, 1.0, N)
    roll[1100:1110] = np.linspace(-90, 90, 10)
    pitch[1120:1130] = 90.0    # cos Θ ≈ 0
    pitch[1130:1135] = -90.0
    mag = body_field(yaw, pitch, roll, (0.202, 0.0, 0.442)) + rng.normal(0, 0.004, (N, 3))
    mag[1300:1400] += [0.3, -0.2, 0.1]   # a magnet
    mag[1450:1453] = 0.0                  # zero field
    gyro = rng.normal(0, 0.3, (N, 3)) + [0.4, -0.6, 0.25]
    gyro[:, 2] += rate
    gyro[2000:2010] = 0.0
    out = {"t": t, "gyro": gyro, "mag": mag, "roll": roll, "pitch": pitch,
           "bias": np.array([0.4, -0.6, 0.25]), "hard_iron": np.array([0.01, -0.02, 0.005]),
           "soft_iron": np.array([[1.02, 0.01, -0.02], [0.01, 0.97, 0.015], [-0.02, 0.015, 1.01]])}
    # float32 values: exactly representable, so the stored file is the definition
    return {k: v.astype(np.float32) for k, v in out.items()}


def digest(a: np.ndarray) -> str:
    """Bytes of the array with every NaN made the same quiet NaN (a NaN's payload is not
    a number the filter computes), so the digest pins every other bit."""
    a = np.ascontiguousarray(a)
    if a.dtype.kind == "f":
        a = np.where(np.isnan(a), np.float64("nan"), a).astype(a.dtype)
    return f"{a.dtype.str}:{hashlib.sha256(a.tobytes()).hexdigest()[:16]}"


def configs():
    """(key, tilt, variant, FilterParams kwargs) of every filter run in the fixture."""
    out = []
    for k, (tilt, variant, heading, hold) in enumerate(
            itertools.product(("corrected", "thesis", "off"), ("thesis", "reject", "concept1"),
                              ("relative", "absolute"), (False, True))):
        mean_size, period = PARAM_GRID[k % len(PARAM_GRID)]
        out.append((f"{tilt}/{variant}/{heading}/hold={hold}/m{mean_size}/p{period}", tilt, variant,
                    {"mean_size": mean_size, "period": period, "tilt": tilt, "heading": heading, "hold": hold,
                     "th_gyro": 2.0, "th_norm": 0.05, "th_diff": 0.5}))
    for mean_size, period in PARAM_GRID:
        for th in (0.01, 0.3, 30.0):
            out.append((f"corrected/thesis/th={th}/m{mean_size}/p{period}", "corrected", "thesis",
                        {"mean_size": mean_size, "period": period, "th_gyro": th, "th_norm": th / 10, "th_diff": th}))
    return out


def compute(inputs: dict[str, np.ndarray]) -> dict[str, str]:
    """Digest of every output array, keyed ``stage/config/array``."""
    from yawtune.calibration import Calibration
    from yawtune.filters.params import FilterParams
    from yawtune.filters.thesis import filter_steps, sensor_steps

    f = {k: v.astype(np.float64) for k, v in inputs.items()}
    cal = Calibration(gyro_bias=f["bias"], hard_iron=f["hard_iron"], soft_iron=f["soft_iron"])
    result = {}
    steps = {}
    for tilt in ("corrected", "thesis", "off"):
        s = sensor_steps(f["t"], f["gyro"], f["mag"], f["roll"], f["pitch"], f["bias"], cal, tilt)
        steps[tilt] = s
        for name in ("d_norm", "mag_heading", "d_yaw_gyro"):
            result[f"sensor/{tilt}/{name}"] = digest(getattr(s, name))
    for key, tilt, variant, kw in configs():
        out = filter_steps(steps[tilt], FilterParams(**kw), variant)
        for name, v in out.items():
            result[f"filter/{key}/{name}"] = digest(v)
    return result


def main() -> None:
    inputs = make_inputs()
    np.savez_compressed(HERE / "thesis_reference_inputs.npz", **inputs)
    loaded = dict(np.load(HERE / "thesis_reference_inputs.npz"))
    (HERE / "thesis_reference.json").write_text(json.dumps(compute(loaded), indent=0, sort_keys=True) + "\n")


if __name__ == "__main__":
    main()
