"""Benchmark of ``yawtune optimise`` (design §9): wall time and trials per second
of 1000 trials on the default suite (``thesis``), with 1 and with 2 worker processes.

    python benchmarks/bench_optimise.py [--trials 1000] [--workers 1,2] [--storage sqlite|journal|both]

The suite is emulated and prepared once (its time is printed separately: it is paid once
per run, not per trial); each measurement then runs a fresh study of ``--trials`` trials in a
temporary storage of the given kind (SQLite is the default storage of ``yawtune optimise``)
with the default sampler (multivariate TPE). Not a test: it prints numbers.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from yawtune import tuning  # noqa: E402
from yawtune.tuning.batched import BATCH_SIZE  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=1000)
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    ap.add_argument("--storage", choices=("sqlite", "journal", "both"), default="sqlite")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--objective-runs", type=int, default=7, help="runs (median, spread) of the objective timing")
    ap.add_argument("--objective-only", action="store_true", help="time the objective only, no studies")
    ap.add_argument("--runner", choices=("before", "after", "both"), default="both",
                    help="before: study.optimize, one trial per call; after: yawtune optimise's batched runner")
    ap.add_argument("--runs", type=int, default=3, help="runs of each case (median and spread printed)")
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
    runners = ("before", "after") if args.runner == "both" else (args.runner,)
    study_times(train, kinds, [int(w) for w in args.workers.split(",")], runners, args)


def _fresh_study(spec: str, space) -> None:
    import optuna

    st = tuning.open_storage(spec)
    study = optuna.create_study(study_name="bench", storage=st)
    for values in tuning.preset_starts(space):
        study.enqueue_trial(values)
    tuning.close_storage(st)


def _before(spec, space, ev, seed, target, timing) -> None:
    """Before the batched trial loop: ``study.optimize``, one trial per call (Evaluator, one set)."""
    import optuna
    from optuna.trial import TrialState

    st = tuning.open_storage(spec)
    study = optuna.load_study(study_name="bench", storage=st, sampler=tuning.make_sampler("tpe", seed))
    base = space.base()
    t_obj = [0.0]

    def objective(trial):
        p = base.replace(**{r.name: r.suggest(trial) for r in space.ranges}, name="trial")
        t0 = time.perf_counter()
        v = ev.values(p)[0]
        t_obj[0] += time.perf_counter() - t0
        return v

    def stop_at_target(study, trial):
        if len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))) >= target:
            study.stop()

    t0 = time.perf_counter()
    while len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))) < target:
        # (two workers may take the same enqueued trial on SQLite: the other one told it; go on)
        with contextlib.suppress(optuna.exceptions.UpdateFinishedTrialError, ValueError):
            study.optimize(objective, n_trials=target, callbacks=[stop_at_target], gc_after_trial=False)
    timing.update(objective_s=t_obj[0], optuna_s=time.perf_counter() - t0 - t_obj[0])
    tuning.close_storage(st)


def _after(spec, space, ev, seed, target, workers, timing) -> None:
    """The engine of ``yawtune optimise`` (tuning.batched.run_batched)."""
    from yawtune.tuning.batched import run_batched

    st = tuning.open_storage(spec)
    run_batched("bench", st, space, ev, tuning.make_sampler("tpe", seed, batch=BATCH_SIZE), target, workers=workers,
                seed=seed,
                owner=f"bench:{os.getpid()}", timing=timing)
    tuning.close_storage(st)


def _run_forked(fn, workers: int) -> list[dict]:
    """``fn(i, timing)`` in ``workers`` forked processes; their timings."""
    import multiprocessing

    if workers == 1:  # in this process, as yawtune optimise runs one worker (the kernel's threads work here)
        timing: dict = {}
        fn(0, timing)
        return [timing]
    ctx = multiprocessing.get_context("fork")
    results = ctx.Queue()

    def main(i):
        timing: dict = {}
        try:
            fn(i, timing)
        except BaseException as exc:  # noqa: BLE001 - reported by the parent
            timing["error"] = f"{type(exc).__name__}: {exc}"
        results.put(timing)

    procs = [ctx.Process(target=main, args=(i,)) for i in range(workers)]
    for p in procs:
        p.start()
    out = [results.get(timeout=3600) for _ in procs]
    for p in procs:
        p.join(timeout=60)
    errors = [tm["error"] for tm in out if "error" in tm]
    if errors:
        raise RuntimeError(f"a worker failed: {errors[0]}")
    return out


def study_times(train, kinds, worker_counts, runners, args) -> None:
    """``args.trials`` trials of a fresh study, ``args.runs`` times per case: wall time, and
    of the busiest worker the time in the objective and in Optuna (sampler, storage) apart."""
    import statistics

    import optuna

    from yawtune.filters.batch import BatchEvaluator

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    space = tuning.parse_space()
    ev1 = tuning.Evaluator(train, "thesis", "rmse")
    batch = {t: BatchEvaluator.from_logs(train, "thesis", "rmse", threads=t) for t in (None, 1)}
    for b in batch.values():
        b.values([space.base()] * 2)  # compile / load the cache before forking
    ev1.values(space.base())
    rows = {}
    loads = []
    probe = random_sets(BATCH_SIZE, seed=5)
    with tempfile.TemporaryDirectory() as tmp:
        for run in range(args.runs):
            for kind in kinds:
                for workers in worker_counts:
                    for runner in runners:
                        spec = str(Path(tmp) / (f"{runner}-{kind}-{workers}-{run}."
                                                + ("db" if kind == "sqlite" else "log")))
                        _fresh_study(spec, space)
                        loads.append(os.getloadavg()[0])
                        per_trial = _one_batch(batch[None if workers == 1 else 1], probe)
                        t0 = time.perf_counter()
                        if runner == "before":
                            timings = _run_forked(lambda i, tm, spec=spec: _before(
                                spec, space, ev1, args.seed + i, args.trials, tm), workers)
                        else:
                            ev = batch[None if workers == 1 else 1]
                            timings = _run_forked(lambda i, tm, spec=spec, ev=ev, w=workers: _after(
                                spec, space, ev, args.seed + i, args.trials, w, tm), workers)
                        wall = time.perf_counter() - t0
                        st = tuning.open_storage(spec)
                        n = len(optuna.load_study(study_name="bench", storage=st).get_trials(
                            states=(optuna.trial.TrialState.COMPLETE,)))
                        tuning.close_storage(st)
                        busiest = max(timings, key=lambda tm: tm["objective_s"] + tm["optuna_s"])
                        ideal = args.trials * per_trial / workers
                        rows.setdefault((runner, kind, workers), []).append(
                            (wall, busiest["objective_s"], busiest["optuna_s"], busiest.get("sample_s"),
                             busiest.get("write_s"), busiest.get("sync_s"), ideal, wall / ideal, n))
                        print(f"  run {run + 1}: {runner:6} {kind:7} {workers} worker(s): {wall:5.1f} s, "
                              f"{n} trials, load {loads[-1]:.1f}; ratio wall / objective {wall / ideal:.2f} "
                              f"(objective {ideal:.1f} s = {args.trials} × {1e3 * per_trial:.2f} ms ÷ {workers})",
                              flush=True)

    def fmt(xs):
        xs = [x for x in xs if x is not None]
        return f"{statistics.median(xs):5.1f} ({min(xs):.1f}…{max(xs):.1f})" if xs else "–"

    print(f"\n{args.trials} trials of the default suite, median (min…max) of {args.runs} runs, load average "
          f"{min(loads):.1f}…{max(loads):.1f} on {os.cpu_count()} cores; before = study.optimize (one trial per "
          "call), after = yawtune optimise's batched runner (K = 8):")
    print(f"{'runner':6} {'storage':7} {'workers':>7} {'wall [s]':>17} {'objective [s]':>17} {'optuna [s]':>17} "
          f"{'(sampler':>17} {'writes':>17} {'reads)':>17} {'ideal [s]':>17} {'wall/ideal':>17} {'trials':>6}")
    for (runner, kind, workers), rs in rows.items():
        cols = list(zip(*rs, strict=True))
        print(f"{runner:6} {kind:7} {workers:7d} " + " ".join(f"{fmt(c):>17}" for c in cols[:8])
              + f" {max(cols[8]):6d}")
    print("objective / optuna: of the busiest worker, the evaluator calls and the rest (of that: the TPE sampler, "
          "the storage writes and reads; after only); ideal: trials × one batched evaluation (K sets, per set, "
          "on the threads a worker gets) ÷ workers, measured before each run; wall/ideal: the ratio wall / objective")
    for (runner, kind, workers), rs in rows.items():
        print(f"ratio wall / objective, {runner} {kind} {workers} worker(s): "
              f"{statistics.median(r[7] for r in rs):.2f}")


def _one_batch(evaluator, sets, runs: int = 5) -> float:
    """Seconds per set of one batched evaluation of ``sets`` (K of them), median of ``runs``."""
    import statistics

    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        evaluator.values(sets)
        times.append((time.perf_counter() - t0) / len(sets))
    return statistics.median(times)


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
