"""The numbers as the report prints them: table cells, caption statistics, the thesis's own."""

from __future__ import annotations

import numpy as np

from ...tuning.space import DEFAULT_RANGES


def cell_mean_sd(v: np.ndarray) -> str:
    """mean±sd (sample sd) of ``v`` (n,) for a table cell, both to the mean's precision: no
    decimals from 10 on, one from 1, two below ("92±17", "1.4±0.2", "0.13±0.01")."""
    if v.size == 0:
        return "n/a"
    m = float(v.mean())
    d = 0 if abs(m) >= 9.95 else (1 if abs(m) >= 0.995 else 2)
    return f"{m:.{d}f}±{v.std(ddof=1):.{d}f}" if v.size > 1 else f"{m:.{d}f}"


def caption_stat(v: np.ndarray) -> str:
    """mean ± sd (n) for captions."""
    if v.size == 0:
        return "n/a"
    return f"{v.mean():.2f} ± {v.std(ddof=1) if v.size > 1 else 0.0:.2f}° (n = {v.size})"


def thesis_number(sc) -> str:
    t = sc.thesis
    keys = [("unfiltered_drift_deg_300s", "unfilt. {}°"), ("filtered_drift_deg_300s", "filt. {}°"),
            ("filtered_error_deg", "filt. {}° @245 s"), ("dcm_fluctuation_deg", "±{}° DCM"),
            ("mag_minus_filtered_after_deg", "gap {}°"), ("vehicle_turn_deg_300s", "turn {}°"),
            ("max_deviation_current_deg", "mag dev. {}°"), ("noise_increase_percent", "+{} % noise"),
            ("mean_filter_delay_s", "lag {} s")]
    parts = []
    for k, fmt in keys:
        if k in t:
            v = t[k]
            parts.append(fmt.format("–".join(map(str, v)) if isinstance(v, list) else v))
    return ", ".join(parts[:2]) if parts else "no number"


def parameter_cell(name: str, value, digits: int = 3) -> str:
    """A tuned parameter's value as a table prints it: a count (``mean_size``) as it is, a
    threshold to ``digits`` significant digits."""
    return str(value) if DEFAULT_RANGES[name].integer else f"{value:.{digits}g}"
