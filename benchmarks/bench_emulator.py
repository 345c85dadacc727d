"""Emulator speed: wall time per scenario at its thesis duration.

    python benchmarks/bench_emulator.py [--repeat 3] [--seed 0]

Prints, per scenario, the best of ``--repeat`` runs after one warm-up (numba compiles
then, and caches to disk): milliseconds per emulation and per 300 s of log. Scenarios
with yaw control run the firmware chunk by chunk (one filter period per step, so the
control loop sees each estimate); the others run it in one pass.
"""

from __future__ import annotations

import argparse
import time

from yawtune.emulator import emulate, list_scenarios


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    t0 = time.perf_counter()
    for sc in list_scenarios():
        emulate(sc.name, seed=args.seed, duration=2.0)
    print(f"warm-up (numba compile or cache load): {time.perf_counter() - t0:.2f} s")
    print(f"{'scenario':26s} {'duration':>9s} {'loop':>9s} {'ms':>8s} {'ms/300 s':>9s}")
    for sc in list_scenarios():
        best = min(_time(sc.name, args.seed) for _ in range(args.repeat))
        loop = "chunked" if sc.control_yaw else "one pass"
        print(f"{sc.name:26s} {sc.duration:8.0f}s {loop:>9s} {best * 1e3:8.0f} {best * 1e3 * 300 / sc.duration:9.0f}")


def _time(name: str, seed: int) -> float:
    t0 = time.perf_counter()
    emulate(name, seed=seed)
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
