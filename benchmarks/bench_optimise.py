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
    ap.add_argument("--objective-runs", type=int, default=7, help="runs (median, spread) of the objective timing")
    ap.add_argument("--objective-only", action="store_true", help="time the objective only, no studies")
    ap.add_argument("--runner", choices=("optimise", "batched", "both"), default="both",
                    help="today's tuning.optimise, the batched ask/tell prototype (_batch_runner), or both")
    ap.add_argument("--batch", type=int, default=8, help="K: trials per batch of the batched runner")
    args = ap.parse_args()

    suite = tuning.THESIS_SUITE
    print(suite.describe())
    t0 = time.perf_counter()
    train, held = tuning.suite_logs(suite)
    t_suite = time.perf_counter() - t0
    samples = sum(len(tl.prepared) for tl in train)
    print(f"suite: {len(train)} training logs ({samples} samples), {len(held)} held-out logs; "
          f"emulated and prepared in {t_suite:.1f} s (once per run)")
    objective_times(train, samples, args.objective_runs)
    if args.objective_only:
        return

    kinds = ("sqlite", "journal") if args.storage == "both" else (args.storage,)
    if args.runner in ("batched", "both"):
        batched_times(train, kinds, [int(w) for w in args.workers.split(",")], args)
    if args.runner == "batched":
        return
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
    print("\ntoday's tuning.optimise (study.optimize, one trial per call):")
    print(f"{'storage':8} {'workers':>7} {'trials':>7} {'trials [s]':>10} {'wall [s]':>9} "
          f"{'trials/s':>9} {'best rmse [deg]':>16}")
    for kind, w, done, el, wall, rate, best in rows:
        print(f"{kind:8} {w:7d} {done:7d} {el:10.1f} {wall:9.1f} {rate:9.1f} {best:16.3f}")
    print("\ntrials [s]: the study's trials alone; wall [s]: with opening the storage and the result table "
          "(train + held-out scores of the best set and tab3…tab6); the suite build above comes once on top")


def batched_times(train, kinds, worker_counts, args) -> None:
    """``args.trials`` trials of a fresh study with the batched ask/tell prototype
    (yawtune/_batch_runner.py): wall time, and per worker the time in the objective
    (BatchEvaluator, one thread per worker) and in Optuna (sampler + storage) apart."""
    import optuna

    from yawtune import _batch_runner as br
    from yawtune.filters.batch import BatchEvaluator

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    space = tuning.parse_space()
    ev = BatchEvaluator.from_logs(train, "thesis", "rmse", threads=1)
    ev.values([space.base()])  # compile / load the cache before forking
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for kind in kinds:
            for workers in worker_counts:
                spec = str(Path(tmp) / (f"batched-{kind}-{workers}." + ("db" if kind == "sqlite" else "log")))
                st = tuning.open_storage(spec)
                study = optuna.create_study(study_name="bench", storage=st)
                for values in tuning.preset_starts(space):
                    study.enqueue_trial(values)
                tuning.close_storage(st)
                t0 = time.perf_counter()
                out = br.run_workers("bench", spec, space, ev, lambda i: tuning.make_sampler("tpe", args.seed + i),
                                     args.trials, batch=args.batch, workers=workers, seed=args.seed)
                wall = time.perf_counter() - t0
                st = tuning.open_storage(spec)
                best = optuna.load_study(study_name="bench", storage=st).best_value
                tuning.close_storage(st)
                rows.append((kind, workers, sum(out["written"]), wall, max(out["objective_s"]),
                             max(out["optuna_s"]), best, max(out["sample_s"]), max(out["write_s"]),
                             max(out["sync_s"])))
    print(f"\nbatched ask/tell prototype (K = {args.batch}), load average {os.getloadavg()[0]:.1f}:")
    print(f"{'storage':8} {'workers':>7} {'trials':>7} {'wall [s]':>9} {'objective [s]':>14} {'optuna [s]':>11} "
          f"{'(sampler':>9} {'writes':>7} {'reads)':>7} {'trials/s':>9} {'best rmse [deg]':>16}")
    for kind, w, done, wall, obj, opt, best, smp, wr, rd in rows:
        print(f"{kind:8} {w:7d} {done:7d} {wall:9.1f} {obj:14.1f} {opt:11.1f} {smp:9.1f} {wr:7.1f} {rd:7.1f} "
              f"{done / wall:9.1f} {best:16.3f}")
    print("objective / optuna [s]: per worker (the busiest), the BatchEvaluator calls and the rest; of the rest: "
          "the TPE sampler, the storage writes (add_trials) and reads (the others' trials, the count)")


def random_sets(n: int, seed: int = 0):
    """``n`` parameter sets drawn from the default search space (log-uniform), as a
    study's trials would be."""
    import numpy as np

    from yawtune.filters.params import FilterParams

    rng = np.random.default_rng(seed)
    r = tuning.DEFAULT_RANGES

    def draw(name: str) -> float:
        return float(np.exp(rng.uniform(np.log(r[name].low), np.log(r[name].high))))

    return [FilterParams(th_gyro=draw("th_gyro"), th_norm=draw("th_norm"), th_diff=draw("th_diff"),
                         mean_size=int(round(draw("mean_size"))), name=f"s{i}") for i in range(n)]


def objective_times(train, samples: int, runs: int) -> None:
    """Per-trial objective time: today's Evaluator (one set per call) against the batch
    evaluator with K sets per call on 1 and 2 threads. Round-robin runs of 64 trials
    each, median and spread (min … max) printed."""
    import statistics

    from yawtune.filters.batch import BatchEvaluator

    sets = random_sets(64, seed=3)
    ev = tuning.Evaluator(train, "thesis", "rmse")
    cases = {"Evaluator (today), 1 set per call": (lambda s: [ev.values(p) for p in s], 1)}
    for threads in (1, 2):
        b = BatchEvaluator.from_logs(train, "thesis", "rmse", threads=threads)
        for k in (1, 8, 32):
            cases[f"BatchEvaluator K={k:<2d} threads={threads}"] = (b.values, k)
    times: dict[str, list[float]] = {name: [] for name in cases}
    for fn, k in cases.values():
        fn(sets[:k])  # warm-up: compile / load the cache
    for _ in range(runs):
        for name, (fn, k) in cases.items():
            t0 = time.perf_counter()
            for a in range(0, len(sets), k):
                fn(sets[a:a + k])
            times[name].append((time.perf_counter() - t0) / len(sets))
    load = os.getloadavg()[0]
    print(f"objective per trial ({len(train)} logs, {samples} samples), median of {runs} runs of {len(sets)} "
          f"trials, {os.cpu_count()} cores, load average {load:.1f}:")
    base = statistics.median(times["Evaluator (today), 1 set per call"])
    for name, ts in times.items():
        med = statistics.median(ts)
        print(f"  {name:<36s} {1e3 * med:6.2f} ms  ({1e3 * min(ts):.2f} … {1e3 * max(ts):.2f})  "
              f"{samples / med / 1e6:5.0f} M samples/s  {base / med:4.1f}x")


if __name__ == "__main__":
    main()
