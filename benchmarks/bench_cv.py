"""What generalises: the aggregate over logs and the number of trials, measured on logs the
tuning never saw.

    python benchmarks/bench_cv.py [--aggregates mean,max,cvar] [--trials 50,150,300]
        [--seeds 0,1,2] [--broad-seeds 0] [--no-emulated] [--no-broad] [--out results.jsonl]
    python benchmarks/bench_cv.py --configurations --trials 50 --broad-seeds 0 [--aggregates max]

* Emulated: the thesis suite with the scenarios ``--holdout`` (default flight, quad_tools)
  held out entirely; for each aggregate, trial count and sampler seed one in-memory study
  (:func:`yawtune.tuning.variants.tune`, the trial loop of ``optimise``) on the training
  split (heading RMSE, design §7), scored on the held-out seeds and the held-out scenarios
  with the canonical scoring. Per row: the mean over the held-out logs of a split, then
  mean ± sd of that over the sampler seeds (n seeds).
* BROAD (``../shared/data/broad``, the four shared trials): leave one trial out
  (:func:`yawtune.tuning.cv.cross_validate`, folds = 4) with the benchmark's metric
  (objective auto → rmse_abs, ``heading = absolute``): per row the mean ± sd over the four
  left-out trials (n = 4) and the group means, per sampler seed.

One line of JSON per measured row goes to ``--out`` as it is measured, so a long run can
be read while it goes on; ``--table A.jsonl B.jsonl`` prints the tables of docs/optimise.md
from such files (several runs, e.g. with other trial counts, together).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from yawtune import tuning  # noqa: E402


def _ints(text: str) -> list[int]:
    return [int(x) for x in text.split(",") if x]


def _spread(values) -> tuple[float, float, int]:
    import numpy as np

    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    return (float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0, int(v.size))


def emulated(args, emit) -> None:
    from yawtune.filters.batch import BatchEvaluator
    from yawtune.tuning.objective import score_sets
    from yawtune.tuning.results import preset_sets
    from yawtune.tuning.suite import SPLIT_HELDOUT_SCENARIOS, SPLIT_HELDOUT_SEEDS
    from yawtune.tuning.variants import tune

    suite = tuning.get_suite("thesis").with_changes(holdout=args.holdout)
    train, held = tuning.suite_logs(suite)
    space = tuning.parse_space()
    splits = {s: [tl for tl in held if tl.split == s] for s in (SPLIT_HELDOUT_SEEDS, SPLIT_HELDOUT_SCENARIOS)}

    def split_means(p):
        out = {}
        for s, logs in splits.items():
            (e,) = score_sets([p], logs, "thesis", "rmse")
            out[s] = float(sum(r["rmse"] for r in e["per_log"]) / len(logs))
        return out

    for p in preset_sets(space):
        emit({"data": "emulated", "set": p.name, **split_means(p), "train_logs": len(train),
              "heldout_logs": {s: len(v) for s, v in splits.items()}})
    for aggregate in args.aggregates:
        ev = BatchEvaluator.from_logs(train, "thesis", "rmse", aggregate=aggregate)
        for trials in args.trials:
            for seed in args.seeds:
                t0 = time.perf_counter()
                p = tune(ev, space, trials, seed)
                emit({"data": "emulated", "aggregate": aggregate, "trials": trials, "seed": seed,
                      **split_means(p), "seconds": round(time.perf_counter() - t0, 1)})


def broad(args, emit) -> None:
    from yawtune.tuning.cv import cross_validate
    from yawtune.tuning.variants import broad_group

    paths = sorted(args.broad.glob("*.hdf5"))
    logs = tuning.file_logs(paths, "train")
    groups = [broad_group(tl) for tl in logs]
    for aggregate in args.aggregates:
        for trials in args.trials:
            for seed in args.broad_seeds:
                t0 = time.perf_counter()
                cv = cross_validate(logs, len(logs), trials=trials, seed=seed, aggregate=aggregate)
                c = cv.chosen_configuration
                row = {"data": "broad", "aggregate": aggregate, "trials": trials, "seed": seed,
                       "per_log": dict(zip(cv.logs, c.per_log, strict=True)),
                       "by_group": {g: _spread([v for v, h in zip(c.per_log, groups, strict=True) if h == g])
                                    for g in dict.fromkeys(groups)},
                       "all": _spread(c.per_log), "seconds": round(time.perf_counter() - t0, 1)}
                if aggregate == args.aggregates[0] and trials == args.trials[0] and seed == args.broad_seeds[0]:
                    for p in cv.presets:
                        emit({"data": "broad", "set": p.name, "per_log": dict(zip(cv.logs, p.per_log, strict=True)),
                              "by_group": {g: _spread([v for v, h in zip(p.per_log, groups, strict=True) if h == g])
                                           for g in dict.fromkeys(groups)}, "all": _spread(p.per_log)})
                emit(row)


def configurations(args, emit) -> None:
    """BROAD leave one trial out for each configuration of :func:`yawtune.tuning.variants.configurations`
    (thresholds alone, + each variant alone, + all): what ``optimise --cv 4 --param variants=…``
    chooses between."""
    from yawtune.tuning.cv import cross_validate
    from yawtune.tuning.variants import broad_group
    from yawtune.tuning.variants import configurations as rows

    logs = tuning.file_logs(sorted(args.broad.glob("*.hdf5")), "train")
    groups = [broad_group(tl) for tl in logs]
    for seed in args.broad_seeds:
        for trials in args.trials:
            t0 = time.perf_counter()
            cv = cross_validate(logs, len(logs), rows(), trials=trials, seed=seed, aggregate=args.aggregates[0])
            for c in cv.configurations:
                emit({"data": "configurations", "label": c.label, "trials": trials, "seed": seed,
                      "aggregate": cv.aggregate, "chosen": c.label == cv.chosen,
                      "by_group": {g: _spread([v for v, h in zip(c.per_log, groups, strict=True) if h == g])
                                   for g in dict.fromkeys(groups)}, "all": _spread(c.per_log),
                      "seconds": round(time.perf_counter() - t0, 1)})


def table(*paths: Path) -> None:
    """The markdown tables of docs/optimise.md from the JSON lines at ``paths``: per aggregate
    and trial count, each split's (group's) mean over its held-out logs, then mean ± sd of
    that over the sampler seeds (n seeds)."""
    rows = [json.loads(line) for path in paths for line in path.read_text().splitlines() if line.strip()]

    def over_seeds(sel, get) -> str:
        m, sd, n = _spread([get(r) for r in sel])
        return f"{m:.2f} ± {sd:.2f}" if n > 1 else f"{m:.2f}"

    emu = [r for r in rows if r["data"] == "emulated" and "aggregate" in r]
    if emu:
        print("| set / aggregate | trials | held-out seeds | held-out scenarios | n seeds |")
        print("|---|---|---|---|---|")
        for r in {r["set"]: r for r in rows if r["data"] == "emulated" and "set" in r}.values():
            print(f"| {r['set']} | – | {r['held-out seeds']:.2f} | {r['held-out scenarios']:.2f} | – |")
        for a, t in sorted({(r["aggregate"], r["trials"]) for r in emu}, key=lambda k: (k[1], k[0])):
            sel = [r for r in emu if (r["aggregate"], r["trials"]) == (a, t)]
            print(f"| {a} | {t} | {over_seeds(sel, lambda r: r['held-out seeds'])} | "
                  f"{over_seeds(sel, lambda r: r['held-out scenarios'])} | {len(sel)} |")
        print()
    conf = [r for r in rows if r["data"] == "configurations"]
    if conf:
        groups = list(conf[0]["by_group"])
        print("| configuration | trials | seed | " + " | ".join(groups) + " | all 4 trials |")
        print("|---|---|---|" + "---|" * (len(groups) + 1))
        for r in conf:
            cells = " | ".join(f"{r['by_group'][g][0]:.2f}" for g in groups)
            star = " (chosen)" if r["chosen"] else ""
            print(f"| {r['label']}{star} | {r['trials']} | {r['seed']} | {cells} | {r['all'][0]:.2f} |")
        print()
    br = [r for r in rows if r["data"] == "broad"]
    if br:
        groups = list(br[0]["by_group"])
        print("| set / aggregate | trials | " + " | ".join(groups) + " | all 4 trials | n seeds |")
        print("|---|---|" + "---|" * (len(groups) + 2))
        for r in {r["set"]: r for r in br if "set" in r}.values():
            cells = " | ".join(f"{r['by_group'][g][0]:.2f}" for g in groups)
            print(f"| {r['set']} | – | {cells} | {r['all'][0]:.2f} | – |")
        tuned = [r for r in br if "aggregate" in r]
        for a, t in sorted({(r["aggregate"], r["trials"]) for r in tuned}, key=lambda k: (k[1], k[0])):
            sel = [r for r in tuned if (r["aggregate"], r["trials"]) == (a, t)]
            cells = " | ".join(over_seeds(sel, lambda r, g=g: r["by_group"][g][0]) for g in groups)
            print(f"| {a} | {t} | {cells} | {over_seeds(sel, lambda r: r['all'][0])} | {len(sel)} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--aggregates", default="mean,max,cvar")
    ap.add_argument("--trials", default="50,150,300")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--broad-seeds", default="0")
    ap.add_argument("--holdout", action="append", default=None)
    ap.add_argument("--no-emulated", action="store_true")
    ap.add_argument("--no-broad", action="store_true")
    ap.add_argument("--configurations", action="store_true",
                    help="BROAD only: cross-validate every variant configuration (the first aggregate)")
    ap.add_argument("--broad", type=Path, default=REPO.parent / "shared" / "data" / "broad")
    ap.add_argument("--out", type=Path, default=Path("bench_cv.jsonl"))
    ap.add_argument("--table", type=Path, nargs="*", default=None, metavar="JSONL",
                    help="print the tables of these JSON-lines files (default --out) and stop")
    args = ap.parse_args()
    if args.table is not None:
        table(*(args.table or [args.out]))
        return
    args.aggregates = args.aggregates.split(",")
    args.trials, args.seeds, args.broad_seeds = _ints(args.trials), _ints(args.seeds), _ints(args.broad_seeds)
    args.holdout = args.holdout or ["flight", "quad_tools"]
    t0 = time.perf_counter()

    def emit(row: dict) -> None:
        row["elapsed_s"] = round(time.perf_counter() - t0, 1)
        row["load"] = round(os.getloadavg()[0], 2)
        with args.out.open("a") as f:
            f.write(json.dumps(row) + "\n")
        print(json.dumps(row), flush=True)

    if args.configurations:
        configurations(args, emit)
        return
    if not args.no_broad:
        if not args.broad.is_dir():
            sys.exit(f"no BROAD data at {args.broad}; give --broad DIR or --no-broad")
        broad(args, emit)
    if not args.no_emulated:
        emulated(args, emit)
    print(f"total {time.perf_counter() - t0:.0f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
