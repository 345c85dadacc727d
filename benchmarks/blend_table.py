"""The time-constant blend measured: the tables of docs/variants.md,
section "Time-constant blend".

    python benchmarks/blend_table.py [--broad DIR] [--seeds 1,2,3,4,5] [--skip-broad] [--skip-emulated]
                                     [--loto TRIALS] [--emulated-heldout TRIALS]

1. **BROAD** (the four shared trials, default ``../shared/data/broad``): heading RMSE deg
   with the benchmark's own metric (``rmse_abs`` of :func:`yawtune.scoring.score_run_heading`
   against the north-aligned optical truth, the number ``yawtune benchmark broad`` shows;
   every thesis row with ``heading=absolute`` as the benchmark runs it), group means
   (undisturbed = trials 02, 07; magnetic disturbance = 30, 32) and per trial, for
   ``blend=time_constant`` with τ = 2 … 80 s, open and gated (the gate's plausibility
   test with tab4's thresholds), the presets tab4/tab6 and VQF in the same run.
2. **Emulated** long logs with gyro drift and magnets (several seeds): per-log heading
   RMSE (design §7, the number ``replay`` shows), mean ± sd over the logs (n), per scenario.
3. With ``--loto TRIALS``: BROAD leave one trial out (:func:`yawtune.tuning.variants.compare_broad`,
   the one tuning loop, TRIALS TPE trials per fold, optimiser seeds ``--loto-seeds``) for the
   open blend (τ its one parameter) and the gated one (τ, thresholds and mean_size).

Nothing here is a second filter or a second score: every row runs the one kernel
(:func:`yawtune.filters.run_filter`) and the one scoring function.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from yawtune.benchmark import broad_trials, load_trial, run_row, trial_group  # noqa: E402
from yawtune.filters import run_filter  # noqa: E402
from yawtune.filters.params import FilterParams  # noqa: E402
from yawtune.replay import PreparedLog  # noqa: E402
from yawtune.scoring import score_run_heading  # noqa: E402

TAUS = (2.0, 5.0, 10.0, 20.0, 40.0, 80.0)
TAB4 = FilterParams.preset("tab4")
TAB6 = FilterParams.preset("tab6")
#: long emulated logs with gyro drift (drift boards, the flights) and with magnets
EMULATED = ("gyro_drift", "static_strong_drift", "static_magnet", "dcm_magnet", "rotations_magnet",
            "quad_static", "quad_unfiltered_control", "flight_static", "flight")


def blend(tau: float, gate: bool = False, thresholds: FilterParams = TAB4) -> FilterParams:
    return thresholds.replace(blend="time_constant", tau_mag=tau, gate=gate,
                              name=f"tc{tau:g}{'+gate' if gate else ''}")


def field_gated(tau: float, thresholds: FilterParams = TAB4) -> FilterParams:
    """The blend gated by the field alone: the reference criterion on, the thesis criteria off
    (``tuning.variants.TIME_CONSTANT_FIELD`` with τ fixed)."""
    return thresholds.replace(blend="time_constant", tau_mag=tau, gate=True, ref_criterion=True, th_gyro=1e9,
                              th_norm=1e9, th_diff=1e9, name=f"tc{tau:g}+field")


def broad_rows() -> list[tuple[str, FilterParams | str]]:
    rows: list[tuple[str, FilterParams | str]] = [("thesis tab4", TAB4), ("thesis tab6", TAB6)]
    rows += [(f"open τ={tau:g} s", blend(tau)) for tau in TAUS]
    rows += [(f"gated (tab4) τ={tau:g} s", blend(tau, True)) for tau in TAUS]
    rows += [(f"field-gated τ={tau:g} s", field_gated(tau)) for tau in TAUS]
    rows += [("open τ=20 s + bias_est.", blend(20.0).replace(bias_estimation=True)),
             ("gated τ=20 s + bias_est.", blend(20.0, True).replace(bias_estimation=True))]
    rows += [("gyro", "gyro"), ("VQF", "vqf")]
    return rows


def broad_table(directory: Path) -> str:
    """The τ table on the BROAD trials of ``directory`` (see the module doc)."""
    trials = broad_trials(directory)
    rows = broad_rows()
    scores: dict[str, dict[str, float]] = {label: {} for label, _ in rows}
    groups: dict[str, str] = {}
    for path in trials:
        log = load_trial(path)
        prepared = PreparedLog(log)
        reference = prepared.reference("truth")
        groups[path.stem] = trial_group(path.stem, log.meta.get("info", ""))
        for label, row in rows:
            if isinstance(row, str):
                out = run_row(row, prepared)
            else:
                out = run_filter("thesis", prepared, row.replace(heading="absolute"))
            v = score_run_heading(prepared.t, out, reference)["rmse_abs"]
            scores[label][path.stem] = math.nan if v is None else float(v)
    names = [p.stem for p in trials]
    group_names = list(dict.fromkeys(groups[n] for n in names))
    head = f"{'row':<26s}" + "".join(f"{g[:22]:>24s}" for g in group_names) + "   per trial " + " / ".join(
        n[:2] for n in names)
    lines = ["BROAD: heading RMSE deg (benchmark metric, rmse_abs vs the north-aligned truth); "
             "group mean ± sd over its trials (n)", head]
    for label, _ in rows:
        cells = ""
        for g in group_names:
            v = np.array([scores[label][n] for n in names if groups[n] == g])
            sd = float(v.std(ddof=1)) if v.size > 1 else 0.0
            cells += f"{f'{v.mean():.2f} ± {sd:.2f} (n={v.size})':>24s}"
        per = " / ".join(f"{scores[label][n]:.2f}" for n in names)
        lines.append(f"{label:<26s}{cells}   {per}")
    return "\n".join(lines)


def emulated_rows() -> list[tuple[str, FilterParams | str]]:
    rows: list[tuple[str, FilterParams | str]] = [("gyro", "gyro"), ("thesis tab4", TAB4), ("thesis tab6", TAB6)]
    for tau in (5.0, 20.0, 80.0):
        rows.append((f"open τ={tau:g} s", blend(tau)))
        rows.append((f"gated tab4 τ={tau:g} s", blend(tau, True)))
        rows.append((f"gated tab6 τ={tau:g} s", blend(tau, True, TAB6)))
        rows.append((f"field-gated τ={tau:g} s", field_gated(tau)))
    rows.append(("open τ=20 s + bias_est.", blend(20.0).replace(bias_estimation=True)))
    rows.append(("gated tab6 τ=20 + bias_est.", blend(20.0, True, TAB6).replace(bias_estimation=True)))
    return rows


def emulated_table(seeds: list[int]) -> str:
    """Per-log heading RMSE over the emulated scenarios × ``seeds`` (see the module doc)."""
    from yawtune.emulator import emulate

    rows = emulated_rows()
    per: dict[str, dict[tuple[str, int], float]] = {label: {} for label, _ in rows}
    for scenario in EMULATED:
        for seed in seeds:
            prepared = PreparedLog(emulate(scenario, seed=seed))
            reference = prepared.reference()
            for label, row in rows:
                out = run_filter("gyro", prepared, TAB4) if row == "gyro" else run_filter("thesis", prepared, row)
                v = score_run_heading(prepared.t, out, reference)["rmse"]
                per[label][scenario, seed] = math.nan if v is None else float(v)
    lines = [f"Emulated: per-log heading RMSE deg (design §7), seeds {','.join(map(str, seeds))}; "
             "all: mean ± sd over the logs (n); per scenario: mean over its seeds",
             f"{'row':<28s}{'all':>22s}  " + " ".join(f"{s[:9]:>9s}" for s in EMULATED)]
    for label, _ in rows:
        v = np.array(list(per[label].values()))
        v = v[np.isfinite(v)]
        cells = " ".join(f"{np.nanmean([per[label][s, k] for k in seeds]):9.2f}" for s in EMULATED)
        lines.append(f"{label:<28s}{f'{v.mean():.2f} ± {v.std(ddof=1):.2f} (n={v.size})':>22s}  {cells}")
    return "\n".join(lines)


def loto_table(directory: Path, n_trials: int, seeds: list[int]) -> str:
    """BROAD leave one trial out: tab4, tab6, the tuned open and gated blends (see the module doc)."""
    from yawtune.tuning import file_logs
    from yawtune.tuning.variants import (TIME_CONSTANT, TIME_CONSTANT_FIELD, TIME_CONSTANT_GATED, Configuration,
                                         compare_broad, heldout_scores)

    trials = file_logs([str(p) for p in broad_trials(directory)], "train")
    configs = [Configuration("thesis tab4", "tab4"), Configuration("thesis tab6", "tab6"), TIME_CONSTANT,
               TIME_CONSTANT_GATED, TIME_CONSTANT_FIELD]
    lines = [f"BROAD leave one trial out ({n_trials} TPE trials per fold): held-out heading RMSE deg, group mean ± sd "
             "(n trials); per fold the tuned τ s"]
    for seed in seeds:
        rows = compare_broad(trials, n_trials=n_trials, seed=seed, configs=configs)
        lines.append(f"optimiser seed {seed}")
        for r in rows:
            cells = "  ".join(f"{g}: {r.scores[g]}" for g in r.scores if g != "all")
            taus = "/".join(f"{p.tau_mag:.1f}" for p in r.params) if r.config.tuned else "–"
            # per held-out trial, the same canonical score compare_broad took
            per = "/".join(f"{heldout_scores(p, [t], 'rmse_abs')[0]:.2f}"
                           for p, t in zip(r.params, trials, strict=True))
            lines.append(f"  {r.config.label:<28s} {cells}  per trial {per}  τ {taus}")
    return "\n".join(lines)


def emulated_heldout_table(n_trials: int, seeds: list[int]) -> str:
    """Tuned on the emulated suite's training split (seeds 1–3, flight and quad_tools held out),
    scored on the held-out seeds and scenarios: the presets, the tuned thresholds and the tuned
    field-gated blend (:func:`yawtune.tuning.variants.compare_emulated`, the one tuning loop)."""
    from yawtune import tuning
    from yawtune.tuning.variants import TIME_CONSTANT_FIELD, Configuration, compare_emulated

    suite = tuning.THESIS_SUITE.with_changes(train_seeds=(1, 2, 3), heldout_seeds=(101, 102),
                                             holdout=["flight", "quad_tools"])
    train, held = tuning.suite_logs(suite)
    configs = [Configuration("thesis tab5", "tab5"), Configuration("thesis tab6", "tab6"),
               Configuration("tuned thresholds"), TIME_CONSTANT_FIELD]
    lines = [f"Emulated, tuned on {len(train)} training logs ({n_trials} TPE trials), scored held out: "
             "per-log heading RMSE deg, mean ± sd (n)"]
    for seed in seeds:
        lines.append(f"optimiser seed {seed}")
        for r in compare_emulated(train, held, trials=n_trials, seed=seed, configs=configs):
            lines.append(f"  {r.config.label:<34s}" + "  ".join(f"{k}: {v}" for k, v in r.scores.items()))
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--broad", type=Path, default=REPO.parent / "shared" / "data" / "broad")
    ap.add_argument("--seeds", default="1,2,3,4,5")
    ap.add_argument("--skip-broad", action="store_true")
    ap.add_argument("--skip-emulated", action="store_true")
    ap.add_argument("--loto", type=int, default=0, metavar="TRIALS")
    ap.add_argument("--loto-seeds", default="0,1,2")
    ap.add_argument("--emulated-heldout", type=int, default=0, metavar="TRIALS",
                    help="also tune on the emulated suite and score held-out seeds and scenarios")
    a = ap.parse_args()
    t0 = time.perf_counter()
    if not a.skip_broad:
        if not a.broad.is_dir():
            print(f"no BROAD trials at {a.broad} (give --broad DIR); BROAD table skipped")
        else:
            print(broad_table(a.broad), flush=True)
            print()
    if not a.skip_emulated:
        print(emulated_table([int(s) for s in a.seeds.split(",") if s.strip()]), flush=True)
    if a.loto and a.broad.is_dir():
        print()
        print(loto_table(a.broad, a.loto, [int(s) for s in a.loto_seeds.split(",") if s.strip()]))
    if a.emulated_heldout:
        print()
        print(emulated_heldout_table(a.emulated_heldout, [int(s) for s in a.loto_seeds.split(",") if s.strip()]))
    print(f"\n({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
