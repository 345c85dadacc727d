"""Writing the report's pages: one PDF (matplotlib's public API only; a page's title is
``Figure.get_suptitle()``, matplotlib ≥ 3.8) and a PNG of each of its pages (PDFium), as
a set."""

from __future__ import annotations

import datetime as _dt
from collections.abc import Callable
from pathlib import Path

from .. import __version__
from ..emulator.many import take_next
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
    :class:`ReportPages` with no forked part."""
    titles = [page_title(f) for f in figs]
    with ReportPages(out, fig_dir, titles) as pages:
        return pages.finish(dict(enumerate(figs)), [], on_page)


class ReportPages:
    """The report's PDF ``out`` and its PNGs in ``fig_dir`` being written, as one set: pages
    ``titles`` (in order). Inside the block, :meth:`start_part` has a run of pages built and
    written by a forked process while this one goes on; :meth:`finish` writes the other pages
    and puts the PDF together. On an error or an interrupt nothing is left: the earlier PDF
    and PNGs stay as they were.

    This process's pages are written by two processes, each taking the next page not yet
    taken into a PDF of its own and rasterising its pages with PDFium (pypdfium2); PDFium
    then moves every part's pages into one PDF, in page order. Written one after the other by
    this process, the pages were a quarter of a quick report; matplotlib drawing every page a
    second time for the PNGs took 4.9 s of CPU against PDFium's 1.3 s, and a PNG now shows
    its page exactly."""

    def __init__(self, out: Path, fig_dir: Path, titles: list[str]) -> None:
        self.out, self.fig_dir, self.titles = Path(out), Path(fig_dir), list(titles)
        self.pngs = [self.fig_dir / png_name(k, t) for k, t in enumerate(self.titles)]
        self._stack = None

    def __enter__(self) -> ReportPages:
        import contextlib
        import tempfile

        with contextlib.ExitStack() as stack:
            # the PNGs are a set with the PDF: written into a temporary directory and moved in
            # place only after the PDF is, so an interrupted run leaves the earlier PDF with
            # its own PNGs
            self.staging = stack.enter_context(png_set(self.fig_dir))
            self.tmp = stack.enter_context(atomic_path(self.out, param="out"))
            self.parts = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="yawtune-pages-")))
            self._stack = stack.pop_all()
        return self

    def __exit__(self, *exc) -> bool | None:
        return self._stack.__exit__(*exc)

    def _staged(self, k: int) -> Path:
        return self.staging / self.pngs[k].name

    def start_part(self, first: int, build: Callable[[], list], what: str) -> ForkedCall:
        """Pages ``first``, ``first + 1``, … built by ``build()`` (a list of figures) and
        written, PDF and PNGs, by a forked process (:class:`ForkedCall`, ``what`` in its
        errors), started now; give the call to :meth:`finish`."""
        return ForkedCall(what, self._write_built, first, build)

    def _check_titles(self, figs: dict) -> None:
        for k, f in figs.items():
            if k >= len(self.titles) or page_title(f) != self.titles[k]:
                expected = self.titles[k] if k < len(self.titles) else "no such page"
                raise ValueError(f"page {k} is {page_title(f)!r}, the report expects {expected!r}")

    def _write_built(self, first: int, build: Callable[[], list]) -> tuple[Path, list[int]]:
        figs = dict(enumerate(build(), start=first))
        self._check_titles(figs)
        path = self.parts / f"part{first}.pdf"
        pages = list(figs)
        return path, _write_part(figs, pages, _LocalCounter(), path, None, {k: self._staged(k) for k in pages})

    def finish(self, own: dict, parts: list[ForkedCall], on_page: Callable[[int], None] | None = None
               ) -> tuple[list[Path], list[str]]:
        """Write the pages ``own`` ({page number: figure}, closed once written), wait for the
        forked ``parts``, and put the PDF together in page order. Returns (the PNG paths, the
        page titles)."""
        import matplotlib.pyplot as plt

        order = sorted(own)
        self._check_titles(own)
        if not order:
            raise ValueError("a report has at least one page of its own (the title page)")
        metadata = {"Title": "yawtune evaluation report", "Author": "yawtune",
                    "Creator": f"yawtune {__version__} (matplotlib, PDFium)",
                    "CreationDate": _dt.datetime.now(_dt.UTC)}
        try:
            taken = _page_counter()
            here, there = self.parts / "here.pdf", self.parts / "there.pdf"
            pngs = {k: self._staged(k) for k in order}
            mine_first = take_next(order, taken)  # this one's part is never empty (it holds the metadata)
            with ForkedCall(f"writing the pages of {self.out}", _write_part, own, order, taken, there, None,
                            pngs) as other:
                _write_part(own, order, taken, here, metadata, pngs, first=mine_first, on_page=on_page)
                theirs = other.result()
        finally:
            for f in own.values():
                plt.close(f)
        others = [(there, theirs)] + [call.result() for call in parts]
        _merge(here, others, self.tmp)
        return self.pngs, self.titles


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


def _write_part(figs: dict, order: list[int], taken, path: Path, metadata: dict | None, pngs: dict,
                *, first: int | None = None, on_page: Callable[[int], None] | None = None) -> list[int]:
    """The pages of ``order`` this process takes (``first``, then the next not yet taken,
    until none is left) from ``figs`` ({page number: figure}) into the PDF ``path``, then each
    as its PNG ``pngs[k]``. Returns their page numbers, in the order written."""
    from matplotlib.backends.backend_pdf import PdfPages

    mine: list[int] = []
    k = first if first is not None else take_next(order, taken)
    if k is None:
        return mine
    with PdfPages(path, metadata=metadata) as pdf:
        while k is not None:
            pdf.savefig(figs[k])
            mine.append(k)
            k = take_next(order, taken)
            if on_page:  # pages taken by both processes, less the one each is writing now
                on_page(max(len(mine), min(taken.value, len(order)) - 2))
    rasterise_pages(path, [pngs[k] for k in mine], dpi=PNG_DPI)
    return mine


def _merge(here: Path, others: list[tuple[Path, list[int]]], out: Path) -> None:
    """The pages of every other part (its PDF and its page numbers, in its order) moved into
    ``here`` at their places, saved as ``out``."""
    import ctypes

    import pypdfium2
    import pypdfium2.raw as pdfium_c

    doc = pypdfium2.PdfDocument(here)
    opened = []
    try:
        # page number of each page of doc, in doc's order: here's own pages come first, in order
        placed = sorted(set(range(len(doc) + sum(len(p) for _, p in others))) - {k for _, p in others for k in p})
        for path, pages in others:
            if pages:
                src = pypdfium2.PdfDocument(path)
                opened.append(src)
                # a part in one import, not a page at a time: PDFium copies a part's fonts once
                # per import, and page by page every imported page carried its own copy (a
                # quick report embedded 36 fonts instead of 6, 3.8 MB instead of 3.3 MB)
                doc.import_pages(src)
                placed += pages
        for k in range(len(placed)):  # each page to its place, the pages before it already there
            j = placed.index(k)
            if j != k:
                if not pdfium_c.FPDF_MovePages(doc.raw, (ctypes.c_int * 1)(j), 1, k):
                    raise ValueError(f"PDFium could not move page {j} of {here} to {k}")
                placed.insert(k, placed.pop(j))
        doc.save(out)
    finally:
        for src in opened:
            src.close()
        doc.close()


def rasterise_pages(pdf: Path, paths: list[Path], dpi: float) -> None:
    """Page k of the PDF ``pdf`` as the PNG ``paths[k]`` at ``dpi``, with PDFium. Each page
    writer rasterises its own part, so this runs in the process that wrote ``pdf``."""
    import pypdfium2

    doc = pypdfium2.PdfDocument(pdf)
    try:
        for k, path in enumerate(paths):
            page = doc[k]
            try:
                # a PDF unit is 1/72 in; zlib level 1: the same file size as the default 6 here, 20 % sooner
                page.render(scale=dpi / 72.0).to_pil().save(path, format="png", compress_level=1)
            finally:
                page.close()
    finally:
        doc.close()
