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
    fig.tight_layout()
    return fig


# ---- the thesis figures of the report (issue 8) ------------------------------------------
# One colour per filter and per thesis parameter set, on every page.
COLORS = {"gyro": "#d62728", "concept1": "#9467bd", "reject": "#8c564b", "dcm": "#e377c2",
          "thesis": "#1f77b4", "tab3": "#17becf", "tab4": "#1f77b4", "tab5": "#2ca02c", "tab6": "#bcbd22",
          "optimised": "#ff7f0e", "firmware": "#1f77b4", "vqf": "#393b79", "fusion": "#637939",
          "madgwick": "#843c39", "mag": "#7f7f7f", "truth": "#000000"}
_EXTRA = ["#5254a3", "#8ca252", "#bd9e39", "#ad494a", "#a55194", "#6b6ecf"]
MODE_COLORS = {0: "#bbbbbb", 1: "#d62728", 2: "#2ca02c"}


def color_of(label: str) -> str:
    """The colour of a filter label: ``thesis[tab5]`` → the tab5 colour (the thesis filter
    gets one per parameter set), ``reject[tab5]`` → the reject colour."""
    base, _, inner = label.partition("[")
    inner = inner.rstrip("]")
    if base == "thesis" and inner in COLORS:
        return COLORS[inner]
    if base in COLORS:
        return COLORS[base]
    return _EXTRA[sum(map(ord, base)) % len(_EXTRA)]


def relative(x: np.ndarray) -> np.ndarray:
    """(n,) deg, unwrapped and shifted to start at 0."""
    u = np.unwrap(np.asarray(x, dtype=np.float64), period=360.0)
    return u - u[0]


def _new(title: str, rows: int = 1, ratios=None, figsize=(11.0, 7.2), sharex: bool = True):
    fig, axes = plt.subplots(rows, 1, sharex=sharex, figsize=figsize, squeeze=False,
                             gridspec_kw=None if ratios is None else {"height_ratios": ratios})
    fig.suptitle(title, fontsize=13, x=0.02, ha="left", fontweight="bold")
    return fig, list(axes[:, 0])


def _caption(fig, text: str):
    """The caption at the foot of the page (its Text artist), wrapped to the page's width:
    170 characters a line, fewer where wide letters would run off the right edge."""
    import textwrap

    artist = fig.text(0.02, 0.012, "", fontsize=8.5, va="bottom", ha="left")
    renderer = fig.canvas.get_renderer()
    for chars in range(170, 100, -10):
        artist.set_text("\n".join(textwrap.wrap(text, chars)))
        if artist.get_window_extent(renderer).x1 <= 0.985 * fig.bbox.width:
            break
    return artist


def _finish(fig, caption: str, bottom: float = 0.16) -> object:
    _caption(fig, caption)
    fig.tight_layout(rect=(0, bottom, 1, 0.95))
    return fig


def _shade(ax, events, label_color=None):
    for label, t0, t1 in events:
        ax.axvspan(t0, t1, color=label_color or "#ffcc80", alpha=0.35, lw=0, label=label)


def _modi_strip(ax, t, mode):
    """The filter "Modi" (0 not ready, 1 failed test, 2 passed) as a coloured step strip."""
    mode = np.asarray(mode, dtype=float)
    ax.step(t, mode, where="post", color="k", lw=0.6, label="Modi")
    for m, c in MODE_COLORS.items():
        ax.fill_between(t, 0, mode, where=mode == m, step="post", color=c, lw=0, alpha=0.8)
    ax.set_yticks([0, 1, 2], ["0 not ready", "1 failed", "2 passed"], fontsize=8)
    ax.set_ylim(-0.2, 2.4)
    ax.set_ylabel("Modi")


def heading_figure(title: str, t, series: dict, *, mag=None, mag_right: bool = False, modi=None,
                   events=(), event_colors=None, caption: str = "", markers=()):
    """The layout of Abb. 31–46: headings [deg] over t [s].

    t (n,) s; series {label: (n,) deg} drawn in the label's colour (``truth`` dashed);
    mag (n,) deg the magnetic angle Ψ_mag, on a right axis when ``mag_right`` (Abb. 33/39);
    modi (n,) 0/1/2 the filter status strip under the angles (Abb. 37/39/45);
    events [(label, t0, t1)] shaded; markers [(t, label)] vertical lines."""
    rows = 2 if modi is not None else 1
    fig, axes = _new(title, rows, [4, 1] if rows == 2 else None)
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
        _modi_strip(axes[1], t, modi)
    axes[-1].set_xlabel("time t [s]")
    return _finish(fig, caption)


