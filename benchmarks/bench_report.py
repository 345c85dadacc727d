"""The report's time: ``yawtune report --quick`` and ``yawtune report``.

    python benchmarks/bench_report.py [--runs 3] [--full] [--baseline DIR]

Each run is a fresh process of the installed ``yawtune`` (the numba cache filled by a
warm-up run first), PDF and PNGs written to a temporary directory. Printed per run: wall
seconds, CPU seconds (user + sys of the process and its children: the forked emulation
worker and PNG writer count), the load average before it, and the stage seconds that
``--verbose`` prints. Then the median and spread (min…max) of wall and CPU seconds.

``--baseline DIR``: a copy of the package (``DIR/yawtune``) run round-robin with this one,
through ``PYTHONPATH`` (the same interpreter; each run starts in its temporary directory, so
that ``python -m`` does not find the checkout it was started from first), so that the machine's load
hits both alike; the line ``ratio this / baseline`` divides the median CPU and wall seconds,
the line ``paired`` gives the median of the rounds' own ratios.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _yawtune() -> list[str]:
    return [sys.executable, "-m", "yawtune"]


def _once(args: list[str], env: dict[str, str]) -> tuple[float, float, dict[str, tuple[float, float]]]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = subprocess.run([*_yawtune(), "report", *args, "--out", str(Path(tmp) / "r.pdf")],
                             capture_output=True, text=True, env=env, check=False, cwd=tmp)
        wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if res.returncode != 0:
        sys.exit(f"yawtune report failed: {res.stderr.strip().splitlines()[-1:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    stages = {m[0]: (float(m[1]), float(m[2]))
              for m in re.findall(r"^([a-zA-Z ]+): (\d+\.\d) s \(CPU (\d+\.\d) s\)$", res.stderr, flags=re.M)}
    return wall, cpu, stages


def _spread(xs: list[float]) -> str:
    return f"{statistics.median(xs):.1f} s ({min(xs):.1f}…{max(xs):.1f})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--full", action="store_true", help="the default report (5 seeds) instead of --quick")
    ap.add_argument("--baseline", type=Path, help="a directory holding another copy of the yawtune package")
    a = ap.parse_args()
    args = ["--verbose"] + ([] if a.full else ["--quick"])
    variants = {"this": dict(os.environ)}
    if a.baseline is not None:
        env = dict(os.environ)
        env["PYTHONPATH"] = str(a.baseline.resolve())
        variants["baseline"] = env
        args_of = {"this": args, "baseline": [x for x in args if x != "--verbose"]}
    else:
        args_of = {"this": args}
    _once(args_of["this"], variants["this"])  # warm-up: numba's cache, the page cache
    figures: dict[str, tuple[list[float], list[float]]] = {k: ([], []) for k in variants}
    print(f"yawtune report {' '.join(args)}: {a.runs} runs{' round-robin with the baseline' * bool(a.baseline)}")
    for k in range(a.runs):
        for name, env in variants.items():
            load = os.getloadavg()[0]
            wall, cpu, stages = _once(args_of[name], env)
            figures[name][0].append(wall)
            figures[name][1].append(cpu)
            shown = ", ".join(f"{s} {v:.1f} ({c:.1f})" for s, (v, c) in stages.items())
            print(f"  run {k + 1} {name:8s} load {load:.2f}: wall {wall:.1f} s, CPU {cpu:.1f} s"
                  + (f"; stages, wall (CPU) [s]: {shown}" if shown else ""))
    for name, (walls, cpus) in figures.items():
        print(f"{name}: wall {_spread(walls)}, CPU user+sys {_spread(cpus)}")
    if a.baseline is not None:
        w = statistics.median(figures["this"][0]) / statistics.median(figures["baseline"][0])
        c = statistics.median(figures["this"][1]) / statistics.median(figures["baseline"][1])
        print(f"ratio this / baseline: wall {w:.2f}x, CPU {c:.2f}x")
        # the two runs of a round are seconds apart, so their ratio is the least touched by the
        # machine's speed, which drifts by up to 1.7x over minutes here
        pairs = [t / b for t, b in zip(figures["this"][0], figures["baseline"][0], strict=True)]
        cpu_pairs = [t / b for t, b in zip(figures["this"][1], figures["baseline"][1], strict=True)]
        print(f"paired (run k this / run k baseline): wall {statistics.median(pairs):.2f}x "
              f"({min(pairs):.2f}…{max(pairs):.2f}), CPU {statistics.median(cpu_pairs):.2f}x; "
              f"this faster in {sum(r < 1.0 for r in pairs)} of {len(pairs)} rounds")


if __name__ == "__main__":
    main()
