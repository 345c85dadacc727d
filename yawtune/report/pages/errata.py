"""The errata page: Glg. 14 and Glg. 16/17 measured, corrected against printed."""

from __future__ import annotations

import numpy as np

from .. import figures as F
from ..evaluation import Evaluation
from . import ERRATA_TITLE

def errata_page(ev: Evaluation, seed: int):
    """The two errata, measured: rmse against truth of the magnetic heading Ψ_mag (100-sample
    mean) and of the thesis filter, with the corrected and the printed formula."""
    from ...calibration import Calibration, half_range_minmax, hard_iron_minmax
    from ...filters import run_filter
    from ...replay import PreparedLog
    from ...scoring import moving_mean, score_heading

    def scores(pr, params, scen, s):
        ref = pr.reference("truth")
        mag = moving_mean(np.unwrap(pr.steps(params.tilt).mag_heading, period=360.0), 100)
        # the scenario's own log with its preset is the summary table's run: taken from the cache
        cached = pr is ev.prepared(scen, s) and params == ev.params(scen, None)
        o = ev.run(scen, s, "thesis").outputs if cached else run_filter("thesis", pr, params)
        return (score_heading(pr.t, mag, None, ref)["rmse"], score_heading(pr.t, o["yaw"], o["ready"], ref)["rmse"])

    groups = {}
    cases = [("Glg. 14", scen) for scen in ("rotations", "quad_calibration")]
    cases += [("Glg. 16/17", scen) for scen in ("quad_external_turns", "flight")]
    for eq, scen in cases:
        vals = {"corrected": [], "as printed": []}
        for s in ev.seeds:
            pr = ev.prepared(scen, s)
            p = ev.params(scen, None)
            if eq == "Glg. 14":
                # the hard-iron offset from the log's own turns: (max+min)/2 against the printed (max−min)/2
                for lab, h in (("corrected", hard_iron_minmax(pr.mag)), ("as printed", half_range_minmax(pr.mag))):
                    vals[lab].append(scores(PreparedLog(pr.log, Calibration(gyro_bias=pr.bias, hard_iron=h)), p,
                                            scen, s))
            else:
                for lab, tilt in (("corrected", "corrected"), ("as printed", "thesis")):
                    vals[lab].append(scores(pr, p.replace(tilt=tilt), scen, s))
        for j, what in enumerate(("Ψ_mag", "filter")):
            groups[f"{eq}\n{scen}\n{what}"] = {k: float(np.mean([v[j] for v in vs])) for k, vs in vals.items()}
    return F.bar_figure(ERRATA_TITLE, groups, "rmse vs truth [deg]", (
        f"Mean over n = {len(ev.seeds)} seeds; per case the magnetic heading Ψ_mag (100-sample mean) and the thesis "
        f"filter (scenario preset). Glg. 14 prints the hard-iron bias as (Max−Min)/2 (the half-range); the offset is "
        f"(Max+Min)/2 — both from each log's own min/max. Glg. 16/17 print the tilt compensation with roll and "
        f"pitch exchanged; the corrected formula is design §6. Turned by hand (rotations, quad_calibration) for "
        f"Glg. 14; tilted on the ball joint (quad_external_turns) and free flight for Glg. 16/17. yawtune uses the "
        f"corrected forms by default (--tilt thesis selects the printed one)."))
