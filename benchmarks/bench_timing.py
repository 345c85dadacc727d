"""Rate-aware parameters on BROAD: the thesis presets per sample against
the same presets in seconds, and tuned thresholds in samples against tuned in seconds.

    python benchmarks/bench_timing.py [--broad DIR] [--trials 100] [--seed 0] [--no-tuned]

BROAD is sampled at 285.714 Hz: per sample, tab4's ``mean_size = 100`` is a 0.35 s window
and ``period = 10`` 35 ms; in seconds (``FilterParams.in_seconds``: th_gyro 5 deg/s,
mean_size 1 s, period 0.1 s, …) the set runs with period 29 and mean_size 286 samples.

1. Presets: ``benchmark_broad`` (the benchmark's own function and metric: heading RMSE
   per trial, group means undisturbed 02/07 and magnetic 30/32) with each preset in
   seconds as the extra row beside the per-sample presets.
2. Tuned: leave one trial out over the four trials (``tuning.variants.compare_broad``),
   tuned thresholds in samples (the default space) and in seconds (``timing=seconds``:
   the same ranges at 100 Hz converted), ``--trials`` TPE trials per fold; per-fold
   held-out RMSE and per-group mean ± sd.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from yawtune.benchmark import benchmark_broad, broad_trials  # noqa: E402
from yawtune.filters.params import PRESETS  # noqa: E402


def presets(directory: Path) -> None:
    per_trial: dict[str, dict[str, float]] = {}
    groups: dict[str, dict[str, float]] = {}
    for name in ("tab4", "tab6"):
        seconds = PRESETS[name].in_seconds().replace(name=f"{name}_s")
        res = benchmark_broad(directory, filters=["thesis"], params=seconds)
        for t in res.trials:
            per_trial.setdefault(t.trial, {})[t.filter] = t.heading_rmse
        for g in res.groups:
            groups.setdefault(g.group, {})[g.filter] = g.heading_rmse
    rows = ["thesis[tab4]", "thesis[tab4_s]", "thesis[tab6]", "thesis[tab6_s]"]
    print("BROAD heading RMSE deg (benchmark_broad), presets per sample vs in seconds")
    print(f"{'trial':<40s}" + "".join(f"{r:>16s}" for r in rows))
    for trial, vals in per_trial.items():
        print(f"{trial:<40s}" + "".join(f"{vals[r]:16.3f}" for r in rows))
    for g, vals in groups.items():
        print(f"{'mean ' + g:<40s}" + "".join(f"{vals[r]:16.3f}" for r in rows))
    print()


def tuned(directory: Path, n_trials: int, seed: int) -> None:
    from yawtune import tuning
    from yawtune.tuning.variants import Configuration, compare_broad, format_table

    paths = broad_trials(directory)
    trials = tuning.file_logs(paths, "train")
    s = ("timing=seconds",)
    configs = [Configuration("thesis tab4", "tab4"), Configuration("thesis tab4 (s)", "tab4", items=s),
               Configuration("thesis tab6", "tab6"), Configuration("thesis tab6 (s)", "tab6", items=s),
               Configuration("tuned thresholds"), Configuration("tuned thresholds (s)", items=s)]
    t0 = time.perf_counter()
    rows = compare_broad(trials, n_trials=n_trials, seed=seed, configs=configs,
                         progress=lambda s: print(f"  … {s} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr,
                                                  flush=True))
    print(format_table(rows, title=f"BROAD leave-one-trial-out, held-out heading RMSE deg, mean ± sd (n trials); "
                                   f"{n_trials} TPE trials per fold, seed {seed} "
                                   f"({time.perf_counter() - t0:.0f} s)"))
    print()
    print("per fold (left-out trial): held-out RMSE deg")
    labels = [Path(t.label).stem for t in trials]
    print(f"{'configuration':<24s}" + "".join(f"{lab[:14]:>16s}" for lab in labels))
    for r in rows:
        print(f"{r.config.label:<24s}" + "".join(f"{r.heldout[t.label]:16.3f}" for t in trials))
    print()
    for r in rows:
        if r.config.tuned:
            for t, p in zip(trials, r.params, strict=True):
                print(f"{r.config.label} fold {Path(t.label).stem[:2]}: th_gyro {p.th_gyro:.4g} "
                      f"th_norm {p.th_norm:.4g} th_diff {p.th_diff:.4g} mean_size {p.mean_size:.4g} ({p.timing})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--broad", type=Path, default=REPO.parent / "shared" / "data" / "broad")
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-tuned", action="store_true")
    args = ap.parse_args()
    presets(args.broad)
    if not args.no_tuned:
        tuned(args.broad, args.trials, args.seed)


if __name__ == "__main__":
    main()