def gyro_drift_figure(t, yaw_gyro, caption: str, title: str = "Abb. 8 — unfiltered yaw angle at rest"):
    """Abb. 8: the unfiltered (gyro-integrated) yaw (n,) deg over t (n,) s at rest."""
    return heading_figure(title, t, {"gyro": relative(yaw_gyro)}, caption=caption)


def motor_noise_figure(t, mag, t_on: float, caption: str, window: float = 2.0, degree: int = 3):
    """Abb. 12/13: magnetometer components (n, 3) G minus their motors-off mean over
    t (n,) s with the motors-on marker at ``t_on``; below, the change of the noise
    (moving standard deviation over ``window`` s) in % of its motors-off value, with
    fitted polynomial curves (``degree``) per axis."""
    fig, axes = _new("Abb. 12/13 — magnetometer noise, brushless motors switched on", 2, [1, 1])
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
    return _finish(fig, caption)


def mean_filter_figure(t, mag_heading, sizes, caption: str):
    """Abb. 30: the raw magnetic heading (n,) deg at rest through mean filters of each
    size in ``sizes`` (samples), relative to its mean, over t (n,) s."""
    from ..scoring import moving_mean

    fig, axes = _new("Abb. 30 — noise of the magnetic angle with mean filters [MW-F] of 1, 50, 100 samples")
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
    return _finish(fig, caption)


def calibration_figure(t, yaw_gyro, mag_old, mag_current, caption: str):
    """Abb. 41/42: magnetic angle (n,) deg with the calibration of §5.2 (top) and the
    current one (bottom) beside the unfiltered yaw (n,) deg, motors off."""
    fig, axes = _new("Abb. 41/42 — turned by hand, calibration of §5.2 (top) and current calibration (bottom)", 2)
    for ax, mag, which in ((axes[0], mag_old, "calibration of §5.2"), (axes[1], mag_current, "current calibration")):
        ax.plot(t, relative(yaw_gyro), color=COLORS["gyro"], lw=1.2, label="gyro (unfiltered yaw)")
        ax.plot(t, relative(mag), color=COLORS["mag"], lw=1.0, label=f"magnetic angle, {which}")
        ax.set_ylabel("yaw angle [deg]")
        ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time t [s]")
    return _finish(fig, caption)


def bar_figure(title: str, groups: dict, ylabel: str, caption: str):
    """Grouped bars: {group: {label: value}} (errata, per-filter comparisons)."""
    fig, axes = _new(title)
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
    return _finish(fig, caption)


def optimisation_figure(history, importances, pareto, caption: str, table=None,
                        title: str = "Optimisation — history, importances, train / held-out table"):
    """History (trial number, value) with the best so far; importances {param: value}
    (or a reason string); the Pareto front [(v1, v2)] when the study had two objectives,
    else the history takes its place as well; ``table`` (header, rows, bold) as in
    :func:`table_page` under the panels (the parameter sets, train / held-out)."""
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
    ax.set_ylabel("objective: rmse vs truth [deg]")
    ax.set_title("history", fontsize=10)
    ax.grid(alpha=0.3)
    if pareto:
        ax = fig.add_subplot(gs[0, 1])
        p = np.array(pareto, dtype=float)
        ax.plot(p[:, 0], p[:, 1], "o-", color=COLORS["optimised"])
        ax.set_xlabel("first objective [deg]")
        ax.set_ylabel("second objective")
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
        _fill_table(fig, tab_ax, header, rows, bold, None, 10.0)
    _caption(fig, caption)
    return fig


def text_page(title: str, lines: list[str], *, mono: bool = False, fontsize: float = 9.5):
    """A page of text lines (title page, tables as text)."""
    fig = plt.figure(figsize=(11.0, 7.2))
    fig.suptitle(title, fontsize=13, x=0.02, ha="left", fontweight="bold")
    import textwrap

    y = 0.90
    step = fontsize / 7.2 / 72 * 1.45
    wrapped = []
    for line in lines:
        indent = " " * (len(line) - len(line.lstrip()))
        wrapped += textwrap.wrap(line, 150, subsequent_indent=indent + "   ") or [""]
    for line in wrapped:
        fig.text(0.03, y, line, fontsize=fontsize, family="monospace" if mono else None, va="top")
        y -= step
    return fig


