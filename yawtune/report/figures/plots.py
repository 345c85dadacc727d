"""The plots: a replay, the heading layout of Abb. 31–46, the noise, mean-filter,
calibration and bar figures, the optimisation page."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ...tilt import wrap  # noqa: E402
from .common import COLORS, add_caption, color_of, finish, modi_strip, new_figure, relative, tight  # noqa: E402
from .tables import fill_table  # noqa: E402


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
        ax.plot(t, r.outputs["yaw"], lw=1.0, label=r.label, color=color_of(r.label))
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
    # above the axes, so it hides no data
    ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.01), fontsize=8, ncol=4, frameon=False)
    ax.set_title(f"{Path(log.source).name}: reference {ref.label}", fontsize=9, loc="right")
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
            ax.plot(t, e, lw=0.9, label=r.label, color=color_of(r.label))
        ax.set_ylabel("error [deg]")
    else:
        for tc, _h in ref.checkpoints:
            ax.axvline(tc, color="k", lw=0.6)
        for r in result.runs:
            ax.plot(t, wrap(r.outputs["yaw"] - r.outputs["yaw"][0]), lw=0.9, label=r.label, color=color_of(r.label))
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
    tight(fig)
    return fig


def heading_figure(title: str, t, series: dict, *, mag=None, mag_right: bool = False, modi=None,
                   events=(), event_colors=None, caption: str = "", markers=()):
    """The layout of Abb. 31–46: headings [deg] over t [s].

    t (n,) s; series {label: (n,) deg} drawn in the label's colour (``truth`` dashed);
    mag (n,) deg the magnetic angle Ψ_mag, on a right axis when ``mag_right`` (Abb. 33/39);
    modi (n,) 0/1/2 the filter status strip under the angles (Abb. 37/39/45);
    events [(label, t0, t1)] shaded; markers [(t, label)] vertical lines."""
    rows = 2 if modi is not None else 1
    fig, axes = new_figure(title, rows, [4, 1] if rows == 2 else None)
    ax = axes[0]
    for label, y in series.items():
        style = {"ls": "--", "lw": 1.0} if label == "truth" else {"lw": 1.2}
        ax.plot(t, y, color=color_of(label), label=label, zorder=3, **style)
    if events:
        # one colour (and one legend entry) per kind of event
        kinds = list(dict.fromkeys(e[0] for e in events))
        for label, t0, t1 in events:
            k = kinds.index(label)
            c = (event_colors or {}).get(label, ["#ff9896", "#ffbb78", "#c5b0d5", "#c49c94"][k % 4])
            first = all(e[0] != label for e in events[: events.index((label, t0, t1))])
            ax.axvspan(t0, t1, color=c, alpha=0.35, lw=0, label=label if first else "_nolegend_")
    for k, (tm, label) in enumerate(markers):
        ax.axvline(tm, color="k", lw=0.8, ls=":")
        # above the axes, so a label never sits on the data; neighbouring markers alternate
        # sides of their line, so close ones (landing 230 s, aligned 245 s) do not collide
        left = k % 2 == 0 and len(markers) > 1
        ax.annotate(label, (tm, 1.0), xycoords=("data", "axes fraction"), xytext=(-3 if left else 3, 2),
                    textcoords="offset points", fontsize=8, ha="right" if left else "left", va="bottom")
    ax.set_ylabel("yaw angle [deg]")
    handles, labels = ax.get_legend_handles_labels()
    if mag is not None:
        if mag_right:
            ax2 = ax.twinx()
            ax2.plot(t, mag, color=COLORS["mag"], lw=0.9, label="magnetic angle Ψ_mag (right axis)")
            ax2.set_ylabel("magnetic angle Ψ_mag [deg]", color=COLORS["mag"])
            h2, l2 = ax2.get_legend_handles_labels()
            handles, labels = handles + h2, labels + l2
        else:
            # drawn under the filters: where a filter follows it, the filter stays visible
            ax.plot(t, mag, color=COLORS["mag"], lw=0.8, alpha=0.8, label="magnetic angle Ψ_mag", zorder=2)
            handles, labels = ax.get_legend_handles_labels()
    # legends outside the axes on the right, so they never hide data
    ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.08 if mag_right else 1.0, 1.0), fontsize=8,
              frameon=False)
    ax.grid(alpha=0.3)
    if modi is not None:
        modi_strip(axes[1], t, modi)
    axes[-1].set_xlabel("time t [s]")
    return finish(fig, caption)


def gyro_drift_figure(t, yaw_gyro, caption: str, title: str = "Abb. 8 — unfiltered yaw angle at rest"):
    """Abb. 8: the unfiltered (gyro-integrated) yaw (n,) deg over t (n,) s at rest."""
    return heading_figure(title, t, {"gyro": relative(yaw_gyro)}, caption=caption)


def motor_noise_figure(t, mag, t_on: float, caption: str, window: float = 2.0, degree: int = 3):
    """Abb. 12/13: magnetometer components (n, 3) G minus their motors-off mean over
    t (n,) s with the motors-on marker at ``t_on``; below, the change of the noise
    (moving standard deviation over ``window`` s) in % of its motors-off value, with
    fitted polynomial curves (``degree``) per axis."""
    fig, axes = new_figure("Abb. 12/13 — magnetometer noise, brushless motors switched on", 2, [1, 1])
    off = t < t_on
    axc = ["#1f77b4", "#2ca02c", "#9467bd"]
    dt = float(np.median(np.diff(t)))
    w = max(2, int(round(window / dt)))
    for j, ax_name in enumerate("xyz"):
        comp = mag[:, j] - mag[off, j].mean()
        # translucent: the three axes share one panel and the last drawn must not hide the others
        axes[0].plot(t, comp * 1000.0, lw=0.4, color=axc[j], alpha=0.55, label=f"mag_{ax_name}")
        x = mag[:, j]
        c1 = np.convolve(x, np.ones(w) / w, "valid")
        c2 = np.convolve(x * x, np.ones(w) / w, "valid")
        sd = np.sqrt(np.maximum(c2 - c1 * c1, 0.0))
        tc = t[w - 1:]
        base = sd[tc < t_on].mean()
        pct = 100.0 * (sd / base - 1.0)
        axes[1].plot(tc, pct, lw=0.6, color=axc[j], alpha=0.5, label=f"noise mag_{ax_name}")
        coef = np.polyfit(tc - tc[0], pct, degree)
        axes[1].plot(tc, np.polyval(coef, tc - tc[0]), lw=2.0, color=axc[j], label=f"fit (degree {degree}) {ax_name}")
    for ax in axes:
        ax.axvline(t_on, color="red", lw=1.5, label="motors on")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("field − motors-off mean [mG]")
    axes[1].set_ylabel(f"noise change [%] ({window:g} s std)")
    axes[0].legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
    axes[1].legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
    axes[-1].set_xlabel("time t [s]")
    return finish(fig, caption)


def mean_filter_figure(t, mag_heading, sizes, caption: str):
    """Abb. 30: the raw magnetic heading (n,) deg at rest through mean filters of each
    size in ``sizes`` (samples), relative to its mean, over t (n,) s."""
    from ...scoring import moving_mean

    fig, axes = new_figure("Abb. 30 — noise of the magnetic angle with mean filters [MW-F] of 1, 50, 100 samples")
    cols = ["#c7c7c7", "#ff7f0e", "#1f77b4"]
    u = np.unwrap(mag_heading, period=360.0)
    for k, n in enumerate(sizes):
        y = moving_mean(u, n)
        y = y - y[n:].mean() if len(y) > n else y - y.mean()
        axes[0].plot(t, y, lw=0.8 if n == 1 else 1.3, color=cols[k % 3], label=f"MW-F {n}")
    axes[0].set_ylabel("magnetic angle − mean [deg]")
    axes[0].set_xlabel("time t [s]")
    axes[0].legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
    axes[0].grid(alpha=0.3)
    return finish(fig, caption)


def calibration_figure(t, yaw_gyro, mag_old, mag_current, caption: str):
    """Abb. 41/42: magnetic angle (n,) deg with the calibration of §5.2 (top) and the
    current one (bottom) beside the unfiltered yaw (n,) deg, motors off."""
    fig, axes = new_figure("Abb. 41/42 — turned by hand, calibration of §5.2 (top) and current calibration (bottom)", 2)
    for ax, mag, which in ((axes[0], mag_old, "calibration of §5.2"), (axes[1], mag_current, "current calibration")):
        ax.plot(t, relative(yaw_gyro), color=COLORS["gyro"], lw=1.2, label="gyro (unfiltered yaw)")
        ax.plot(t, relative(mag), color=COLORS["mag"], lw=1.0, label=f"magnetic angle, {which}")
        ax.set_ylabel("yaw angle [deg]")
        ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time t [s]")
    return finish(fig, caption)


def bar_figure(title: str, groups: dict, ylabel: str, caption: str):
    """Grouped bars: {group: {label: value}} (errata, per-filter comparisons)."""
    fig, axes = new_figure(title)
    ax = axes[0]
    names = list(groups)
    labels = list(dict.fromkeys(k for g in groups.values() for k in g))
    width = 0.8 / max(1, len(labels))
    for j, lab in enumerate(labels):
        vals = [groups[g].get(lab, np.nan) for g in names]
        bars = ax.bar(np.arange(len(names)) + j * width, vals, width, label=lab,
                      color=["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e"][j % 4])
        for b, v in zip(bars, vals, strict=True):
            if np.isfinite(v):
                ax.annotate(f"{v:.1f}", (b.get_x() + b.get_width() / 2, v), ha="center", va="bottom", fontsize=8)
    ax.set_xticks(np.arange(len(names)) + width * (len(labels) - 1) / 2, names, fontsize=7)
    ax.set_ylabel(ylabel)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
    ax.grid(alpha=0.3, axis="y")
    return finish(fig, caption)


def optimisation_figure(history, importances, pareto, caption: str, table=None,
                        title: str = "Optimisation — history, importances, train / held-out table",
                        axes: tuple[str, str] = ("objective", "second objective")):
    """History (trial number, value) with the best so far; importances {param: value}
    (or a reason string); the Pareto front [(v1, v2)] when the study had two objectives,
    else the history takes its place as well; ``table`` (header, rows, bold) as in
    :func:`table_page` under the panels (the parameter sets, train / held-out). ``axes``:
    what the first and the second objective are, with their units (the history's y axis,
    the front's x and y)."""
    fig = plt.figure(figsize=(11.0, 7.2))
    fig.suptitle(title, fontsize=13, x=0.02, ha="left", fontweight="bold")
    # with a table the panels take the upper half of the page and the table the band below
    gs = fig.add_gridspec(1, 3, left=0.07, right=0.98, top=0.88, bottom=0.52 if table else 0.22, wspace=0.32)
    ax = fig.add_subplot(gs[0, 0] if pareto else gs[0, :2])
    if history:
        n, v = np.array(history, dtype=float).T
        ax.plot(n, v, "o", ms=3, color="#7f7f7f", label="trial")
        ax.plot(n, np.minimum.accumulate(v), color=COLORS["optimised"], lw=1.5, label="best so far")
        ax.legend(fontsize=8)
        finite = v[np.isfinite(v) & (v > 0)]
        if finite.size and finite.max() > 10.0 * finite.min():
            # a few bad trials (45° against a best of 2°) would flatten the best-so-far line
            ax.set_yscale("log")
    ax.set_xlabel("trial number")
    ax.set_ylabel(f"objective: {axes[0]}")
    ax.set_title("history", fontsize=10)
    ax.grid(alpha=0.3)
    if pareto:
        ax = fig.add_subplot(gs[0, 1])
        p = np.array(pareto, dtype=float)
        ax.plot(p[:, 0], p[:, 1], "o-", color=COLORS["optimised"])
        ax.set_xlabel(axes[0])
        ax.set_ylabel(axes[1])
        ax.set_title("Pareto front", fontsize=10)
    ax = fig.add_subplot(gs[0, 2])
    if isinstance(importances, dict) and importances:
        names = list(importances)
        ax.barh(names, [importances[k] for k in names], color=COLORS["optimised"])
        ax.set_xlabel("importance [–]")
        ax.invert_yaxis()
    else:
        ax.text(0.5, 0.5, f"importances:\n{importances}", ha="center", va="center", fontsize=9, wrap=True,
                transform=ax.transAxes)
        ax.set_xticks([])
        ax.set_yticks([])
    ax.set_title("parameter importances", fontsize=10)
    if table:
        header, rows, bold = table
        tab_ax = fig.add_axes((0.01, 0.12, 0.98, 0.30))
        tab_ax.axis("off")
        fill_table(fig, tab_ax, header, rows, bold, None, 10.0)
    add_caption(fig, caption)
    return fig


