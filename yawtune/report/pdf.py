"""Writing the report's pages: one PDF (matplotlib's public API only; a page's title is
``Figure.get_suptitle()``, matplotlib ≥ 3.8) and a PNG of each of its pages (PDFium), as
a set."""

from __future__ import annotations

import datetime as _dt
from collections.abc import Callable
from pathlib import Path

from .. import __version__
from ..fileio import atomic_path, png_set
from .forked import ForkedCall

PNG_DPI = 80  # the PNG beside each page: 880 × 577 px for an 11 × 7.2 in page


def use_report_settings() -> None:
    """matplotlib's settings for the report, before its first page is drawn."""
    import matplotlib

    matplotlib.use("Agg")
    matplotlib.rcParams["figure.max_open_warning"] = 0  # the pages are kept open until the PDF is written
    matplotlib.rcParams["pdf.fonttype"] = 42  # TrueType: the page text can be extracted (titles, numbers)
    # zlib level 1, not 6: a quick report's PDF is written 0.7 s sooner (of 4.5 s) and
    # is 3.2 MB instead of 2.7 MB
    matplotlib.rcParams["pdf.compression"] = 1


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
    """Write ``figs`` as the pages of the PDF ``out`` (atomically) and each page as a PNG
    (80 dpi) into ``fig_dir``, closing each figure once written; ``on_page(k)`` after page k
    (1-based). Returns (the PNG paths, the page titles).

    The PNGs are the PDF's pages rasterised by PDFium (pypdfium2), half of them in a forked
    process: matplotlib drew each page a second time for them, which took 4.9 s of a quick
    report's CPU against PDFium's 1.3 s, and a PNG now shows its page exactly."""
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
            with PdfPages(tmp, metadata=metadata) as pdf:
                for k, f in enumerate(figs):
                    pdf.savefig(f)
                    if on_page:
                        on_page(k + 1)
        finally:
            for f in figs:
                plt.close(f)
        rasterise_pages(tmp, [staging / p.name for p in pngs], dpi=PNG_DPI)
    return pngs, titles


def rasterise_pages(pdf: Path, paths: list[Path], dpi: float) -> None:
    """Page k of the PDF ``pdf`` as the PNG ``paths[k]`` at ``dpi``: the odd pages in a
    forked process (:class:`ForkedCall`), the even ones here."""
    with ForkedCall(f"writing the PNGs beside {pdf.name}", _rasterise, pdf, paths, dpi, 1, 2) as odd:
        _rasterise(pdf, paths, dpi, 0, 2)
        odd.result()


def _rasterise(pdf: Path, paths: list[Path], dpi: float, first: int, step: int) -> None:
    # imported here, after the fork: each process opens PDFium and the document itself
    import pypdfium2

    doc = pypdfium2.PdfDocument(pdf)
    try:
        for k in range(first, len(paths), step):
            page = doc[k]
            try:
                page.render(scale=dpi / 72.0).to_pil().save(paths[k], format="png")  # a PDF unit is 1/72 in
            finally:
                page.close()
    finally:
        doc.close()

