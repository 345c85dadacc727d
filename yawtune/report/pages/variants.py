"""The variants of design §10 page: tuned on the suite, scored held out."""

from __future__ import annotations

import numpy as np

from .. import figures as F
from . import VARIANTS_TITLE

VARIANTS_HOLDOUT = ("flight", "quad_tools")


def variant_rows(ev, seed: int, quick: bool) -> list:
    """The variants of design §10 (yawtune.tuning.variants): each row tuned on the training
    seeds of the suite without the held-out scenarios, scored on the report's seeds (held-out
    seeds) and on the held-out scenarios (all seeds); the logs are the report's (``ev``, an
    :class:`~yawtune.report.evaluation.Evaluation`), each scenario at its own duration.
    Returns :func:`~yawtune.tuning.variants.compare_emulated`'s rows (picklable: the report
    runs this in a forked process beside its own study)."""
    from ... import tuning
    from ...tuning.variants import compare_emulated
    from ..evaluation import STUDY_TRAIN_SEEDS

    suite = tuning.THESIS_SUITE.with_changes(train_seeds=STUDY_TRAIN_SEEDS[quick], heldout_seeds=ev.seeds,
                                             holdout=list(VARIANTS_HOLDOUT))
    train, held = ev.suite_logs(suite)
    return compare_emulated(train, held, trials=variant_trials(quick), seed=seed)


def variant_trials(quick: bool) -> int:
    return 8 if quick else 40


def variants_page(rows: list, seeds: tuple[int, ...], seed: int, quick: bool):
    """The page of :func:`variant_rows`' rows."""
    import textwrap

    from ...tuning.suite import SPLIT_HELDOUT_SCENARIOS, SPLIT_HELDOUT_SEEDS
    from ..evaluation import STUDY_TRAIN_SEEDS

    trials = variant_trials(quick)
    train_seeds = STUDY_TRAIN_SEEDS[quick]
    cols = ["train", SPLIT_HELDOUT_SEEDS, SPLIT_HELDOUT_SCENARIOS]
    # headers and the list of switches over two lines or more: narrower columns, a larger font
    header = ["configuration", "switched on\n(tuned)", *[f"{c}\nrmse [deg]" for c in cols]]
    table, bold = [], []
    for r in rows:
        on = "\n".join(textwrap.wrap(", ".join(r.params[0].variants_on), 32)) if r.config.tuned else "–"
        table.append([r.config.label, on or "none", *[f"{r.scores[c].mean:.2f} ± {r.scores[c].std:.2f} "
                                                       f"(n={r.scores[c].n})" for c in cols]])
        bold.append(set())
    for j, c in enumerate(cols):
        vals = [r.scores[c].mean for r in rows]
        bold[int(np.nanargmin(vals))].add(j + 2)
    best_preset = min(r.scores[SPLIT_HELDOUT_SCENARIOS].mean for r in rows if not r.config.tuned)
    allv = rows[-1].scores[SPLIT_HELDOUT_SCENARIOS].mean
    return F.table_page(VARIANTS_TITLE, header, table, bold, (
        f"Heading rmse against truth per log [deg], mean ± std over the logs (n). Tuned rows: a TPE study of "
        f"{trials} trials each (seed {seed}, thesis presets enqueued first) on seeds "
        f"{', '.join(map(str, train_seeds))} of every scenario but {', '.join(VARIANTS_HOLDOUT)} (each at its own "
        f"duration); '+ NAME' searches that variant's switch (categorical) and its own parameters with the thresholds, "
        f"'+ all variants' every switch. Held-out seeds: the report's seeds {seeds[0]}–{seeds[-1]} of the training "
        f"scenarios; held-out scenarios: {', '.join(VARIANTS_HOLDOUT)} on all those seeds. On the held-out "
        f"scenarios all variants together score {allv:.2f}° against {best_preset:.2f}° for the better thesis "
        f"preset ({allv / best_preset:.2f}×). Full evaluation (200 trials, BROAD): benchmarks/bench_variants.py."),
        fontsize=7.5)
