"""The variants beyond the thesis (design §10) against the thesis presets, measured.

    python benchmarks/bench_variants.py [--trials 200] [--broad-trials 150] [--seed 0]
        [--holdout flight --holdout quad_tools] [--no-broad] [--broad DIR]

Rows (see yawtune.tuning.variants): thesis tab4 and tab6; tuned thresholds only; tuned
thresholds + each variant alone; all variants together. Each tuned row is a TPE study of
``--trials`` trials (thesis presets enqueued first).

* Emulated: the thesis suite (15 scenarios, training seeds 1,2,3, held-out seeds 101,102),
  with the ``--holdout`` scenarios held out entirely; tuned on the training split; the
  heading RMSE (design §7) per held-out log, mean ± std (n logs).
* BROAD (``../shared/data/broad``): leave one trial out — tuned on the other three trials
  with the benchmark's heading metric, scored on the left-out one; per group mean ± std
  (n trials), VQF's row from ``yawtune benchmark broad`` for comparison. With
  ``--ellipsoid`` every trial also gets an ellipsoid calibration fitted on trial 07
  (undisturbed fast rotations) — the last table.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from yawtune import tuning  # noqa: E402
from yawtune.tuning.suite import SPLIT_HELDOUT_SCENARIOS, SPLIT_HELDOUT_SEEDS  # noqa: E402
from yawtune.tuning.variants import (broad_group, compare_broad, compare_emulated, format_table,  # noqa: E402
                                     heldout_scores)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=200)
    ap.add_argument("--broad-trials", type=int, default=150)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--holdout", action="append", default=None)
    ap.add_argument("--no-emulated", action="store_true")
    ap.add_argument("--no-broad", action="store_true")
    ap.add_argument("--ellipsoid", action="store_true")
    ap.add_argument("--broad", type=Path, default=REPO.parent / "shared" / "data" / "broad")
    args = ap.parse_args()
    holdout = args.holdout or ["flight", "quad_tools"]

    def say(label: str) -> None:
        print(f"  … {label} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)

    if not args.no_emulated:
        t0 = time.perf_counter()
        suite = tuning.get_suite("thesis").with_changes(holdout=holdout)
        train, held = tuning.suite_logs(suite)
        rows = compare_emulated(train, held, trials=args.trials, seed=args.seed, progress=say)
        print(format_table(rows, ["train", SPLIT_HELDOUT_SEEDS, SPLIT_HELDOUT_SCENARIOS],
                           f"Emulated suite, heading RMSE deg, mean ± std over logs (n); {args.trials} trials per "
                           f"tuned row, held-out scenarios {', '.join(holdout)} ({time.perf_counter() - t0:.0f} s)"))
        print()
        for r in rows:
            if r.config.tuned:
                on = r.params[0].variants_on
                print(f"  {r.config.label}: {r.params[0].th_gyro:.3g}/{r.params[0].th_norm:.3g}/"
                      f"{r.params[0].th_diff:.3g} N={r.params[0].mean_size}, on: {', '.join(on) or '–'}")
        print()
    if not args.no_broad:
        paths = sorted(args.broad.glob("*.hdf5"))
        if not paths:
            print(f"BROAD trials not found: {args.broad}", file=sys.stderr)
            return
        from yawtune.io import load_log

        cals = [("", None)]
        if args.ellipsoid:
            from yawtune.calibration import Calibration, fit_ellipsoid

            ref = load_log(next(p for p in paths if p.stem.startswith("07")))
            hard, soft, _ = fit_ellipsoid(ref.vector(("mag_x", "mag_y", "mag_z")))
            cals.append((" with the ellipsoid of trial 07", Calibration(hard_iron=hard, soft_iron=soft)))
        for what, cal in cals:
            t0 = time.perf_counter()
            trials = [tuning.tuning_log(load_log(p), str(p), tuning.SPLIT_TRAIN, calibration=cal) for p in paths]
            rows = compare_broad(trials, n_trials=args.broad_trials, seed=args.seed, progress=say)
            groups = list(dict.fromkeys(broad_group(t) for t in trials)) + ["all"]
            print(format_table(rows, groups, f"BROAD{what}, heading RMSE deg (benchmark metric), leave one trial "
                                             f"out, {args.broad_trials} trials per tuned fold "
                                             f"({time.perf_counter() - t0:.0f} s)"))
            print("  per trial (held out):")
            for r in rows:
                per = "  ".join(f"{Path(t.label).name[:2]} {heldout_scores(p, [t], 'rmse_abs')[0]:5.2f}"
                                for t, p in zip(trials, r.params, strict=True))
                print(f"    {r.config.label:<28s}{per}")
            print()


if __name__ == "__main__":
    main()
