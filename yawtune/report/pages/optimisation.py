"""The optimisation page: history, importances (Pareto front) over the train / held-out table."""

from __future__ import annotations

import numpy as np

from .. import figures as F
from ..evaluation import THESIS_TUNED, Evaluation, OptimisedSet
from . import OPT_TITLE
from .cells import parameter_cell

#: what each objective is, as an axis says it (the scores: yawtune.scoring)
OBJECTIVE_TEXT = {
    "rmse": "rmse vs truth (relative to its start)",
    "rmse_abs": "rmse_abs vs truth (absolute)",
    "drift": "|drift| (error at the end − at the start)",
    "max_abs": "max |error| vs truth",
    "not_ready": "not ready (share of the samples)",
    "lag": "lag behind the truth",
}


def objective_axis(objective: str | None) -> str:
    """An objective as an axis label: what it is and its unit, e.g. "|drift| (…) [deg]"."""
    from ...tuning.objective import OBJECTIVE_UNITS

    if not objective:
        return "second objective"
    unit = OBJECTIVE_UNITS.get(objective)
    return OBJECTIVE_TEXT.get(objective, objective) + (f" [{unit}]" if unit else "")


def optimisation_page(opt: OptimisedSet, ev: Evaluation):
    """The study's history, importances (and Pareto front) over the table of the optimised
    set and the presets, train / held-out."""
    from ...tuning.objective import OBJECTIVE_UNITS

    objective = opt.objective
    unit = OBJECTIVE_UNITS.get(objective, "–")
    header = ["parameter set", *THESIS_TUNED, f"train {objective} [{unit}]", f"held-out {objective} [{unit}]"]
    rows, bold = [], []
    for r in opt.table:
        rows.append([r.name, *[parameter_cell(k, r.params[k]) for k in THESIS_TUNED],
                     "n/a" if r.train is None else f"{r.train:.3f}",
                     "n/a" if r.heldout is None else f"{r.heldout:.3f}"])
        bold.append(set())
    if rows:
        for c in (len(header) - 2, len(header) - 1):  # train, held-out
            vals = [float(x[c]) if x[c] != "n/a" else np.inf for x in rows]
            bold[int(np.argmin(vals))].add(c)
    else:
        p = opt.params
        train = opt.train_value  # a given study: its own value on its own training logs
        rows = [["optimised", *[parameter_cell(k, getattr(p, k)) for k in THESIS_TUNED],
                 "n/a" if train is None else f"{train:.3f}", "n/a"]]
        bold = [set()]
    where = ("train: the study's training logs; held-out: not known for a given study or file"
             if not opt.table else f"train: seeds the study was tuned on; held-out: the report's seeds "
             f"{ev.seeds[0]}–{ev.seeds[-1]}, never seen")
    return F.optimisation_figure(opt.history, opt.importances, opt.pareto, (
        f"Source: {opt.source}. History: objective of every finished trial and the best so far. Table: "
        f"{objective_axis(objective)}, mean over the logs of each split ({where}); the best per column in "
        f"bold.{_judged(opt)}"), table=(header, rows, bold), title=OPT_TITLE,
        axes=(objective_axis(objective), objective_axis(opt.second_objective)))


def _judged(opt: OptimisedSet) -> str:
    """The verdicts of optimise (held-out, cross-validated) and its recommendation, as sentences."""
    lines = [v[0].upper() + v[1:] for v in opt.verdicts]
    if opt.recommendation:
        lines.append(opt.recommendation[0].upper() + opt.recommendation[1:])
    return "".join(f" {line.rstrip('.')}." for line in lines)
