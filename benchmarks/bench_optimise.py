"""Benchmark of ``yawtune optimise`` (SPEC §9, issue 4): wall time and trials per second
of 1000 trials on the default suite (``thesis``), with 1 and with 2 worker processes.

    python benchmarks/bench_optimise.py [--trials 1000] [--workers 1,2] [--storage sqlite|journal|both]

The suite is emulated and prepared once (its time is printed separately: it is paid once
per run, not per trial); each measurement then runs a fresh study of ``--trials`` trials in a
temporary storage of the given kind (SQLite is the default storage of ``yawtune optimise``)
with the default sampler (multivariate TPE). Not a test: it prints numbers.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from yawtune import tuning  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=1000)
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    ap.add_argument("--storage", choices=("sqlite", "journal", "both"), default="sqlite")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()

    suite = tuning.THESIS_SUITE
    print(suite.describe())
    t0 = time.perf_counter()
    train, held = tuning.suite_logs(suite)
    t_suite = time.perf_counter() - t0
    samples = sum(len(tl.prepared) for tl in train)
    print(f"suite: {len(train)} training logs ({samples} samples), {len(held)} held-out logs; "
          f"emulated and prepared in {t_suite:.1f} s (once per run)")
    ev = tuning.Evaluator(train, "thesis", "rmse")
    from yawtune.filters.params import FilterParams

    p = FilterParams.preset("tab4")
    ev.values(p)
    n = 50
    t0 = time.perf_counter()
    for _ in range(n):
        ev.values(p)
    per_trial = (time.perf_counter() - t0) / n
    print(f"objective alone: {1e3 * per_trial:.2f} ms per trial ({samples / per_trial / 1e6:.0f} M samples/s) "
          f"on {os.cpu_count()} cores")

    kinds = ("sqlite", "journal") if args.storage == "both" else (args.storage,)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for kind in kinds:
            for workers in [int(w) for w in args.workers.split(",")]:
                storage = str(Path(tmp) / (f"bench-{kind}-{workers}." + ("db" if kind == "sqlite" else "log")))
                t0 = time.perf_counter()
                s = tuning.optimise(train, held, trials=args.trials, storage=storage, study_name="bench",
                                    workers=workers, seed=args.seed, out=None)
                wall = time.perf_counter() - t0
                done = s["trials"]["this_run"]
                rows.append((kind, workers, done, s["elapsed_s"], wall, done / s["elapsed_s"],
                             s["best"]["values"][0]))
    print(f"\n{'storage':8} {'workers':>7} {'trials':>7} {'trials [s]':>10} {'wall [s]':>9} "
          f"{'trials/s':>9} {'best rmse [deg]':>16}")
    for kind, w, done, el, wall, rate, best in rows:
        print(f"{kind:8} {w:7d} {done:7d} {el:10.1f} {wall:9.1f} {rate:9.1f} {best:16.3f}")
    print("\ntrials [s]: the study's trials alone; wall [s]: with opening the storage and the result table "
          "(train + held-out scores of the best set and tab3…tab6); the suite build above comes once on top")


if __name__ == "__main__":
    main()
