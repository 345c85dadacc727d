"""The PDF evaluation report (design §11): ``build_report(out, …)``.

Pages, in order: title; summary table; one page per reproduced thesis figure (Abb. 8,
12/13, 15/16, 17/18 analogues, 30–35, 37–42, 44, 45/46); the two errata; the variants
beyond the thesis (design §10, tuned and held out); the optimisation; the BROAD section
(only with ``broad``); a page per user log.

Every number comes from emulated scenarios (seeds ``seed … seed+n−1``) replayed with
the one filter implementation; a summary cell is the mean ± standard deviation of
|drift| against the emulator's truth over those n seeds (design §7: ``drift``, error at
the end of the log minus the error at the first scored sample). The PDF is written to a
temporary file next to ``out`` and renamed, so an interrupted run leaves an earlier
report intact. Every figure is also written as PNG to ``figures/`` beside the PDF, or to
``NAME.figures/`` when ``figures/`` holds the PNGs of another report in the same directory
(:func:`figures_dir`)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import YawtuneError
from .evaluation import STUDY_TRAIN_SEEDS, Evaluation, given_set, peer_filters, run_optimisation
from .pages import (BROAD_TITLE, ERRATA_TITLE, FIGURE_TITLES, OPT_TITLE, SUMMARY_SCENARIOS, SUMMARY_TITLE,
                    VARIANTS_TITLE, page_titles)
from .forked import ForkedCall
from .pdf import ReportPages, use_report_settings


# thesis figure pages (the last ones: Abb. 41/42, 44, 45/46) built in this process, where
# it would wait for the peers' scores; the forked process builds the rest. Measured on the
# quick report's build, 7 alternating rounds: median 14.1 s with 3 here, 14.8 s with none
# (5 and 7, 3 rounds: 15.3 and 15.7 s against 14.2 s for 3).
FIGURES_HERE = 3


@dataclass
class ReportResult:
    """What :func:`build_report` wrote: the PDF, its PNGs, page titles, seconds spent."""

    pdf: Path
    figures: list[Path] = field(default_factory=list)
    pages: list[str] = field(default_factory=list)
    seeds: tuple[int, ...] = ()
    elapsed_s: float = 0.0
    notes: list[str] = field(default_factory=list)
    #: wall seconds per stage, in the order first run: emulating, optimisation, errata,
    #: figures (the last three thesis figure pages; a forked process builds the others
    #: meanwhile, and waiting for them counts in writing), optimisation page, (BROAD), (user
    #: logs), summary table (its own cells, then, after the variants page, waiting for the
    #: peers' scores and the page), variants, writing
    stage_seconds: dict[str, float] = field(default_factory=dict)
    #: CPU seconds (user + system) per stage, of this process and of the processes it forked
    #: for the stage (the emulation's, the peers', the pages'): more than the wall seconds
    #: where both cores worked
    stage_cpu_seconds: dict[str, float] = field(default_factory=dict)
    #: what the user should know about the inputs (e.g. a BROAD trial without movement samples)
    warnings: list[str] = field(default_factory=list)


class ReportProgress:
    """The report's stages as they run: the wall seconds of each (``seconds``), and the
    fraction of the whole told to ``progress(stage, fraction)``, never less than the one
    told before it (a later stage that guesses lower is held at the last fraction)."""

    def __init__(self, progress: Callable[[str, float], None] | None = None) -> None:
        self.progress = progress
        self.seconds: dict[str, float] = {}
        self.cpu_seconds: dict[str, float] = {}
        self.fraction = 0.0
        self._stage: str | None = None
        self._told: str | None = None  # the last stage told to progress
        self._since = time.perf_counter()
        self._cpu_since = _cpu_seconds()

    def step(self, stage: str | None, fraction: float) -> None:
        """Stage ``stage`` (None: the end) is at ``fraction`` of the whole."""
        if stage != self._stage:  # a new stage: the one before it ends now
            now, cpu = time.perf_counter(), _cpu_seconds()
            if self._stage is not None:
                self.seconds[self._stage] = self.seconds.get(self._stage, 0.0) + now - self._since
                self.cpu_seconds[self._stage] = self.cpu_seconds.get(self._stage, 0.0) + cpu - self._cpu_since
            self._stage, self._since, self._cpu_since = stage, now, cpu
        told = self.fraction
        self.fraction = max(self.fraction, fraction)
        if self.progress and stage is not None:
            self.progress(stage, self.fraction)
            self._told = stage
        elif self.progress and self.fraction > told and self._told is not None:
            # the end (the last page written at 96 %): the bar ends full, under the last stage's name
            self.progress(self._told, self.fraction)


def _cpu_seconds() -> float:
    """User + system seconds of this process and of its children that have ended."""
    import resource

    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


#: the file in ``figures/`` that names the PDF whose PNGs it holds
FIGURES_OWNER = ".report"


def figures_dir(out: Path) -> Path:
    """Where the PNGs of the report ``out`` go: ``figures/`` beside it, unless that holds the
    PNGs of another report that is still there (two PDFs in one directory), whose figures
    would be replaced: then ``NAME.figures/`` (``q.pdf`` → ``q.figures/``). ``figures/``
    names its report in :data:`FIGURES_OWNER`; one without it (an earlier version's) is
    taken as this report's."""
    shared = out.parent / "figures"
    try:
        owner = (shared / FIGURES_OWNER).read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError):
        return shared
    if owner in ("", out.name) or "/" in owner or not (out.parent / owner).is_file():
        return shared
    return out.parent / f"{out.stem}.figures"


