"""Progress of the stages that take more than a second (emulating the suite, preparing logs,
compiling, trials, scoring, report stages), for a person watching a terminal or a log.

On a terminal a stage is a rich progress bar. Without one (CI logs, ``nohup``, a pipe) rich
would draw nothing until the end, so a stage writes plain lines instead: the first once it
has run for :attr:`Reporter.first` seconds, then one every :attr:`Reporter.every` seconds,
and a last one when it ends (if it wrote any or took longer than ``first``)::

    emulating the suite: 12/75 (16 %), 1.0 s
    emulating the suite: 61/75 (81 %), 6.0 s
    emulating the suite: 75/75 in 7.1 s

Library code takes a ``progress`` argument (a :class:`Reporter` or None) and wraps each
stage in :func:`stage`; ``stage(None, …)`` costs nothing, so the library stays silent unless
a caller (the CLI) asks for progress.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager


class Stage:
    """One running stage: call :meth:`advance` as its work gets done."""

    def __init__(self, reporter: Reporter | None, label: str, total: int | None,
                 describe: Callable[[], str] | None = None):
        self.reporter = reporter
        self.label = label
        self.total = total
        self.completed = 0
        self.describe = describe  # extra text after the count, e.g. "best rmse 1.415 deg"
        self.started = time.monotonic()
        self._last_line: float | None = None
        self.lines = 0  # plain lines written (no terminal)
        self._bar = None
        self._task = None

    # -- what the work calls ------------------------------------------------------------
    def advance(self, n: int = 1) -> None:
        self.completed += n
        self._show()

    def update(self, completed: int | None = None) -> None:
        if completed is not None:
            self.completed = completed
        self._show()

    # -- rendering ------------------------------------------------------------------------
    def _text(self, final: bool) -> str:
        elapsed = time.monotonic() - self.started
        if self.total:
            count = f"{self.completed}/{self.total}"
            pct = 100 * self.completed / self.total
            count += f" in {elapsed:.1f} s" if final else f" ({pct:.0f} %), {elapsed:.1f} s"
        else:
            count = f"done in {elapsed:.1f} s" if final else f"{elapsed:.1f} s"
        extra = self.describe() if self.describe else ""
        return f"{self.label}: {count}" + (f", {extra}" if extra else "")

    def _show(self, final: bool = False) -> None:
        r = self.reporter
        if r is None:
            return
        if self._bar is not None:
            self._bar.update(self._task, completed=self.completed,
                             extra=(self.describe() if self.describe else ""))
            return
        now = time.monotonic()
        due = (now - self.started >= r.first) if self._last_line is None else (now - self._last_line >= r.every)
        if final:
            due = self.lines > 0 or now - self.started >= r.first
        if due:
            r.write(self._text(final))
            self._last_line = now
            self.lines += 1

    def _start(self, keep: bool) -> None:
        r = self.reporter
        if r is None or not r.terminal:
            return
        from rich.progress import (BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn,
                                   TimeElapsedColumn, TimeRemainingColumn)

        columns = [TextColumn("[bold]{task.description}[/]")]
        if self.total:
            columns += [BarColumn(), MofNCompleteColumn()]
        else:
            columns += [SpinnerColumn()]
        columns += [TextColumn("{task.fields[extra]}"), TimeElapsedColumn()]
        if self.total:
            columns += [TextColumn("eta"), TimeRemainingColumn()]
        self._bar = Progress(*columns, console=r.console, transient=not keep)
        self._task = self._bar.add_task(self.label, total=self.total, completed=self.completed,
                                        extra=(self.describe() if self.describe else ""))
        self._bar.start()

    def _stop(self, failed: bool = False) -> None:
        if self._bar is not None:
            self._bar.update(self._task, completed=self.completed,
                             extra=(self.describe() if self.describe else ""))
            self._bar.stop()
            self._bar = None
        elif not (failed and self.lines == 0):
            # a stage that ends in an error before its first line says nothing: the error is
            # the one line (a slow start would otherwise put "0/100 in 1.2 s" before it)
            self._show(final=True)


#: s between two plain progress lines without a terminal, and before a stage's first one
EVERY = 5.0
FIRST = 1.0


class Reporter:
    """Where stages report: a rich Console (the CLI's stderr console).

    every   seconds between two plain lines when the console is not a terminal (default EVERY)
    first   seconds before a stage writes its first plain line, so quick stages stay
            silent (default FIRST)
    """

    def __init__(self, console, *, every: float | None = None, first: float | None = None):
        self.console = console
        self.every = EVERY if every is None else every
        self.first = FIRST if first is None else first

    @property
    def terminal(self) -> bool:
        return bool(self.console.is_terminal)

    def write(self, line: str) -> None:
        self.console.file.write(line + "\n")
        self.console.file.flush()


@contextmanager
def stage(progress: Reporter | None, label: str, total: int | None = None, *, keep: bool = False,
          describe: Callable[[], str] | None = None) -> Iterator[Stage]:
    """Run a stage of ``total`` steps (None: of unknown length) under ``label``; ``keep``:
    leave the finished bar on the terminal (the trials), else it disappears when done."""
    s = Stage(progress, label, total, describe)
    s._start(keep)
    try:
        yield s
    except BaseException:
        s._stop(failed=True)
        raise
    s._stop()


def start(progress: Reporter | None, label: str, total: int | None = None, *, keep: bool = False,
          describe: Callable[[], str] | None = None) -> Stage:
    """A stage started now and ended by :func:`finish` (for progress that spans callbacks)."""
    s = Stage(progress, label, total, describe)
    s._start(keep)
    return s


def finish(s: Stage) -> None:
    s._stop()
