"""One replay page per user log."""

from __future__ import annotations

from pathlib import Path

from ...filters import FILTERS
from .. import figures as F

def log_page(path, warnings: list[str] | None = None):
    """The replay page of a user log; a set not ready for more than half of it is marked in
    the caption and, as replay does, warned about in ``warnings`` (docs/scoring.md)."""
    from ...io import load_log
    from ...replay import replay
    from ...scoring import not_ready_warning

    log = load_log(path)
    names = [n for n in FILTERS if n in ("gyro", "concept1", "reject", "thesis", "dcm")]
    res = replay(log, filters=names)
    fig = F.replay_figure(res)
    fig.suptitle(f"Log — {Path(path).name}", fontsize=13, x=0.02, ha="left", fontweight="bold")
    lines = []
    for r in res.runs:
        s = r.scores
        line = (f"{r.label}: drift {s['drift']:.2f}°, rmse {s['rmse']:.2f}° ({res.reference.label})"
                if s.get("drift") is not None else f"{r.label}: not scored")
        if s.get("heading_offset") is not None:
            line += f", rmse_abs {s['rmse_abs']:.2f}° after the truth frame's offset {s['heading_offset']:.1f}°"
        late = not_ready_warning(r.label, s.get("not_ready"), str(path))
        if late:
            line += f" — not ready for {100 * s['not_ready']:.0f} % of the log (gyro only there)"
            if warnings is not None:
                warnings.append(late)
        lines.append(line)
    F.add_caption(fig, "; ".join(lines))
    F.tight(fig, rect=(0, 0.08, 1, 0.95))
    return fig