def build_report(out: str | Path = "reports/evaluation.pdf", *, study: str | None = None,
                 params: str | Path | None = None, logs=(), broad: str | Path | None = None, seed: int = 1,
                 quick: bool = False, progress=None, storage: str | None = None) -> ReportResult:
    """Write the evaluation PDF to ``out`` (atomically) and its figures as PNG to
    :func:`figures_dir` (``<out dir>/figures/``, or ``<out dir>/NAME.figures/``).

    study / params  the optimised set: a study name (in ``storage``, as ``optimise
                    --storage``: default reports/yawtune.db) or a TOML file;
                    neither: a short optimisation is run here (the title page says so)
    logs            user log files: a replay page each
    broad           BROAD data directory: adds the BROAD page (yawtune.benchmark); without
                    it the page is left out and the title page says why
    seed            first seed; the report uses seeds seed … seed+4 (quick: seed, seed+1)
    progress        callable(stage: str, fraction: float) or None
    """
    t0 = time.perf_counter()
    if study is not None and params is not None:
        raise YawtuneError("give either {study} or {params}, not both", param="study", also=("params",))
    from ..tuning.samplers import check_seed

    check_seed(seed)  # it seeds the report's own study too
    out = Path(out)
    if out.suffix.lower() != ".pdf":
        raise YawtuneError("give a .pdf file name", param="out", value=out)
    if out.is_dir():
        raise YawtuneError("is a directory; give a .pdf file name", param="out", value=out)
    logs = [Path(p) for p in logs]
    for p in logs:
        if not p.is_file():
            raise YawtuneError("no such file" if not p.exists() else "is not a regular file (the report reads each "
                               "log twice, which a pipe cannot give): save it to a file", param="logs", value=p)
    from ..fileio import check_outputs, check_writable, duplicate_of
    from ..tuning import check_storage, storage_file

    for k, p in enumerate(logs):  # a log twice would be two identical pages
        how = next((h for o in logs[:k] if (h := duplicate_of(p, o))), None)
        if how is not None:
            raise YawtuneError(f"is given twice ({how}); each log gets one page: give it once", param="logs", value=p)
    check_outputs({"out": out}, [*logs, params], storages={"storage": storage_file(storage) if study else None})
    if study is not None:
        check_storage(storage, create=False)  # read only, and before the work
    broad_note = "not included: no BROAD directory given (--broad DIR adds it)."
    if broad is not None:
        from ..benchmark import broad_trials

        trials = broad_trials(broad)  # a missing or empty directory is a one-line error before the work
        broad_note = f"{len(trials)} trials of {broad}, scored with the benchmark's metric (its own page)."
    broad_prepared = check_inputs(logs, trials if broad is not None else [])
    # the study (its storage, a finished trial) or the TOML (its ranges) now, not after the
    # emulation's seconds
    given = given_set(study=study, params=params, storage=storage)
    fig_dir = figures_dir(out)
    check_writable(fig_dir / "00_title.png", param="out")  # the PNGs beside the PDF, before the work too
    n_seeds = 2 if quick else 5
    seeds = tuple(range(seed, seed + n_seeds))

    stages = ReportProgress(progress)
    warnings: list[str] = []
    step = stages.step
    ev = Evaluation(seeds, None)
    specs = report_specs(seeds, quick, short_study=study is None and params is None)
    step("emulating", 0.0)
    ev.emulate_all(specs, lambda k: step("emulating", 0.2 * k / len(specs)), meanwhile=_import_for_the_forks)
    use_report_settings()
    # the page builders (and matplotlib): imported beside the emulation, looked up here
    from .pages.broad import broad_page
    from .pages.errata import errata_page
    from .pages.logs import log_page
    from .pages.optimisation import optimisation_page
    from .pages.summary import summary_cells, summary_page
    from .pages.thesis_figures import figure_pages
    from .pages.title import title_page
    from .pages.variants import variant_rows, variants_page

    titles = page_titles(logs=logs, broad=broad is not None)
    first_figure = titles.index(FIGURE_TITLES[0])
    forked_figures = range(len(FIGURE_TITLES) - FIGURES_HERE)
    # Forked processes work beside this one on what needs only the emulated logs: the
    # peers' summary cells (imufusion runs in Python per sample), the variants page's
    # studies, and most thesis figure pages, built and written there (PDF part and PNGs);
    # this one runs the report's study and the other pages meanwhile.
    with (ReportPages(out, fig_dir, titles) as pages,
          ev.start_scoring([(sc, s, name) for name in peer_filters() for sc in SUMMARY_SCENARIOS
                            for s in seeds]) as peers,
          ForkedCall("the variants page's studies", variant_rows, ev, seed, quick) as variants,
          pages.start_part(first_figure, lambda: figure_pages(ev, seed, only=forked_figures),
                           "the thesis figure pages") as figures):
        step("optimisation", 0.2)
        opt = given if given is not None else run_optimisation(
            study=None, params=None, seed=seed, quick=quick, heldout_seeds=seeds, logs=ev)
        ev.optimised, ev.train_seeds = opt.params, tuple(opt.train_seeds)
        own = {0: title_page(seeds, opt, broad_note, quick, logs)}
        step("errata", 0.3)
        own[titles.index(ERRATA_TITLE)] = errata_page(ev, seed)
        step("figures", 0.31)
        # the last figure pages here, where this process would otherwise wait for the peers'
        # scores, so that the forked one is not alone at the end with its pages
        here = range(len(forked_figures), len(FIGURE_TITLES))
        for k, fig in zip(here, figure_pages(ev, seed, only=here), strict=True):
            own[first_figure + k] = fig
        # the pages that need no forked process's result first, then the variants page,
        # and the summary table last: the peers' process (imufusion runs per sample in
        # Python) is the last of the forked ones to end in the quick report, the variants'
        # in the default one (its 13 studies); the summary's own cells come before both
        step("optimisation page", 0.34)
        own[titles.index(OPT_TITLE)] = optimisation_page(opt, ev)
        if broad is not None:
            step("BROAD", 0.36)
            own[titles.index(BROAD_TITLE)] = broad_page(
                broad, opt, lambda k, n, _trial: step("BROAD", 0.36 + 0.04 * k / n),
                trials_per_fold=16 if quick else 60, seed=seed, prepared=broad_prepared, warnings=warnings)
        for k, p in enumerate(logs, start=len(titles) - len(logs)):
            step("user logs", 0.4)
            own[k] = log_page(p, warnings)
        step("summary table", 0.4)
        done = [0]

        def tick():
            done[0] += 1
            step("summary table", 0.4 + 0.35 * done[0] / len(SUMMARY_SCENARIOS))

        cells = summary_cells(ev, tick)
        step("variants", 0.75)
        own[titles.index(VARIANTS_TITLE)] = variants_page(variants.result(), seeds, seed, quick)
        step("summary table", 0.8)
        ev.take_scores(peers)
        own[titles.index(SUMMARY_TITLE)] = summary_page(ev, cells)
        step("writing", 0.85)
        n_own = len(own)
        pngs, titles = pages.finish(own, [figures], lambda k: step("writing", 0.85 + 0.15 * k / n_own))
    if fig_dir.name == "figures":
        from ..fileio import write_atomic

        write_atomic(fig_dir / FIGURES_OWNER, out.name + "\n", param="out")
    step(None, 1.0)
    return ReportResult(out, pngs, titles, seeds, time.perf_counter() - t0, [broad_note, opt.source],
                        stages.seconds, stages.cpu_seconds, warnings)


