"""The summary table: |drift| against truth per scenario and filter, mean±sd over the seeds."""

from __future__ import annotations

from ...filters.params import FilterParams
import numpy as np

from .. import figures as F
from ..evaluation import BASELINES, PRESETS, Evaluation, peer_filters
from . import SUMMARY_SCENARIOS, SUMMARY_TITLE
from .cells import cell_mean_sd, thesis_number

def summary_columns(opt: FilterParams | None, train_seeds=()) -> list[tuple[str, str, str | None]]:
    """[(column label, filter, parameter set)] of the summary table; the optimised set
    twice when its training seeds are known (train / held-out)."""
    cols = [(b, b, None) for b in BASELINES]
    cols += [(f"thesis {p}", "thesis", p) for p in PRESETS]
    if opt is not None:
        if train_seeds:
            cols.append(("optimised train", "thesis", "optimised train"))
        cols.append(("optimised held-out" if train_seeds else "optimised", "thesis", "optimised"))
    cols += [(p, p, None) for p in peer_filters()]
    return cols



def summary_cells(ev: Evaluation, progress=None) -> dict:
    """The summary's cells of every column but the peers' — the thesis filter's and the
    baselines' |drift| per seed, {(scenario, filter, parameter set): (n,) deg} —
    ``progress()`` after each scenario. The report computes them while the peers are still
    being scored in a forked process (their cells come from :meth:`Evaluation.take_scores`)."""
    peers = peer_filters()
    own = [(name, which) for _label, name, which in summary_columns(ev.optimised, ev.train_seeds)
           if name not in peers]
    cells = {}
    for scen in SUMMARY_SCENARIOS:
        for name, which in own:
            cells[scen, name, which] = ev.drifts(scen, name, which)
        if progress:
            progress()
    return cells


def summary_page(ev: Evaluation, cells: dict | None = None):
    """The summary table page; ``cells``: those :func:`summary_cells` computed already."""
    from ...emulator import get_scenario

    cols = summary_columns(ev.optimised, ev.train_seeds)
    header = ["scenario\n(Abb.)", "thesis\nreports", *[SHORT_HEADERS.get(c[0], c[0]).replace(" ", "\n")
                                                     for c in cols]]
    computed = cells or {}
    rows, bold = [], []
    for scen in SUMMARY_SCENARIOS:
        sc = get_scenario(scen)
        cells, means = [], []
        for _label, name, which in cols:
            v = computed.get((scen, name, which))
            if v is None:
                v = ev.drifts(scen, name, which)
            cells.append(cell_mean_sd(v))
            # the training column is on other seeds: not a fair contender for "best"
            means.append(v.mean() if v.size and which != "optimised train" else np.inf)
        best = int(np.argmin(means))
        # long scenario names and two thesis numbers go on two lines, so the columns stay narrow
        name = scen if len(scen) <= 16 else scen.replace("_", "_\n", 1)
        rows.append([f"{name} ({sc.figure.replace('Abb. ', '')})", thesis_number(sc).replace(", ", ",\n"),
                     *cells])
        bold.append({best + 2})
    peers = peer_filters()
    short = [f"'{SHORT_HEADERS[c[0]]}' = {c[0]}" for c in cols if c[0] in SHORT_HEADERS]
    cap = (f"Cells: |drift| against the emulator's truth [deg] (design §7: error at the end minus the error at the "
           f"first scored sample, the same for every set), mean±sd over n = {len(ev.seeds)} seeds "
           f"({ev.seeds[0]}–{ev.seeds[-1]}), every "
           f"filter scored the same way; best (lowest mean over these seeds) per row in bold on green. Columns: "
           f"{', '.join(short)} (the thesis filter with that parameter set). Baselines use the "
           f"scenario's thesis preset; 'optimised held-out' = the optimised set on these seeds, which the study "
           f"never saw; "
           f"'optimised train' = the same set on the study's training seeds "
           f"({', '.join(map(str, ev.train_seeds)) or 'not known for a given study or file'}). "
           f"Peer filters registered: {', '.join(peers) if peers else 'none on this branch'}. "
           f"The thesis column quotes what the thesis reports (often a different quantity).")
    return F.table_page(SUMMARY_TITLE, header, rows, bold, cap, fontsize=9)


# the summary's column headers, shortened so that 16 columns fit; the caption spells them out
SHORT_HEADERS = {"thesis tab3": "tab3", "thesis tab4": "tab4", "thesis tab5": "tab5",
                  "thesis tab6": "tab6", "optimised train": "opt. train", "optimised held-out": "opt. held-out",
                  "optimised": "opt."}
