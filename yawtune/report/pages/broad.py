"""The BROAD page: the real trials scored with the benchmark's own metric."""

from __future__ import annotations

import numpy as np

from .. import figures as F
from ..evaluation import OptimisedSet
from . import BROAD_TITLE

def broad_page(directory, opt: OptimisedSet, progress=None):
    """The BROAD trials scored with the benchmark's own metric (yawtune.benchmark): one
    row per filter, the thesis filter with tab4, tab6 and the report's optimised set,
    one column per trial and the group means; the best per column in bold."""
    from ...benchmark import benchmark_broad

    res = benchmark_broad(directory, params=opt.params, progress=progress)
    trials = list(dict.fromkeys(t.trial for t in res.trials))
    groups = res.group_names
    rows_names = list(dict.fromkeys(t.filter for t in res.trials))
    by = {(t.trial, t.filter): t for t in res.trials}
    gby = {(g.group, g.filter): g for g in res.groups}
    # a group's short name in the header ("undisturbed", "magnetic"); the caption names it in full
    header = ["filter"] + [tr.split("_", 1)[0] for tr in trials] + [f"mean\n{g.split()[0]}" for g in groups]
    rows = [[name] + [f"{by[tr, name].heading_rmse:.2f}" for tr in trials]
            + [f"{gby[g, name].heading_rmse:.2f}" for g in groups] for name in rows_names]
    bold = [set() for _ in rows]
    for c in range(1, len(header)):
        vals = [float(r[c]) if r[c] != "nan" else np.inf for r in rows]
        bold[int(np.argmin(vals))].add(c)
    legend = "; ".join(f"{tr.split('_', 1)[0]} = {tr} ({by[tr, rows_names[0]].group})" for tr in trials)
    cap = (f"Heading RMSE [deg] per trial of {directory} and per group (mean of its trials). Metric of the "
           "benchmark: q_err = q_est ⊗ q_true⁻¹ in the earth frame, heading error 2·atan(|z/w|), movement samples "
           "only, NaN rows left out, no heading offset removed. The yaw-only filters (gyro, thesis) run on the 6D "
           "path (VQF 6D tilt, SPEC §6.1) and start from the absolute magnetic heading; dcm and the peers are "
           "scored with their own full orientation. dcm (the Pololu sketch: 50 Hz loop, first-order DCM update, "
           "Kp_ROLLPITCH 0.02, no disturbance rejection) loses its tilt in BROAD's fast turns, and its compass "
           "heading is tilt-compensated with that tilt. thesis[optimised] is the "
           f"report's optimised set ({opt.source}), tuned on emulated logs, not on BROAD. Trials: {legend}.")
    return F.table_page(BROAD_TITLE, header, rows, bold, cap, fontsize=10)
