"""Writing the report's pages: one PDF and a PNG per page, as a set, with matplotlib's
public API only (a page's title is ``Figure.get_suptitle()``, matplotlib ≥ 3.8)."""

from __future__ import annotations

import datetime as _dt
from collections.abc import Callable
from pathlib import Path

from .. import __version__
from ..fileio import atomic_path, png_set
from .forked import ForkedCall


def use_report_settings() -> None:
    """matplotlib's settings for the report, before its first page is drawn."""
    import matplotlib

    matplotlib.use("Agg")
    matplotlib.rcParams["figure.max_open_warning"] = 0  # the pages are kept open until the PDF is written
    matplotlib.rcParams["pdf.fonttype"] = 42  # TrueType: the page text can be extracted (titles, numbers)


def page_title(fig) -> str:
    """The title a page was given with ``fig.suptitle`` ("" for a page without one)."""
    return fig.get_suptitle()


def png_name(k: int, title: str) -> str:
    """The PNG file name of page ``k``: its number and the title up to the first " — " as
    a slug ("03_abb_12_13.png")."""
    slug = "".join(c if c.isalnum() else "_" for c in title.split(" — ")[0]).lower()
    slug = "_".join(part for part in slug.split("_") if part)
    return f"{k:02d}_{slug or 'page'}.png"


def write_pages(figs: list, out: Path, fig_dir: Path, on_page: Callable[[int], None] | None = None
                ) -> tuple[list[Path], list[str]]:
    """Write ``figs`` as the pages of the PDF ``out`` (atomically) and as PNGs (80 dpi) into
    ``fig_dir``, closing each figure once written; ``on_page(k)`` after page k (1-based).
    Returns (the PNG paths, the page titles).

    The PNGs are drawn by a forked process while this one writes the PDF: drawing a page
    twice, once per format, was 40 % of a quick report, and a page drawn in the child
    changes nothing in the parent's copy of it."""
    import matplotlib.pyplot as plt
    from matplotlib.backends.backend_pdf import PdfPages

    titles = [page_title(f) for f in figs]
    pngs = [fig_dir / png_name(k, t) for k, t in enumerate(titles)]
    metadata = {"Title": "yawtune evaluation report", "Author": "yawtune", "Creator": f"yawtune {__version__}",
                "Producer": f"yawtune {__version__} (matplotlib)", "CreationDate": _dt.datetime.now(_dt.UTC)}
    # the PNGs are a set with the PDF: written into a temporary directory and moved in place
    # only after the PDF is, so an interrupted run leaves the earlier PDF with its own PNGs
    with (png_set(fig_dir) as staging, atomic_path(out, param="out") as tmp):
        try:
            with ForkedCall(f"writing the PNGs into {fig_dir}", _write_pngs, figs,
                            [staging / p.name for p in pngs]) as png_writer:
                with PdfPages(tmp, metadata=metadata) as pdf:
                    for k, f in enumerate(figs):
                        pdf.savefig(f)
                        if on_page:
                            on_page(k + 1)
                png_writer.result()
        finally:
            for f in figs:
                plt.close(f)
    return pngs, titles


def _write_pngs(figs: list, paths: list[Path]) -> None:
    for f, path in zip(figs, paths, strict=True):
        f.savefig(path, format="png", dpi=80)
