"""Replay speed: the thesis filter against VQF's C++ ``updateBatch`` on the same data.

    python benchmarks/bench_replay.py [--hours 1] [--repeat 5]

Prints samples per second of
  * the thesis filter end to end (sensor stage + correct_yaw stage, as `yawtune replay`
    runs it) on one hour of 100 Hz data with changing roll/pitch,
  * the correct_yaw stage alone over cached sensor steps (what each optimiser trial runs),
  * VQF 6D+9D ``updateBatch`` (vqf package, C++) on the same gyro/acc/mag arrays,
and their ratios, best of ``--repeat`` runs after one warm-up (numba compiles then).
Also times the import of a one-hour 100 Hz CSV with 20 columns.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from yawtune.calibration import Calibration
from yawtune.filters.params import FilterParams
from yawtune.filters.thesis import filter_steps, sensor_steps
from yawtune.io.i8quatplay import read_i8quatplay, write_i8quatplay
from yawtune.log import Log
from yawtune.tilt import body_field


def make_data(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    yaw = np.cumsum(rng.normal(0, 0.2, n))
    roll = 15 * np.sin(2 * np.pi * t / 7.0) + rng.normal(0, 0.5, n)
    pitch = 12 * np.sin(2 * np.pi * t / 11.0) + rng.normal(0, 0.5, n)
    mag = body_field(yaw, pitch, roll, (0.202, 0.0, 0.442)) + rng.normal(0, 0.003, (n, 3))
    acc = -body_field(yaw, pitch, roll, (0.0, 0.0, 1.0)) + rng.normal(0, 0.01, (n, 3))
    gyro = rng.normal(0, 0.3, (n, 3))
    gyro[:, 2] += np.gradient(yaw, t)
    return t, gyro, acc, mag, roll, pitch


def best(fn, repeat):
    fn()  # warm-up: JIT compile / caches
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    import vqf

    n = int(args.hours * 3600 * 100)
    t, gyro, acc, mag, roll, pitch = make_data(n)
    # as a Log hands them over: one contiguous array per column
    gyro, mag = np.asfortranarray(gyro), np.asfortranarray(mag)
    params = FilterParams.preset("tab4")
    cal = Calibration(gyro_bias=np.zeros(3))
    bias = np.zeros(3)

    def thesis_full():
        s = sensor_steps(t, gyro, mag, roll, pitch, bias, cal, "corrected")
        filter_steps(s, params)

    steps = sensor_steps(t, gyro, mag, roll, pitch, bias, cal, "corrected")

    def thesis_stage2():
        filter_steps(steps, params)

    gyr_rad = np.ascontiguousarray(np.radians(gyro))
    acc_ms2 = np.ascontiguousarray(acc * 9.81)
    mag_ut = np.ascontiguousarray(mag * 100.0)

    def vqf_batch():
        vqf.VQF(0.01).updateBatch(gyr_rad, acc_ms2, mag_ut)

    t_full = best(thesis_full, args.repeat)
    t_stage2 = best(thesis_stage2, args.repeat)
    t_vqf = best(vqf_batch, args.repeat)
    rows = [("thesis filter, end to end", t_full), ("thesis correct_yaw stage (cached sensor steps)", t_stage2),
            ("VQF updateBatch (C++)", t_vqf)]
    print(f"{n} samples ({args.hours:g} h at 100 Hz), best of {args.repeat}")
    for name, sec in rows:
        print(f"  {name:<48s} {n / sec / 1e6:8.2f} M samples/s  ({sec * 1e3:7.1f} ms)")
    print(f"  ratio thesis end to end / VQF: {t_vqf / t_full:6.1f}x")
    print(f"  ratio correct_yaw stage / VQF: {t_vqf / t_stage2:6.1f}x")

    # import of a one-hour 100 Hz CSV with 20 columns
    cols = {"t": t}
    names = ["gyro_x", "gyro_y", "gyro_z", "mag_x", "mag_y", "mag_z", "acc_x", "acc_y", "acc_z", "roll", "pitch",
             "yaw_unfiltered", "yaw_filtered", "mag_angle", "filter_mode", "trust", "truth_yaw", "truth_pitch",
             "truth_roll"]
    arrays = [gyro[:, 0], gyro[:, 1], gyro[:, 2], mag[:, 0], mag[:, 1], mag[:, 2], acc[:, 0], acc[:, 1], acc[:, 2],
              roll, pitch, np.cumsum(gyro[:, 2]) * 0.01, np.cumsum(gyro[:, 2]) * 0.01, roll + pitch,
              np.zeros(n), np.ones(n), np.cumsum(gyro[:, 2]) * 0.01, pitch, roll]
    cols.update(dict(zip(names, arrays, strict=True)))
    with tempfile.TemporaryDirectory() as d:
        for dialect in ("de", "en"):
            path = Path(d) / f"hour_{dialect}.csv"
            write_i8quatplay(Log(pd.DataFrame(cols)), path, dialect)
            sec = best(lambda path=path: read_i8quatplay(path), max(1, args.repeat // 2))
            size = path.stat().st_size / 1e6
            print(f"  import of a 1 h, 20-column CSV ({dialect}, {size:.0f} MB): {sec:.2f} s")


if __name__ == "__main__":
    main()
