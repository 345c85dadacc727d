"""The report's pages, one module per page family, and their titles in order.

title.py          the title page (seeds, parameter sets, where each number comes from)
summary.py        the summary table: |drift| per scenario and filter
thesis_figures.py one page per reproduced thesis figure, our numbers beside the thesis's
errata.py         the two errata, measured
variants.py       the variants beyond the thesis, tuned and held out
optimisation.py   the study's history, importances and train / held-out table
broad.py          the BROAD trials with the benchmark's metric
logs.py           one replay page per user log
cells.py          the numbers as a table cell or caption prints them
"""

from __future__ import annotations

from pathlib import Path

from ..titles import TITLES

SUMMARY_SCENARIOS = ("gyro_drift", "motor_noise", "dcm_static", "dcm_magnet", "noise_mean_filter", "static",
                     "static_strong_drift", "static_magnet", "rotations", "rotations_magnet",
                     "quad_unfiltered_control", "quad_static", "quad_tools", "quad_external_turns",
                     "quad_calibration", "flight_static", "flight")
FIGURE_TITLES = list(TITLES.values())
ERRATA_TITLE = "Errata — Glg. 14 (hard-iron offset) and Glg. 16/17 (tilt compensation), measured"
VARIANTS_TITLE = "Variants beyond the thesis — tuned variants against the thesis presets, held out"
# one page: the history (with the Pareto front beside it when there is one), the importances
# and the train / held-out table under them
OPT_TITLE = "Optimisation — history, importances, train / held-out table"
SUMMARY_TITLE = "Summary — |drift| against truth per scenario and filter"
TITLE = "yawtune evaluation report"


BROAD_TITLE = "BROAD — heading RMSE on real IMU data with optical truth (the benchmark's metric)"


def page_titles(*, logs=(), broad: bool = False) -> list[str]:
    """The page titles in order (what the tests check the PDF against); the BROAD page only
    when a BROAD directory was given."""
    out = [TITLE, SUMMARY_TITLE, *FIGURE_TITLES, ERRATA_TITLE, VARIANTS_TITLE, OPT_TITLE]
    out += [BROAD_TITLE] if broad else []
    out += [f"Log — {Path(p).name}" for p in logs]
    return out
