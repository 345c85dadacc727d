"""The trials' progress bar with the best score so far."""

from __future__ import annotations

import math

from .objective import OBJECTIVE_UNITS
from .progress import Reporter, finish, start


class _Progress:
    """The trials' progress with the best score so far (or the Pareto front size): a rich
    bar on a terminal, a plain line every few seconds without one (:mod:`.progress`).
    ``console`` is a rich Console, a :class:`~.progress.Reporter`, or None (silent)."""

    def __init__(self, console, total: int, done: int, best: list[float] | None, objective: str,
                 n_objectives: int):
        self.best = best
        self.objective = objective
        self.n_objectives = n_objectives
        self.front: list[list[float]] = []  # Pareto front of this run's trials (two objectives)
        self.completed = 0  # trials finished by this process and its workers
        self.stage = None
        if console is None:
            return
        reporter = console if isinstance(console, Reporter) else Reporter(console)
        self.stage = start(reporter, "optimise", max(total, done), keep=True, describe=self._label)
        self.stage.update(done)

    def _label(self) -> str:
        if self.best is None:
            return "best: –"
        if self.n_objectives == 1:
            return f"best {self.objective} {self.best[0]:.4g} {OBJECTIVE_UNITS[self.objective]}"
        return f"best {self.objective} {self.best[0]:.4g} (front of {len(self.front) or '–'} this run)"

    def update(self, state: str, values: list[float] | None) -> None:
        if state == "COMPLETE":
            self.completed += 1
        if state == "COMPLETE" and values is not None and all(math.isfinite(v) for v in values):
            if self.n_objectives > 1 and not any(_dominates(f, values) or f == values for f in self.front):
                self.front = [f for f in self.front if not _dominates(values, f)] + [values]
            if self.best is None or values[0] < self.best[0]:
                self.best = values
            if self.stage is not None:
                self.stage.advance()

    def stop(self) -> None:
        if self.stage is not None:
            finish(self.stage)
            self.stage = None


def _dominates(a: list[float], b: list[float]) -> bool:
    """``a`` is no worse than ``b`` in every objective and better in one (minimising)."""
    return all(x <= y for x, y in zip(a, b, strict=True)) and any(x < y for x, y in zip(a, b, strict=True))
