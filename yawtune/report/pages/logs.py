"""One replay page per user log."""

from __future__ import annotations

from pathlib import Path

from ...filters import FILTERS
from .. import figures as F

def log_page(path):
    from ...io import load_log
    from ...replay import replay

    log = load_log(path)
    names = [n for n in FILTERS if n in ("gyro", "concept1", "reject", "thesis", "dcm")]
    res = replay(log, filters=names)
    fig = F.replay_figure(res)
    fig.suptitle(f"Log — {Path(path).name}", fontsize=13, x=0.02, ha="left", fontweight="bold")
    lines = []
    for r in res.runs:
        s = r.scores
        lines.append(f"{r.label}: drift {s['drift']:.2f}°, rmse {s['rmse']:.2f}° ({res.reference.label})"
                     if s.get("drift") is not None else f"{r.label}: not scored")
    F.add_caption(fig, "; ".join(lines))
    F.tight(fig, rect=(0, 0.08, 1, 0.95))
    return fig
