"""Writing the report's pages: one PDF (matplotlib's public API only; a page's title is
``Figure.get_suptitle()``, matplotlib ≥ 3.8) and a PNG of each of its pages (PDFium), as
a set."""

from __future__ import annotations

import datetime as _dt
from collections.abc import Callable
from pathlib import Path

from .. import __version__
from ..fileio import atomic_path, png_set
from .forked import ForkedCall, can_fork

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
    (80 dpi) into ``fig_dir``, closing each figure once written; ``on_page(k)`` when about k
    pages are written (never fewer than before). Returns (the PNG paths, the page titles).

    Two processes write the pages, each taking the next page not yet taken into a PDF of its
    own and rasterising its pages with PDFium (pypdfium2); this one then moves the forked
    one's pages into its own PDF, in page order. Writing them one after the other in this
    process was a quarter of a quick report; matplotlib drawing every page a second time for
    the PNGs took 4.9 s of CPU against PDFium's 1.3 s, and a PNG now shows its page exactly."""
    import tempfile

    import matplotlib.pyplot as plt

    titles = [page_title(f) for f in figs]
    pngs = [fig_dir / png_name(k, t) for k, t in enumerate(titles)]
    metadata = {"Title": "yawtune evaluation report", "Author": "yawtune",
                "Creator": f"yawtune {__version__} (matplotlib, PDFium)", "CreationDate": _dt.datetime.now(_dt.UTC)}
    # the PNGs are a set with the PDF: written into a temporary directory and moved in place
    # only after the PDF is, so an interrupted run leaves the earlier PDF with its own PNGs
    with (png_set(fig_dir) as staging, atomic_path(out, param="out") as tmp,
          tempfile.TemporaryDirectory(prefix="yawtune-pages-") as parts):
        try:
            taken = _page_counter()
            here, there = Path(parts) / "here.pdf", Path(parts) / "there.pdf"
            mine_first = _take_page(taken, len(figs))  # this one's part is never empty (it holds the metadata)
            with ForkedCall(f"writing the pages of {out}", _write_part, figs, taken, there, None,
                            [staging / p.name for p in pngs]) as other:
                mine = _write_part(figs, taken, here, metadata, [staging / p.name for p in pngs], first=mine_first,
                                   on_page=on_page)
                theirs = other.result()
        finally:
            for f in figs:
                plt.close(f)
        _merge(here, mine, there, theirs, tmp)
    return pngs, titles


def _page_counter():
    import multiprocessing

    return multiprocessing.get_context("fork").Value("l", 0) if can_fork() else _LocalCounter()


class _LocalCounter:
    """The counter where no process is forked (one process takes every page)."""

    def __init__(self) -> None:
        self.value = 0

    def get_lock(self):
        import contextlib

        return contextlib.nullcontext()


def _take_page(taken, n: int) -> int | None:
    with taken.get_lock():
        k = taken.value
        taken.value = k + 1
    return k if k < n else None


def _write_part(figs: list, taken, path: Path, metadata: dict | None, pngs: list[Path], *, first: int | None = None,
                on_page: Callable[[int], None] | None = None) -> list[int]:
    """The pages this process takes (``first``, then the next not yet taken, until none is
    left) into the PDF ``path``, then each as its PNG. Returns their page numbers, in order."""
    from matplotlib.backends.backend_pdf import PdfPages

    mine: list[int] = []
    k = first if first is not None else _take_page(taken, len(figs))
    if k is None:
        return mine
    with PdfPages(path, metadata=metadata) as pdf:
        while k is not None:
            pdf.savefig(figs[k])
            mine.append(k)
            k = _take_page(taken, len(figs))
            if on_page:  # pages taken by both processes, less the one each is writing now
                on_page(max(len(mine), min(taken.value, len(figs)) - 2))
    rasterise_pages(path, [pngs[k] for k in mine], dpi=PNG_DPI, forked=False)
    return mine


def _merge(here: Path, mine: list[int], there: Path, theirs: list[int], out: Path) -> None:
    """The pages of ``there`` (page numbers ``theirs``) moved into ``here`` (``mine``) at
    their places, saved as ``out``."""
    import pypdfium2

    doc = pypdfium2.PdfDocument(here)
    try:
        if theirs:
            other = pypdfium2.PdfDocument(there)
            try:
                # in page order: every page before k is in place when k is inserted
                for j, k in sorted(enumerate(theirs), key=lambda jk: jk[1]):
                    doc.import_pages(other, pages=[j], index=k)
            finally:
                other.close()
        doc.save(out)
    finally:
        doc.close()


def rasterise_pages(pdf: Path, paths: list[Path], dpi: float, *, forked: bool = True) -> None:
    """Page k of the PDF ``pdf`` as the PNG ``paths[k]`` at ``dpi``; with ``forked`` the odd
    pages in a forked process (:class:`ForkedCall`), the even ones here."""
    if not forked:
        _rasterise(pdf, paths, dpi, 0, 1)
        return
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