MIN_TABLE_FONT = 7.0  # pt: the smallest table font the report prints


def _cell_overflow(fig, table) -> list[tuple[int, int, float]]:
    """Cells whose text is wider or taller than the cell: [(row, col, excess px)] (drawn first)."""
    renderer = fig.canvas.get_renderer()
    fig.draw_without_rendering()
    bad = []
    for (r, c), cell in table.get_celld().items():
        box = cell.get_window_extent(renderer)
        text = cell.get_text().get_window_extent(renderer)
        pad = 2.0  # px kept free on either side, so neighbouring cells never touch
        excess = max(text.width + 2 * pad - box.width, text.height - box.height)
        if excess > 0:
            bad.append((r, c, float(excess)))
    return bad


def table_overflow(fig) -> list[tuple[int, int, float]]:
    """The cells of a :func:`table_page` whose text does not fit: [(row, col, excess px)]."""
    return [x for ax in fig.axes for tab in ax.tables for x in _cell_overflow(fig, tab)]


MAX_TABLE_FONT = 12.0  # pt: a short table grows to this, not beyond
MAX_LINE_STRETCH = 2.2  # a row's lines at most this many times their natural 1.6 font sizes apart


def _fill_table(fig, ax, header: list[str], rows: list[list[str]], bold: list[set], col_widths,
                fontsize: float):
    """Draw the table into ``ax`` (axis off) so that it fills the axes: the font is the
    largest from ``fontsize`` up to :data:`MAX_TABLE_FONT` at which every cell fits
    (shrinking in 0.25 pt steps, not below :data:`MIN_TABLE_FONT`, where ``fontsize`` does
    not fit), and the rows share the axes' height, their lines spread at most
    :data:`MAX_LINE_STRETCH` times the natural distance."""
    table_rows = [header, *rows]
    if col_widths is None:
        # the longest line per column, in characters (bold headers and best cells count a little wider)
        chars = [max(max((len(x) for x in str(row[c]).split("\n")), default=1)
                     * (1.1 if k == 0 or c in bold[k - 1] else 1.0)
                     for k, row in enumerate(table_rows)) + 1.5 for c in range(len(header))]
        col_widths = [w / sum(chars) for w in chars]
    tab = ax.table(cellText=rows, colLabels=header, loc="upper center", cellLoc="center", colWidths=col_widths)
    tab.auto_set_font_size(False)
    lines = [max(str(x).count("\n") + 1 for x in row) for row in table_rows]
    ax_h_pt = ax.get_position().height * fig.get_figheight() * 72.0
    # the line height that fills the axes (a quarter line of padding per row)
    room = ax_h_pt / (sum(lines) + 0.25 * len(lines))

    def layout(size: float) -> None:
        tab.set_fontsize(size)
        line_h = min(room, MAX_LINE_STRETCH * 1.6 * size) / ax_h_pt  # axes fraction
        for (r, _c), cell in tab.get_celld().items():
            cell.set_height(line_h * lines[r] + 0.25 * line_h)

    for (r, c), cell in tab.get_celld().items():
        if r == 0:
            cell.set_text_props(fontweight="bold")
            cell.set_facecolor("#eeeeee")
        elif c in bold[r - 1]:
            cell.set_text_props(fontweight="bold")
            cell.set_facecolor("#d9f0d3")
    def fits(size: float) -> bool:
        layout(size)
        return not _cell_overflow(fig, tab)

    # Each check draws the whole figure (a table page: 0.3–0.5 s), so the 0.25 pt steps are
    # searched by bisection: a larger font never fits where a smaller one does not, so the
    # size found is the one stepping would find, in about 5 checks instead of up to 20.
    if not fits(fontsize):
        # the largest of fontsize − 0.25, − 0.5, … that fits; MIN_TABLE_FONT where none does
        smaller = list(dict.fromkeys(max(MIN_TABLE_FONT, fontsize - 0.25 * k)
                                     for k in range(1, int((fontsize - MIN_TABLE_FONT) / 0.25) + 2)))
        n = _leading(smaller, lambda s: not fits(s))
        layout(smaller[min(n, len(smaller) - 1)])
        return tab
    # room to spare: a larger font, while every cell still fits and a line stays within the room
    larger = [fontsize + 0.25 * k for k in range(1, int((MAX_TABLE_FONT - fontsize) / 0.25) + 1)]
    larger = [s for s in larger if s <= MAX_TABLE_FONT and 1.6 * s <= room]
    n = _leading(larger, fits)
    layout(larger[n - 1] if n else fontsize)
    return tab


