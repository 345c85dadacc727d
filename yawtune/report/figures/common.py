"""What every figure shares: file names and atomic saving, one colour per filter and
parameter set, the page frame (title, caption, shading, the Modi strip)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ...errors import YawtuneError  # noqa: E402


FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


def check_figure_path(path: str | Path, *, param: str = "path") -> Path:
    """``path`` as a figure file name (.png, .pdf or .svg); ``param`` names it in the error."""
    path = Path(path)
    if path.suffix.lower() not in FIGURE_SUFFIXES:
        raise YawtuneError("use a .png, .pdf or .svg file name", param=param, value=path)
    return path


def save_figure(fig, path: str | Path, dpi: int = 120, *, param: str = "path") -> Path:
    """Save ``fig`` atomically as the format its suffix names, and close it."""
    from ...fileio import atomic_path

    path = check_figure_path(path, param=param)
    try:
        with atomic_path(path, param=param) as tmp:
            fig.savefig(tmp, format=path.suffix.lower().lstrip("."), dpi=dpi)
    finally:
        plt.close(fig)
    return path


# ---- the thesis figures of the report ---------------------------------------------------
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


def new_figure(title: str, rows: int = 1, ratios=None, figsize=(11.0, 7.2), sharex: bool = True):
    fig, axes = plt.subplots(rows, 1, sharex=sharex, figsize=figsize, squeeze=False,
                             gridspec_kw=None if ratios is None else {"height_ratios": ratios})
    fig.suptitle(title, fontsize=13, x=0.02, ha="left", fontweight="bold")
    return fig, list(axes[:, 0])


def add_caption(fig, text: str):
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


def tight(fig, rect=(0.0, 0.0, 1.0, 1.0)) -> None:
    """Lay the figure's axes out once, now (``tight_layout`` in ``rect``), and leave it
    without a layout engine: ``tight_layout`` leaves a placeholder engine behind, and with
    any engine set ``savefig`` draws the whole figure once more before drawing it: the 17
    thesis figure pages' savefig took 2.5–3.3 s instead of 1.5–2.0 s (one core), for the
    same pages."""
    fig.tight_layout(rect=rect)
    fig.set_layout_engine(None)


def finish(fig, caption: str, bottom: float = 0.16) -> object:
    add_caption(fig, caption)
    tight(fig, rect=(0, bottom, 1, 0.95))
    return fig


def shade(ax, events, label_color=None):
    for label, t0, t1 in events:
        ax.axvspan(t0, t1, color=label_color or "#ffcc80", alpha=0.35, lw=0, label=label)


def modi_strip(ax, t, mode):
    """The filter "Modi" (0 not ready, 1 failed test, 2 passed) as a coloured step strip."""
    mode = np.asarray(mode, dtype=float)
    ax.step(t, mode, where="post", color="k", lw=0.6, label="Modi")
    for m, c in MODE_COLORS.items():
        ax.fill_between(t, 0, mode, where=mode == m, step="post", color=c, lw=0, alpha=0.8)
    ax.set_yticks([0, 1, 2], ["0 not ready", "1 failed", "2 passed"], fontsize=8)
    ax.set_ylim(-0.2, 2.4)
    ax.set_ylabel("Modi")

