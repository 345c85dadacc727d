"""Figures. Every function returns a matplotlib Figure; :func:`save_figure` writes it
atomically (a half-written file never replaces a good one)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..errors import YawtuneError  # noqa: E402
from ..tilt import wrap  # noqa: E402


FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


def check_figure_path(path: str | Path, *, param: str = "path") -> Path:
    """``path`` as a figure file name (.png, .pdf or .svg); ``param`` names it in the error."""
    path = Path(path)
    if path.suffix.lower() not in FIGURE_SUFFIXES:
        raise YawtuneError("use a .png, .pdf or .svg file name", param=param, value=path)
    return path


def save_figure(fig, path: str | Path, dpi: int = 120, *, param: str = "path") -> Path:
    """Save ``fig`` atomically as the format its suffix names, and close it."""
    from ..fileio import atomic_path

    path = check_figure_path(path, param=param)
    try:
        with atomic_path(path, param=param) as tmp:
            fig.savefig(tmp, format=path.suffix.lower().lstrip("."), dpi=dpi)
    finally:
        plt.close(fig)
    return path


def replay_figure(result):
    """Heading of each run with the reference, the magnetic angle on a right axis, the
    error against the reference, and the thesis filter's state as 0/1 strips."""
    log = result.log
    t = log.t
    ref = result.reference
    with_state = [r for r in result.runs if "failed" in r.outputs]
    state_run = next((r for r in with_state if r.filter == "thesis"), with_state[0] if with_state else None)
    rows = 3 if state_run is not None else 2
    fig, axes = plt.subplots(rows, 1, sharex=True, figsize=(10, 7.5),
                             gridspec_kw={"height_ratios": [3, 2, 1.4][:rows]})
    ax = axes[0]
    for r in result.runs:
        ax.plot(t, r.outputs["yaw"], lw=1.0, label=r.label)
    if ref.values is not None:
        # drawn in the filters' frame: shifted to the first run's heading at the first
        # sample both have (a relative heading starts at 0, the reference need not)
        ok = np.isfinite(ref.values)
        if ok.any():
            i0 = int(np.argmax(ok))
            shown = np.full_like(ref.values, np.nan)
            shown[ok] = np.unwrap(ref.values[ok], period=360.0)
            shown -= shown[i0] - result.runs[0].outputs["yaw"][i0]
            ax.plot(t, shown,
                    "k--", lw=0.8, label=f"reference: {ref.kind} (aligned at the start)")
    ax.set_ylabel("heading [deg]")
    ax.legend(loc="upper left", fontsize=8, ncol=2)
    ax.set_title(f"{Path(log.source).name}: reference {ref.label}", fontsize=10)
    if state_run is not None and "mag_angle" in state_run.outputs:
        ax2 = ax.twinx()
        ax2.plot(t, state_run.outputs["mag_angle"], color="tab:gray", lw=0.6, alpha=0.6)
        ax2.set_ylabel("magnetic angle Ψ_mag [deg]", color="tab:gray")
    ax = axes[1]
    if ref.values is not None:
        for r in result.runs:
            d = np.unwrap(r.outputs["yaw"] - ref.values, period=360.0)
            ready = np.maximum.accumulate(np.asarray(r.outputs["ready"], bool))
            i0 = int(np.argmax(ready))
            e = np.where(ready, d - d[i0], np.nan)
            ax.plot(t, e, lw=0.9, label=r.label)
        ax.set_ylabel("error [deg]")
    else:
        for tc, _h in ref.checkpoints:
            ax.axvline(tc, color="k", lw=0.6)
        for r in result.runs:
            ax.plot(t, wrap(r.outputs["yaw"] - r.outputs["yaw"][0]), lw=0.9, label=r.label)
        ax.set_ylabel("heading change [deg]")
    ax.axhline(0, color="k", lw=0.5)
    if state_run is not None:
        ax = axes[2]
        o = state_run.outputs
        strips = [("ready", o["ready"]), ("passed", o["passed"])]
        for k, name in ((1, "fail 1 gyro"), (2, "fail 2 |B|"), (3, "fail 3 diff")):
            strips.append((name, o["failed"] == k))
        for j, (_name, v) in enumerate(strips):
            ax.fill_between(t, j, j + 0.8 * np.asarray(v, float), step="post", lw=0)
        ax.set_yticks([j + 0.4 for j in range(len(strips))], [s[0] for s in strips], fontsize=7)
        ax.set_ylim(-0.2, len(strips))
        ax.set_title(f"state of {state_run.label}", fontsize=8, loc="left")
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    return fig