def _import_for_the_forks() -> None:
    # Called beside the emulation's workers. Imported before the emulation, matplotlib and
    # the page builders (0.7 s) held the second core idle; and the processes forked after
    # the emulation inherit these modules: imported in each, matplotlib's PDF backend (with
    # fontTools) and PDFium took about 0.4 s in each of the three page writers, optuna
    # 0.5 s in the variants' process and again here, and the peers' libraries delay the
    # peers' scores, which the summary table waits for.
    import contextlib

    use_report_settings()
    import matplotlib.backends.backend_pdf  # noqa: F401
    import pypdfium2  # noqa: F401

    from ..tuning import load_optuna

    load_optuna()

    from .pages import broad, errata, logs, optimisation, summary, thesis_figures, title, variants  # noqa: F401

    for peer_library in ("vqf", "imufusion", "ahrs.filters"):
        with contextlib.suppress(ImportError):  # a peer without its library is left out of its cells
            __import__(peer_library)


def report_specs(seeds: tuple[int, ...], quick: bool, short_study: bool) -> list:
    """Every emulated log the report's pages and studies use (:class:`EmulationSpec` s), so
    that they are emulated side by side before the first page: the summary's scenarios on
    the report's seeds, the suite's on the training seeds of the report's study and of the
    variants page (the summary's 'optimised train' column too, for a study run here), and
    the flight under unfiltered yaw control for the flight page."""
    from ..emulator.many import EmulationSpec
    from ..tuning import THESIS_SUITE

    train = STUDY_TRAIN_SEEDS[quick]
    specs = [EmulationSpec(sc, s) for s in seeds for sc in SUMMARY_SCENARIOS]
    specs += [EmulationSpec(sc, s) for s in train for sc in (SUMMARY_SCENARIOS if short_study
                                                              else THESIS_SUITE.scenarios)]
    specs += [EmulationSpec("flight", s, control_yaw="unfiltered") for s in seeds]
    return specs


def check_inputs(logs: list[Path], trials: list[Path]) -> dict:
    """Read every ``--logs`` file and ``--broad`` trial now: a bad one is refused before the
    emulation (it was found only at its page, after ~15 s of work). Returns {trial path:
    PreparedLog}: the BROAD page scores these, so a trial is loaded once."""
    if not logs and not trials:
        return {}  # nothing to read: pandas (0.4 s) is imported beside the emulation instead
    from ..benchmark import prepare_trials
    from ..io import load_log

    for p in logs:
        load_log(p)
    return prepare_trials(trials)