def _leading(items: list, holds) -> int:
    """How many of ``items`` from the front satisfy ``holds``, for a ``holds`` that is true up
    to some item and false from there on (bisection: about log2(len) calls)."""
    lo, hi = 0, len(items)
    while lo < hi:
        mid = (lo + hi) // 2
        if holds(items[mid]):
            lo = mid + 1
        else:
            hi = mid
    return lo


def table_page(title: str, header: list[str], rows: list[list[str]], bold: list[set], caption: str,
               col_widths=None, fontsize: float = 9.0):
    """A table page: ``bold`` [set of column indices per row] marks the best cells.

    A cell may hold several lines ("\n"); its row grows with them. Without ``col_widths``
    each column is as wide as its longest line. The table fills the page down to the caption
    (:func:`_fill_table`): the font starts at ``fontsize`` pt, grows while the cells have room
    and shrinks in 0.25 pt steps while a cell's text does not fit, never below
    :data:`MIN_TABLE_FONT`."""
    fig = plt.figure(figsize=(11.0, 7.2))
    fig.suptitle(title, fontsize=13, x=0.02, ha="left", fontweight="bold")
    # the table reaches down to the caption, however many lines the caption has
    text = _caption(fig, caption)
    fig.draw_without_rendering()
    bottom = text.get_window_extent().y1 / fig.bbox.height + 0.02
    ax = fig.add_axes((0.01, bottom, 0.98, 0.92 - bottom))
    ax.axis("off")
    _fill_table(fig, ax, header, rows, bold, col_widths, fontsize)
    return fig


# ---- one function per reproduced thesis figure -------------------------------------------
TITLES = {
    "8": "Abb. 8 — unfiltered yaw angle at rest",
    "12/13": "Abb. 12/13 — magnetometer noise, brushless motors switched on",
    "15/16": "Abb. 15/16 — Pololu DCM at rest, without and with magnetic disturbances",
    "17/18": "Abb. 17/18 — analogues of Otto 2012 with reject: rotations, and at rest with disturbances",
    "30": "Abb. 30 — noise of the magnetic angle with mean filters [MW-F] of 1, 50, 100 samples",
    "31": "Abb. 31 — no rotation, no disturbance",
    "32": "Abb. 32 — no rotation, no disturbance, strong gyro drift",
    "33": "Abb. 33 — no rotation, with magnetic disturbances",
    "34": "Abb. 34 — with rotations, no disturbance",
    "35": "Abb. 35 — with rotations, with magnetic disturbances",
    "37": "Abb. 37 — no rotation, control by the unfiltered yaw, Modi = filter status",
    "38": "Abb. 38 — no rotation, control by the filtered yaw",
    "39": "Abb. 39 — no rotation, filtered control, pliers and magnet, Modi = filter status",
    "40": "Abb. 40 — turned from outside, control by the filtered yaw",
    "41/42": "Abb. 41/42 — turned by hand, calibration of §5.2 (top) and current calibration (bottom)",
    "44": "Abb. 44 — flight quadrocopter at rest, motors off",
    "45/46": "Abb. 45/46 — free flight with filtered control, then standing without motors",
}


def abb8(t, yaw_gyro, caption: str):
    """Abb. 8: the unfiltered yaw (n,) deg at rest over t (n,) s."""
    return gyro_drift_figure(t, yaw_gyro, caption, TITLES["8"])


def abb12_13(t, mag, t_on: float, caption: str):
    """Abb. 12/13: magnetometer (n, 3) G, motors on at ``t_on`` s, noise change with fits."""
    return motor_noise_figure(t, mag, t_on, caption)


