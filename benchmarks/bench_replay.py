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
    replay` runs it, output arrays allocated as there, in fresh pages as a one-shot
    replay gets them; then the same with the memory reused: see :class:`Allocator`),
    then its parts:
      - ``PreparedLog(log)``: the conversions from a loaded log's columns to arrays,
      - the sensor stage, and its compiled kernels alone over pre-allocated arrays,
      - the filter (correct_yaw) stage, what each optimiser trial runs, and its kernel
        alone over pre-allocated outputs,
  * the arithmetic alone, "in cache": the fused sensor kernel and the filter kernel
    over one 512-sample block (it stays in L1) repeated to the same sample count, and
    the four divisions and one square root per sample that the sensor stage must keep
    to stay bit-identical (the |B| norm, the Euler rate, atan2's three) in a loop of
    their own — the floor that no rearrangement of the kernels goes below,
  * VQF 6D+9D ``updateBatch`` (vqf package, C++),
and ``ratio thesis end to end / VQF: N.Nx`` on its own line, then the time per sample
that 40x VQF would allow next to the in-cache arithmetic. Then the replay against its
own floor: ``ratio end to end / floor: N.Nx`` for the workspace path (a caller
replaying many logs keeps its outputs in a :class:`~yawtune.filters.thesis.Workspace`),
where floor = max(the in-cache arithmetic of both kernels, the memory traffic alone into
outputs allocated once), and the same for a one-shot replay in fresh pages (against the
memory traffic into fresh outputs). Peak memory stays near 1.6 GB at 10 h (VQF's outputs
included).

``--csv`` also times the import of a one-hour 100 Hz CSV with 20 columns.
"""

from __future__ import annotations

import argparse
import ctypes
import math
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's yawtune, not an installed one

from yawtune.calibration import Calibration  # noqa: E402
from yawtune.filters import thesis  # noqa: E402
from yawtune.filters.params import FilterParams  # noqa: E402
from yawtune.filters.thesis import Workspace, filter_steps, sensor_steps  # noqa: E402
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

    workspace = Workspace()

    def thesis_workspace():
        s = sensor_steps(t, gyro, mag, roll, pitch, bias, cal, "corrected", workspace=workspace)
        filter_steps(s, params, workspace=workspace)

    steps = sensor_steps(t, gyro, mag, roll, pitch, bias, cal, "corrected")
    timer.add(FULL, ALLOCATOR.fresh(thesis_full))
    timer.add(FULL_REUSED, thesis_full)
    # fresh pages for any allocation, as in the one-shot line: the workspace allocates none
    timer.add(FULL_WORKSPACE, ALLOCATOR.fresh(thesis_workspace))
    timer.add("  PreparedLog(log): columns to arrays", lambda: PreparedLog(log, cal))
    timer.add("  sensor stage (sensor_steps)", lambda: sensor_steps(t, gyro, mag, roll, pitch, bias, cal,
                                                                    "corrected"))
    for name, fn in sensor_kernels(t, gyro, mag, roll, pitch, bias, cal):
        timer.add(name, fn)
    timer.add("  filter stage (filter_steps)", lambda: filter_steps(steps, params))
    timer.add("    filter kernel, outputs pre-allocated", filter_kernel(steps, params))
    for name, fn in in_cache_kernels(t, gyro, mag, roll, pitch, bias, cal, steps, params):
        timer.add(name, ALLOCATOR.fresh(fn) if name in (MEMORY_ONLY, MEMORY_REUSED) else fn)
    timer.add(VQF_NAME, ALLOCATOR.fresh(lambda: vqf.VQF(0.01).updateBatch(gyr_rad, acc_ms2, mag_ut)))
    for _ in range(args.runs):
        timer.round()

    print(f"{n} samples ({args.hours:g} h at 100 Hz); median of {args.runs} runs of ≥ {args.min_time:g} s, "
          "spread min … max")
    for name in timer.fns:
        med = timer.median(name)
        lo, hi, rel = timer.spread(name)
        print(f"  {name:<44s} {n / med / 1e6:8.2f} M samples/s  {med * 1e3:8.1f} ms "
              f"({lo * 1e3:.1f} … {hi * 1e3:.1f}, ±{50 * rel:.0f} %)")
    vq = timer.runs[VQF_NAME]
    full = timer.runs[FULL]
    per_round = sorted(v / f for v, f in zip(vq, full, strict=True))
    vqf_median = timer.median(VQF_NAME)
    print(f"ratio thesis end to end / VQF: {vqf_median / timer.median(FULL):.1f}x")
    print(f"  (per round {per_round[0]:.1f} … {per_round[-1]:.1f}x; with memory reused "
          f"{vqf_median / timer.median(FULL_REUSED):.1f}x; filter stage alone / VQF: "
          f"{vqf_median / timer.median('  filter stage (filter_steps)'):.1f}x)")
    budget = vqf_median / 40 / n
    floor = timer.median(IN_CACHE_SENSOR) / n + timer.median(IN_CACHE_FILTER) / n
    print(f"per sample: 40x VQF allows {budget * 1e9:.1f} ns end to end; in cache, the two kernels'\n"
          f"  arithmetic takes {floor * 1e9:.1f} ns, of which the 4 divisions + 1 sqrt alone "
          f"{timer.median(IN_CACHE_DIVIDER) / n * 1e9:.1f} ns;\n"
          f"  the memory traffic alone (inputs read, fresh outputs filled) "
          f"{timer.median(MEMORY_ONLY) / n * 1e9:.1f} ns")
    arithmetic = timer.median(IN_CACHE_SENSOR) + timer.median(IN_CACHE_FILTER)
    for line, name, memory in (("ratio end to end / floor", FULL_WORKSPACE, MEMORY_REUSED),
                               ("  one-shot, fresh pages", FULL, MEMORY_ONLY)):
        floor = max(arithmetic, timer.median(memory))
        per_round = sorted(e / floor for e in timer.runs[name])
        print(f"{line}: {timer.median(name) / floor:.1f}x ({timer.median(name) / n * 1e9:.1f} ns per sample; "
              f"floor = max(arithmetic {arithmetic / n * 1e9:.1f}, memory {timer.median(memory) / n * 1e9:.1f}) ns; "
              f"per round {per_round[0]:.1f}…{per_round[-1]:.1f}x)")
    print("  (the first line is the workspace path, filters.thesis.Workspace: a caller replaying many logs; "
          "target ≤ 1.5x)")
    print(f"  peak memory (max RSS) {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6:.2f} GB")
    if args.csv:
        time_csv_import(t[:360_000], pl)


FULL = "thesis filter, end to end"
VQF_NAME = "VQF updateBatch (C++)"
FULL_REUSED = "  the same, memory reused"
FULL_WORKSPACE = "  the same, outputs in a Workspace"


class Allocator:
    """Whether a freed array's pages go back to the system (the next allocation then
    faults in fresh, zeroed pages: what a one-shot ``yawtune replay`` pays) or stay in
    the heap for the next one (a process replaying many logs). Left to glibc's dynamic
    thresholds this depends on what ran before: the same filter stage measured 58 ms
    and 26 ms in two versions of this benchmark. So every figure runs under a stated
    policy: ``fresh(fn)`` for the end to end, the memory-traffic floor and VQF, the
    reuse policy (set once, glibc's largest mmap threshold of 32 MB: up to 11.6 h of
    data) for everything else. Without glibc the policies are left as they are."""

    M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3

    def __init__(self) -> None:
        try:
            self.libc = ctypes.CDLL("libc.so.6")
            self.libc.mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
        except (OSError, AttributeError):
            self.libc = None
        self.reuse()

    def _set(self, mmap_threshold: int, trim_threshold: int) -> None:
        if self.libc is not None:
            self.libc.mallopt(self.M_MMAP_THRESHOLD, mmap_threshold)
            self.libc.mallopt(self.M_TRIM_THRESHOLD, trim_threshold)

    def reuse(self) -> None:
        self._set(32 << 20, 1 << 30)

    def fresh(self, fn):
        """``fn`` with every allocation ≥ 1 MB mapped anew and unmapped when freed."""

        def run():
            self._set(1 << 20, 1 << 20)
            try:
                return fn()
            finally:
                self.reuse()

        return run


ALLOCATOR = Allocator()


def sensor_kernels(t, gyro, mag, roll, pitch, bias, cal):
    """The sensor stage's compiled kernels alone over pre-allocated arrays: the fused
    one that ``sensor_steps`` runs (where filters/thesis/_sensor.py has it), and the per-sample and the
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


IN_CACHE_SENSOR = "  in cache: fused sensor kernel"
IN_CACHE_FILTER = "  in cache: filter kernel"
IN_CACHE_DIVIDER = "  in cache: its 4 divisions + 1 sqrt alone"
MEMORY_ONLY = "  memory alone: inputs read, fresh outputs"
MEMORY_REUSED = "  memory alone: inputs read, outputs reused"
_BLOCK = 512


def in_cache_kernels(t, gyro, mag, roll, pitch, bias, cal, steps, p):
    """The kernels' arithmetic without the memory traffic: each runs over one
    ``_BLOCK``-sample slice of the data (which stays in L1) repeated until it has done
    n samples. The last is a loop of just the correctly rounded operations the sensor
    stage cannot drop or replace while staying bit-identical: per sample the square
    root of |B|, the Euler rate's division and the three of atan2."""
    n = t.shape[0]
    reps = n // _BLOCK
    s = slice(0, _BLOCK)
    code = thesis.TILT_CODES["corrected"]
    g_full, m_full = thesis._rows(gyro, n), thesis._rows(mag, n)
    g3, m3 = g_full[:, s].copy(), m_full[:, s].copy()
    ts, rs, ps = t[s].copy(), roll[s].copy(), pitch[s].copy()
    b, psi, rate = np.empty(_BLOCK), np.empty(_BLOCK), np.empty(_BLOCK)
    db, hd, dy = steps.d_norm[s].copy(), steps.mag_heading[s].copy(), steps.d_yaw_gyro[s].copy()
    outs = _outputs(_BLOCK)
    opts = thesis.variant_options(p)
    none = np.empty(0)

    def sensor():
        _repeat_sensor(reps, ts, g3, m3, rs, ps, bias, cal.hard_iron, cal.soft_iron, code, thesis.new_sensor_state(),
                       b, psi, rate)

    def filt():
        _repeat_filter(reps, db, hd, dy, none, p.th_gyro, p.th_norm, p.th_diff, p.mean_size, p.period,
                       p.alpha_max, p.trust_step, opts, *thesis.new_filter_state(p), *outs)

    def divider():
        _divider_floor(reps, m3[0], m3[1], m3[2], g3[2], b, psi)

    def memory():
        # the end to end's unavoidable traffic: its inputs read once, its nine outputs
        # allocated as filter_steps does and written once, with additions only
        _memory_floor(t, g_full, m_full, roll, pitch, *_outputs(n, guard=False))

    kept = _outputs(n, guard=False)

    def memory_reused():
        # the same into outputs allocated once: the workspace path's traffic
        _memory_floor(t, g_full, m_full, roll, pitch, *kept)

    return [(IN_CACHE_SENSOR, sensor), (IN_CACHE_FILTER, filt), (IN_CACHE_DIVIDER, divider),
            (MEMORY_ONLY, memory), (MEMORY_REUSED, memory_reused)]


@njit(error_model="numpy")
def _memory_floor(t, g3, m3, roll, pitch, o0, o1, o2, o3, o4, o5, o6, o7, o8):
    gy, gz, mx, my, mz = g3[1], g3[2], m3[0], m3[1], m3[2]
    for i in range(t.shape[0]):
        a = t[i] + gy[i]
        b = gz[i] + mx[i]
        c = my[i] + mz[i]
        d = roll[i] + pitch[i]
        o0[i] = a
        o1[i] = b
        o2[i] = c
        o3[i] = d
        o4[i] = a + b
        o5[i] = c + d
        o6[i] = a > b
        o7[i] = c > d
        o8[i] = 1 if a > c else 0


@njit(error_model="numpy")
def _repeat_sensor(reps, t, g3, m3, roll, pitch, bias, hard, soft, code, st, b, psi, rate):
    for _ in range(reps):
        thesis._sensor_kernel(t, g3, m3, roll, pitch, bias, hard, soft, code, st, b, psi, rate)


@njit(error_model="numpy")
def _repeat_filter(reps, db, hd, dy, none, th_gyro, th_norm, th_diff, mean_size, period, alpha_max, trust_step,
                   opts, st, ring, o0, o1, o2, o3, o4, o5, o6, o7, o8, o9):
    for _ in range(reps):
        thesis._filter_kernel(db, hd, dy, none, none, th_gyro, th_norm, th_diff, mean_size, period, alpha_max,
                              trust_step, False, False, thesis.VARIANT_THESIS, opts, st, ring,
                              o0, o1, o2, o3, o4, o5, o6, o7, o8, o9)


@njit(error_model="numpy")
def _divider_floor(reps, mx, my, mz, q, out_a, out_b):
    for _ in range(reps):
        for i in range(mx.shape[0]):
            x, y, z, w = mx[i], my[i], mz[i], q[i]
            out_a[i] = math.sqrt(x * x + y * y + z * z) + (w + y) / (z + 2.0)
            out_b[i] = x / (abs(y) + 1.0) + (x - 1.0) / (x + 3.0) + (w * x) / (abs(z) + 1.0)


def _outputs(n: int, guard: bool = True) -> list[np.ndarray]:
    """The filter kernel's nine (n,) outputs as filter_steps allocates them, and with
    ``guard`` its (empty) guard column."""
    outs = [np.empty(n) for _ in range(6)] + [np.empty(n, np.bool_), np.empty(n, np.bool_), np.empty(n, np.int8)]
    return outs + [np.empty(0, np.int32)] if guard else outs


def filter_kernel(steps, p):
    n = len(steps)
    outs = _outputs(n)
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
