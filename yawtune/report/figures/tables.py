"""Text pages and tables: a table's font fitted by bisection so that every cell holds its
text (``MIN_TABLE_FONT`` … ``MAX_TABLE_FONT``)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .common import add_caption  # noqa: E402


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


def _overflowing_cells(fig, table):
    """Yield the cells whose text is wider or taller than the cell: (row, col, excess px).

    Nothing is drawn: a cell's width is its column's share of the axes and its height is the
    one :func:`fill_table` set, and a text's extent does not depend on where it stands, so
    measuring the texts alone gives what a drawn page shows (a full draw per check took
    0.3–0.5 s of a table page's fitting)."""
    renderer = fig.canvas.get_renderer()
    for (r, c), cell in table.get_celld().items():
        box = cell.get_window_extent(renderer)
        text = cell.get_text().get_window_extent(renderer)
        pad = 2.0  # px kept free on either side, so neighbouring cells never touch
        excess = max(text.width + 2 * pad - box.width, text.height - box.height)
        if excess > 0:
            yield r, c, float(excess)


def table_overflow(fig) -> list[tuple[int, int, float]]:
    """The cells of a :func:`table_page` whose text does not fit: [(row, col, excess px)]."""
    return [x for ax in fig.axes for tab in ax.tables for x in _overflowing_cells(fig, tab)]


MAX_TABLE_FONT = 12.0  # pt: a short table grows to this, not beyond
MAX_LINE_STRETCH = 2.2  # a row's lines at most this many times their natural 1.6 font sizes apart


def fill_table(fig, ax, header: list[str], rows: list[list[str]], bold: list[set], col_widths,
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
        return next(_overflowing_cells(fig, tab), None) is None  # the first cell that overflows settles it

    # Each check lays out every cell's text at a new size, so the 0.25 pt steps are searched
    # by bisection: a larger font never fits where a smaller one does not, so the size found
    # is the one stepping would find, in about 5 checks instead of up to 20.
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
    (:func:`fill_table`): the font starts at ``fontsize`` pt, grows while the cells have room
    and shrinks in 0.25 pt steps while a cell's text does not fit, never below
    :data:`MIN_TABLE_FONT`."""
    fig = plt.figure(figsize=(11.0, 7.2))
    fig.suptitle(title, fontsize=13, x=0.02, ha="left", fontweight="bold")
    # the table reaches down to the caption, however many lines the caption has
    text = add_caption(fig, caption)
    fig.draw_without_rendering()
    bottom = text.get_window_extent().y1 / fig.bbox.height + 0.02
    ax = fig.add_axes((0.01, bottom, 0.98, 0.92 - bottom))
    ax.axis("off")
    fill_table(fig, ax, header, rows, bold, col_widths, fontsize)
    return fig