def _two_panels(title: str, panels, label: str, caption: str):
    """Two stacked heading panels with their own time axes: panels [(t, yaw, truth, events)]
    with t (n,) s, yaw/truth (n,) deg, events [(label, t0, t1, colour)] shaded."""
    fig, axes = _new(title, 2, sharex=False)
    for ax, (t, yaw, truth, events) in zip(axes, panels, strict=True):
        ax.plot(t, yaw, color=color_of(label.split(" ")[0]), lw=1.1, label=label, zorder=3)
        ax.plot(t, truth, color="k", ls="--", lw=0.9, label="truth", zorder=3)
        for ev_label, t0, t1, colour in events:
            ax.axvspan(t0, t1, color=colour, alpha=0.5, lw=0, label=ev_label)
        ax.set_ylabel("yaw angle [deg]")
        ax.set_xlabel("time t [s]")
        ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
        ax.grid(alpha=0.3)
    return _finish(fig, caption)


def abb15_16(rest, disturbed, caption: str):
    """Abb. 15 (top) and 16 (bottom): the dcm heading at rest and with disturbances.
    rest = (t, yaw, truth); disturbed = (t, yaw, truth, events) with events
    [(label, t0, t1)]: a magnet shaded red, a screwdriver orange, as in the thesis."""
    ev = [(lab, a, b, "#ff9896" if "magnet" in lab else "#ffbb78") for lab, a, b in disturbed[3]]
    return _two_panels(TITLES["15/16"], [(*rest, []), (*disturbed[:3], ev)], "dcm (Pololu MinIMU-9 AHRS)", caption)


def abb17_18(rotations, disturbed, caption: str):
    """Analogues of Abb. 17 (top: rotations) and 18 (bottom: at rest with disturbances) with
    ``reject``: each (t, yaw, truth), t (n,) s, yaw/truth (n,) deg."""
    return _two_panels(TITLES["17/18"], [(*rotations, []), (*disturbed, [])], "reject", caption)


def abb30(t, mag_heading, caption: str):
    """Abb. 30: the raw magnetic heading through mean filters of 1, 50 and 100 samples."""
    return mean_filter_figure(t, mag_heading, (1, 50, 100), caption)


def abb31(t, series, mag, caption: str):
    """Abb. 31: series {label: (n,) deg}, magnetic angle (n,) deg on the left axis."""
    return heading_figure(TITLES["31"], t, series, mag=mag, caption=caption)


def abb32(t, series, mag, caption: str):
    return heading_figure(TITLES["32"], t, series, mag=mag, caption=caption)


def abb33(t, series, mag, caption: str):
    """Abb. 33: the magnetic angle on a right axis (§5.2.3)."""
    return heading_figure(TITLES["33"], t, series, mag=mag, mag_right=True, caption=caption)


def abb34(t, series, mag, caption: str):
    return heading_figure(TITLES["34"], t, series, mag=mag, caption=caption)


def abb35(t, series, mag, caption: str):
    return heading_figure(TITLES["35"], t, series, mag=mag, caption=caption)


def abb37(t, series, mag, modi, caption: str):
    """Abb. 37: with the filter "Modi" (n,) 0/1/2 as a strip under the angles."""
    return heading_figure(TITLES["37"], t, series, mag=mag, modi=modi, caption=caption)


def abb38(t, series, mag, caption: str):
    return heading_figure(TITLES["38"], t, series, mag=mag, caption=caption)


def abb39(t, series, mag, modi, events, caption: str):
    """Abb. 39: magnetic angle on a right axis, Modi strip, pliers/magnet intervals shaded."""
    return heading_figure(TITLES["39"], t, series, mag=mag, mag_right=True, modi=modi, events=events,
                          caption=caption)


def abb40(t, series, mag, caption: str):
    return heading_figure(TITLES["40"], t, series, mag=mag, caption=caption)


def abb41_42(t, yaw_gyro, mag_old, mag_current, caption: str):
    return calibration_figure(t, yaw_gyro, mag_old, mag_current, caption)


def abb44(t, series, mag, caption: str):
    return heading_figure(TITLES["44"], t, series, mag=mag, caption=caption)


def abb45_46(t, series, mag, modi, markers, caption: str):
    """Abb. 45/46 in one: flight, landing and the alignment marked [(t, label)], Modi strip."""
    return heading_figure(TITLES["45/46"], t, series, mag=mag, modi=modi, markers=markers, caption=caption)
