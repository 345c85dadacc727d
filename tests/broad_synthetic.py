"""Small synthetic trials in the BROAD file format (Laidig et al. 2021; see
``yawtune/io/broad.py``), for tests of what the benchmark prints: the layout at 2, 7 and
39 trials, not the filters' accuracy on real data (``tests/test_broad.py`` uses the real
trials when they are beside the checkout).

Each trial is a nearly level sensor at 285.714 Hz
like BROAD: ``imu_gyr`` rad/s, ``imu_acc`` m/s² and ``imu_mag`` µT in the sensor frame (z up)
consistent with ``opt_quat`` [w, x, y, z] sensor → ENU, plus seeded noise; a ``disturbed``
trial has a magnet-like field added to ``imu_mag`` in its middle third. The first and last
tenth are rest (``movement`` false), as in BROAD; in between the sensor is turned out
and back (one or two sweeps of 40–115° about the vertical, small tilts).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

RATE = 285.7142857142857  # Hz, BROAD's sampling_rate
#: 5.25 s: longer than Fusion's 3 s start-up (not scored), so that every row has a score
SAMPLES = 1500
#: the earth field in ENU, µT: north and down (Berlin: about 18 µT north, 46 µT down)
EARTH_FIELD_ENU = np.array([0.0, 18.0, -46.0])


def trial_names(count: int) -> list[str]:
    """``count`` trial names ``NN_<group>_<motion>``, the first ``undisturbed`` ones
    then ``disturbed``: BROAD's 23 and 16 of 39, in that proportion for other counts."""
    undisturbed = round(count * 23 / 39)
    names = []
    for k in range(1, count + 1):
        group = "undisturbed" if k <= undisturbed else "disturbed"
        sweeps, amplitude = _motion(k)
        names.append(f"{k:02d}_{group}_{sweeps}_sweep{'s' if sweeps > 1 else ''}_{amplitude}deg")
    return names


def _motion(seed: int) -> tuple[int, int]:
    """The out-and-back sweeps about the vertical of trial ``seed``: (count, amplitude deg)."""
    return 1 + seed % 2, 40 + 25 * (seed % 4)


def write_trial(path: Path, seed: int, samples: int = SAMPLES, disturbed: bool = False) -> None:
    """One BROAD-shaped HDF5 trial of ``samples`` samples at ``path``."""
    import h5py
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    # rest, then movement that comes back to where it started, then rest: the mean rate over
    # the trial is zero, so the gyro bias that yawtune takes as the mean of the first
    # samples (BIAS_SAMPLES, more than a short trial has) is the true one, zero
    start, end = samples // 10, samples - samples // 10
    phase = np.clip((np.arange(samples) - start) / (end - start), 0.0, 1.0)
    sweeps, amplitude = _motion(seed)
    yaw = 0.3 * seed + np.radians(amplitude) * (1.0 - np.cos(2.0 * np.pi * sweeps * phase)) / 2.0
    pitch = 0.10 * np.sin(2.0 * np.pi * phase)
    roll = 0.08 * np.sin(4.0 * np.pi * phase)
    r = Rotation.from_euler("ZYX", np.column_stack([yaw, pitch, roll]))  # sensor → ENU
    gyr = (r[:-1].inv() * r[1:]).as_rotvec() * RATE  # body rates between samples
    gyr = np.vstack([gyr, gyr[-1:]])
    acc = r.inv().apply([0.0, 0.0, 9.81])
    field = np.tile(EARTH_FIELD_ENU, (samples, 1))
    if disturbed:
        middle = slice(samples // 3, 2 * samples // 3)
        field[middle] += np.array([25.0, -10.0, 15.0]) * (1 + seed % 3)
    mag = r.inv().apply(field)
    quat = r.as_quat()[:, [3, 0, 1, 2]]  # scipy's [x, y, z, w] → [w, x, y, z]
    quat[: samples // 20] = np.nan  # an optical dropout at the start, as in BROAD
    movement = np.zeros(samples, dtype=bool)
    movement[start:end] = True
    with h5py.File(path, "w") as h:
        h.attrs["sampling_rate"] = RATE
        h.attrs["info"] = f"synthetic BROAD-shaped trial {path.stem} (tests/broad_synthetic.py)"
        h["imu_gyr"] = gyr + rng.normal(0.0, 0.002, gyr.shape)
        h["imu_acc"] = acc + rng.normal(0.0, 0.02, acc.shape)
        h["imu_mag"] = mag + rng.normal(0.0, 0.3, mag.shape)
        h["opt_quat"] = quat
        h["opt_pos"] = np.zeros((samples, 3))
        h["movement"] = movement


def write_trials(directory: Path, count: int, samples: int = SAMPLES) -> Path:
    """``count`` synthetic trials in ``directory`` (made if missing); returns ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    for k, name in enumerate(trial_names(count), start=1):
        write_trial(directory / f"{name}.hdf5", seed=k, samples=samples, disturbed="_disturbed_" in name)
    return directory
