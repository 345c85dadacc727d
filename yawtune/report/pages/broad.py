"""The BROAD page: the real trials scored with the benchmark's own metric."""

from __future__ import annotations

import numpy as np

from .. import figures as F
from ..evaluation import OptimisedSet
from . import BROAD_TITLE

#: the report's row of the time-constant blend on BROAD: tuned leave one trial out
BLEND_ROW = "blend, held out"


def _cell(value: float) -> str:
    """A table cell: a trial or mean without a scored sample shows '–', not 'nan'."""
    return f"{value:.2f}" if np.isfinite(value) else "–"


def broad_page(directory, opt: OptimisedSet, progress=None, *, trials_per_fold: int = 60, seed: int = 0,
               prepared: dict | None = None, warnings: list[str] | None = None):
    """The BROAD trials scored with the benchmark's own metric (yawtune.benchmark): one
    row per filter, the thesis filter with tab4, tab6 and the report's optimised set,
    one column per trial and the group means; the best per column in bold. With two
    trials or more, a row of the field-gated time-constant blend tuned leave one trial out
    (``trials_per_fold`` TPE trials on the other trials; each trial's number held out),
    scored by the same canonical function as the benchmark's rows. ``prepared``: {trial path:
    PreparedLog} of the trials as the report loaded them (each loaded once for every row and
    the blend), else each is loaded here. ``warnings``: the benchmark's warnings (a trial
    without movement samples, a row mostly not ready) are added to it for the user."""
    from ...benchmark import benchmark_broad, broad_trials, prepare_trials

    paths = broad_trials(directory)
    if prepared is None:
        prepared = prepare_trials(paths)
    res = benchmark_broad(directory, params=opt.params, progress=progress, prepared=prepared)
    trials = list(dict.fromkeys(t.trial for t in res.trials))
    groups = res.group_names
    rows_names = list(dict.fromkeys(t.filter for t in res.trials))
    by = {(t.trial, t.filter): t for t in res.trials}
    gby = {(g.group, g.filter): g for g in res.groups}
    # a group's short name in the header ("undisturbed", "magnetic"); the caption names it in full
    header = ["filter"] + [tr.split("_", 1)[0] for tr in trials] + [f"mean\n{g.split()[0]}" for g in groups]
    if warnings is not None:
        warnings.extend(res.warnings)
    rows = [[name] + [_cell(by[tr, name].heading_rmse) for tr in trials]
            + [_cell(gby[g, name].heading_rmse) for g in groups] for name in rows_names]
    unscored = [tr for tr in trials if not np.isfinite(by[tr, rows_names[0]].heading_rmse)]
    blend_note = ""
    if len(paths) >= 2:
        held = _blend_held_out(paths, prepared, trials_per_fold, seed)
        group_of = {tr: by[tr, rows_names[0]].group for tr in trials}
        means = [_mean_finite([held[tr] for tr in trials if group_of[tr] == g]) for g in groups]
        rows.append([BLEND_ROW] + [_cell(held[tr]) for tr in trials] + [_cell(m) for m in means])
        blend_note = (f" {BLEND_ROW}: blend = time_constant gated by the field alone (the reference criterion on "
                      f"|B| and dip; the thesis criteria off), τ_mag and mean_size tuned on the other trials "
                      f"(leave one trial out, {trials_per_fold} TPE trials per fold, seed {seed}, objective "
                      "rmse_abs), so each trial's number is one the tuning never saw.")
    bold = [set() for _ in rows]
    for c in range(1, len(header)):
        vals = [float(r[c]) if r[c] != "–" else np.inf for r in rows]
        bold[int(np.argmin(vals))].add(c)
    # only the report's own study is known to have seen no BROAD trial; a study or a file
    # given to it may have been tuned on these very trials
    tuned_on = ", tuned on emulated logs, not on BROAD" if opt.train_seeds else ""
    legend = "; ".join(f"{tr.split('_', 1)[0]} = {tr} ({by[tr, rows_names[0]].group})" for tr in trials)
    cap = (f"Heading RMSE [deg] per trial of {directory} and per group (mean of its trials). Metric of the "
           "benchmark: q_err = q_est ⊗ q_true⁻¹ in the earth frame, heading error 2·atan(|z/w|), movement samples "
           "only, NaN rows left out, no heading offset removed. The yaw-only filters (gyro, thesis) run on the 6D "
           "path (VQF 6D tilt, design §6.1) and start from the absolute magnetic heading; dcm and the peers are "
           "scored with their own full orientation. dcm (the Pololu sketch: 50 Hz loop, first-order DCM update, "
           "Kp_ROLLPITCH 0.02, no disturbance rejection) loses its tilt in BROAD's fast turns, and its compass "
           "heading is tilt-compensated with that tilt. thesis[optimised] is the "
           f"report's optimised set ({opt.source}){tuned_on}.{blend_note} "
           f"Trials: {legend}."
           + (f" Not scored (– in the table, left out of the means): {', '.join(unscored)}, no movement samples "
              "with optical truth." if unscored else ""))
    return F.table_page(BROAD_TITLE, header, rows, bold, cap, fontsize=10)


def _mean_finite(values) -> float:
    finite = [v for v in values if np.isfinite(v)]
    return float(np.mean(finite)) if finite else float("nan")


def _blend_held_out(paths, prepared: dict, trials_per_fold: int, seed: int) -> dict[str, float]:
    """{trial stem: held-out heading RMSE} of the field-gated blend, leave one trial out."""
    from ...tuning import tuning_log
    from ...tuning.variants import TIME_CONSTANT_FIELD, compare_broad

    logs = [tuning_log(prepared[p], str(p), "train") for p in paths]
    (row,) = compare_broad(logs, n_trials=trials_per_fold, seed=seed, configs=[TIME_CONSTANT_FIELD])
    return {p.stem: row.heldout[t.label] for p, t in zip(paths, logs, strict=True)}
