"""Replay speed: the thesis filter against VQF's C++ ``updateBatch`` on the same data.

    python benchmarks/bench_replay.py [--hours 10] [--runs 7] [--min-time 0.5]

Data: ``--hours`` of 100 Hz samples (default 10 h = 3.6 M samples, 9 doubles each) with
changing roll/pitch, a random-walk heading and sensor noise. Every figure is the median
of ``--runs`` runs, with the spread (min … max and max−min relative to the median); a run
repeats its pass until ``--min-time`` s have elapsed. The runs go round-robin over all
the measured stages, so a change in the machine's load hits every figure alike, and
VQF is timed in the same rounds on the same arrays. After one warm-up pass each (numba
compiles then).

Printed, in samples per second:
  * the thesis filter end to end (``sensor_steps`` + ``filter_steps``, as `yawtune
    replay` runs it, output arrays allocated as there), then its parts:
      - ``PreparedLog(log)``: the conversions from a loaded log's columns to arrays,
      - the sensor stage, and its compiled kernels alone over pre-allocated arrays,
      - the filter (correct_yaw) stage, what each optimiser trial runs, and its kernel
        alone over pre-allocated outputs (the difference is the outputs' allocation:
        fresh memory costs the kernel's page faults and zeroing),
  * VQF 6D+9D ``updateBatch`` (vqf package, C++),
and ``ratio thesis end to end / VQF: N.Nx`` on its own line. Peak memory stays near
1.5 GB at 10 h (VQF's outputs included).

``--csv`` also times the import of a one-hour 100 Hz CSV with 20 columns.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's yawtune, not an installed one

from yawtune.calibration import Calibration  # noqa: E402
from yawtune.filters import thesis  # noqa: E402
from yawtune.filters.params import FilterParams  # noqa: E402
from yawtune.filters.thesis import filter_steps, sensor_steps  # noqa: E402
from yawtune.log import Log  # noqa: E402
from yawtune.replay import PreparedLog  # noqa: E402
from yawtune.tilt import body_field  # noqa: E402


def make_data(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    yaw = np.cumsum(rng.normal(0, 0.2, n))
    roll = 15 * np.sin(2 * np.pi * t / 7.0) + rng.normal(0, 0.5, n)
    pitch = 12 * np.sin(2 * np.pi * t / 11.0) + rng.normal(0, 0.5, n)
    mag = np.empty((n, 3))
    acc = np.empty((n, 3))
    step = 500_000  # body_field makes (n, 3, 3) rotations: keep them small
    for a in range(0, n, step):
        s = slice(a, a + step)
        mag[s] = body_field(yaw[s], pitch[s], roll[s], (0.202, 0.0, 0.442))
        acc[s] = -body_field(yaw[s], pitch[s], roll[s], (0.0, 0.0, 1.0))
    mag += rng.normal(0, 0.003, (n, 3))
    acc += rng.normal(0, 0.01, (n, 3))
    gyro = rng.normal(0, 0.3, (n, 3))
    gyro[:, 2] += np.gradient(yaw, t)
    return t, gyro, acc, mag, roll, pitch


class Timer:
    """Median of round-robin runs: each run repeats ``fn`` until ``min_time`` s passed."""

    def __init__(self, min_time: float) -> None:
        self.min_time = min_time
        self.fns: dict[str, callable] = {}
        self.runs: dict[str, list[float]] = {}

    def add(self, name: str, fn) -> None:
        fn()  # warm-up: JIT compile, caches
        self.fns[name] = fn
        self.runs[name] = []

    def round(self) -> None:
        for name, fn in self.fns.items():
            reps = 0
            t0 = time.perf_counter()
            while True:
                fn()
                reps += 1
                el = time.perf_counter() - t0
                if el >= self.min_time:
                    break
            self.runs[name].append(el / reps)

    def median(self, name: str) -> float:
        return statistics.median(self.runs[name])

    def spread(self, name: str) -> tuple[float, float, float]:
        r = self.runs[name]
        return min(r), max(r), (max(r) - min(r)) / self.median(name)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--hours", type=float, default=10.0)
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--min-time", type=float, default=0.5, help="s per run (the pass is repeated)")
    ap.add_argument("--csv", action="store_true", help="also time the import of a 1 h, 20-column CSV")
    args = ap.parse_args()
    import vqf

    n = int(args.hours * 3600 * 100)
    t, gyro, acc, mag, roll, pitch = make_data(n)
    params = FilterParams.preset("tab4")
    cal = Calibration(gyro_bias=np.zeros(3))
    frame = pd.DataFrame({"t": t, "gyro_x": gyro[:, 0], "gyro_y": gyro[:, 1], "gyro_z": gyro[:, 2],
                          "mag_x": mag[:, 0], "mag_y": mag[:, 1], "mag_z": mag[:, 2], "roll": roll, "pitch": pitch})
    log = Log(frame)
    # the arrays exactly as replay hands them to the filter
    pl = PreparedLog(log, cal)
    t, gyro, mag, roll, pitch, bias = pl.t, pl.gyro, pl.mag, pl.roll, pl.pitch, pl.bias
    gyr_rad = np.ascontiguousarray(np.radians(gyro))
    acc_ms2 = np.ascontiguousarray(acc * 9.81)
    mag_ut = np.ascontiguousarray(mag * 100.0)
    del acc, frame

    timer = Timer(args.min_time)

    def thesis_full():
        s = sensor_steps(t, gyro, mag, roll, pitch, bias, cal, "corrected")
        filter_steps(s, params)

    steps = sensor_steps(t, gyro, mag, roll, pitch, bias, cal, "corrected")
    timer.add("thesis filter, end to end", thesis_full)
    timer.add("  PreparedLog(log): columns to arrays", lambda: PreparedLog(log, cal))
    timer.add("  sensor stage (sensor_steps)", lambda: sensor_steps(t, gyro, mag, roll, pitch, bias, cal,
                                                                    "corrected"))
    for name, fn in sensor_kernels(t, gyro, mag, roll, pitch, bias, cal):
        timer.add(name, fn)
    timer.add("  filter stage (filter_steps)", lambda: filter_steps(steps, params))
    timer.add("    filter kernel, outputs pre-allocated", filter_kernel(steps, params))
    timer.add("VQF updateBatch (C++)", lambda: vqf.VQF(0.01).updateBatch(gyr_rad, acc_ms2, mag_ut))
    for _ in range(args.runs):
        timer.round()

    print(f"{n} samples ({args.hours:g} h at 100 Hz); median of {args.runs} runs of ≥ {args.min_time:g} s, "
          "spread min … max")
    for name in timer.fns:
        med = timer.median(name)
        lo, hi, rel = timer.spread(name)
        print(f"  {name:<44s} {n / med / 1e6:8.2f} M samples/s  {med * 1e3:8.1f} ms "
              f"({lo * 1e3:.1f} … {hi * 1e3:.1f}, ±{50 * rel:.0f} %)")
    vq = timer.runs["VQF updateBatch (C++)"]
    full = timer.runs["thesis filter, end to end"]
    per_round = sorted(v / f for v, f in zip(vq, full, strict=True))
    print(f"ratio thesis end to end / VQF: {timer.median('VQF updateBatch (C++)') / timer.median(full_name()):.1f}x")
    print(f"  (per round {per_round[0]:.1f} … {per_round[-1]:.1f}x; filter stage alone / VQF: "
          f"{timer.median('VQF updateBatch (C++)') / timer.median('  filter stage (filter_steps)'):.1f}x)")
    print(f"  peak memory (max RSS) {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6:.2f} GB")
    if args.csv:
        time_csv_import(t[:360_000], pl)


def full_name() -> str:
    return "thesis filter, end to end"


def sensor_kernels(t, gyro, mag, roll, pitch, bias, cal):
    """The sensor stage's compiled kernels alone over pre-allocated arrays: the fused
    one that ``sensor_steps`` runs (where thesis.py has it), and the per-sample and the
    sample-to-sample kernel each over the whole log."""
    n = t.shape[0]
    code = thesis.TILT_CODES["corrected"]
    out = [np.empty(n) for _ in range(4)]
    g3, m3 = thesis._rows(gyro, n), thesis._rows(mag, n)
    b, psi, rate, tmp = out

    def sample():
        thesis._sample_kernel(g3, m3, roll, pitch, bias, cal.hard_iron, cal.soft_iron, code, b, psi, rate, tmp)

    def sequence():
        thesis._sequence_kernel(t, b, psi, rate, thesis.new_sensor_state(), tmp, psi, rate)

    kernels = [("    sample kernel alone (pre-allocated)", sample),
               ("    sequence kernel alone (pre-allocated)", sequence)]
    if hasattr(thesis, "_sensor_kernel"):
        def fused():
            thesis._sensor_kernel(t, g3, m3, roll, pitch, bias, cal.hard_iron, cal.soft_iron, code,
                                  thesis.new_sensor_state(), b, psi, rate)

        kernels.insert(0, ("    fused sensor kernel (pre-allocated)", fused))
    return kernels


def filter_kernel(steps, p):
    n = len(steps)
    outs = [np.empty(n) for _ in range(6)] + [np.empty(n, np.bool_), np.empty(n, np.bool_), np.empty(n, np.int8),
                                              np.empty(0, np.int32)]
    opts = thesis.variant_options(p)
    norm, vert = thesis.field_arrays(steps, p)

    def run():
        st, ring = thesis.new_filter_state(p)
        thesis._filter_kernel(steps.d_norm, steps.mag_heading, steps.d_yaw_gyro, norm, vert, p.th_gyro, p.th_norm,
                              p.th_diff, p.mean_size, p.period, p.alpha_max, p.trust_step, False, False,
                              thesis.VARIANT_THESIS, opts, st, ring, *outs)

    return run


def time_csv_import(t, pl) -> None:
    from yawtune.io.i8quatplay import read_i8quatplay, write_i8quatplay

    n = t.shape[0]
    g, m = pl.gyro[:n], pl.mag[:n]
    names = ["gyro_x", "gyro_y", "gyro_z", "mag_x", "mag_y", "mag_z", "acc_x", "acc_y", "acc_z", "roll", "pitch",
             "yaw_unfiltered", "yaw_filtered", "mag_angle", "filter_mode", "trust", "truth_yaw", "truth_pitch",
             "truth_roll"]
    yaw = np.cumsum(g[:, 2]) * 0.01
    arrays = [g[:, 0], g[:, 1], g[:, 2], m[:, 0], m[:, 1], m[:, 2], m[:, 0], m[:, 1], m[:, 2], pl.roll[:n],
              pl.pitch[:n], yaw, yaw, pl.roll[:n] + pl.pitch[:n], np.zeros(n), np.ones(n), yaw, pl.pitch[:n],
              pl.roll[:n]]
    cols = {"t": t, **dict(zip(names, arrays, strict=True))}
    with tempfile.TemporaryDirectory() as d:
        for dialect in ("de", "en"):
            path = Path(d) / f"hour_{dialect}.csv"
            write_i8quatplay(Log(pd.DataFrame(cols)), path, dialect)
            times = []
            for _ in range(3):
                t0 = time.perf_counter()
                read_i8quatplay(path)
                times.append(time.perf_counter() - t0)
            size = path.stat().st_size / 1e6
            print(f"  import of a 1 h, 20-column CSV ({dialect}, {size:.0f} MB): median of 3 "
                  f"{statistics.median(times):.2f} s")


if __name__ == "__main__":
    main()
