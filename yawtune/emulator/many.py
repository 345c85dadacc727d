"""Many emulated logs at once: one process per core (this one and forked ones), each
emulating its share.

A log is a pure function of its :class:`EmulationSpec` (the same seed gives the same log, bit
for bit, in any process), so the logs a report or a tuning suite needs can be emulated side
by side and handed back: a 300 s log takes about 0.15 s to emulate and 5 MB to send, so
the pipe costs a few per cent of the work it saves.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import queue as _queue
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from ..errors import YawtuneError
from ..signals import StopRequest, end_children, held_signals, starting_children, worker_stop_request


@dataclass(frozen=True)
class EmulationSpec:
    """What one emulated log depends on: the arguments of
    :func:`~yawtune.emulator.engine.emulate` (duration in s, None for the scenario's own)."""

    scenario: str
    seed: int
    duration: float | None = None
    control_yaw: str | None = "scenario"

    def expected_seconds(self) -> float:
        """The log's length in s (what its emulation's time grows with)."""
        from .scenarios import get_scenario

        return self.duration if self.duration is not None else get_scenario(self.scenario).duration

    def emulate(self):
        from .engine import emulate

        return emulate(self.scenario, seed=self.seed, duration=self.duration, control_yaw=self.control_yaw)


def default_processes() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def emulate_many(specs: Sequence[EmulationSpec], *, processes: int | None = None,
                 on_log: Callable[[int], None] | None = None, meanwhile: Callable[[], None] | None = None) -> list:
    """The logs of ``specs``, in their order, emulated by up to ``processes`` processes:
    this one and ``processes − 1`` forked ones (default: one per core; all in this process
    where there is one core, one spec, or no fork). ``on_log(k)`` is told after each log
    (k of len(specs) done). ``meanwhile()`` is called in this process once the workers are
    started, before it takes its first log (so that work the workers do not need, such as
    imports, runs beside them; the logs are shared out as they are taken, so this one then
    emulates fewer).

    An error in a worker is raised here as it was raised there; Ctrl-C or SIGTERM ends the
    workers and raises ``KeyboardInterrupt`` here."""
    specs = list(specs)
    processes = default_processes() if processes is None else processes
    processes = max(1, min(processes, len(specs)))
    if processes == 1 or "fork" not in multiprocessing.get_all_start_methods():
        if meanwhile:
            meanwhile()
        logs = []
        for k, spec in enumerate(specs):
            logs.append(spec.emulate())
            if on_log:
                on_log(k + 1)
        return logs
    _load_kernels(specs)
    ctx = multiprocessing.get_context("fork")
    results = ctx.Queue()
    # Each process takes the next log from one list, longest first, so that they end
    # together whatever the logs cost. This one takes its part too: it would only wait
    # otherwise, and its logs need no pickling through the pipe.
    order = sorted(range(len(specs)), key=lambda i: -specs[i].expected_seconds())
    taken = ctx.Value("l", 0)
    procs = [ctx.Process(target=_worker, args=(specs, order, taken, results), daemon=True)
             for _ in range(processes - 1)]
    logs: list = [None] * len(specs)
    done = [0]

    def got(i: int, log) -> None:
        logs[i] = log
        done[0] += 1
        if on_log:
            on_log(done[0])

    try:
        starting_children(procs)
        # A signal here only sets the request, checked between logs and reads (raised inside
        # a read it could cut a message in half), and raises when the block ends.
        with held_signals() as stop:
            if meanwhile:
                meanwhile()
            while not stop.requested and (i := take_next(order, taken)) is not None:
                got(i, specs[i].emulate())
                _collect(results, procs, got, stop, wait=False)
            while done[0] < len(specs) and not stop.requested:
                _collect(results, procs, got, stop, wait=True)
    finally:
        end_children(procs)  # their logs are not wanted after an error or an interrupt
        results.close()
    return logs


def _load_kernels(specs: list[EmulationSpec]) -> None:
    # One second of each kind of log, here, before the fork: the first emulation in a
    # process sets up numba (its typing tables, the kernels from its cache: about 1 s), and
    # forked processes inherit what this one has loaded instead of each loading it again.
    # A kind is a vehicle and its yaw control (the code paths a log takes), not a scenario:
    # the report's 18 scenario kinds load nothing after the first, and each took 20 ms
    # with the second core idle.
    from . import get_scenario
    from .engine import controlled_yaw

    kinds = {}
    for sp in specs:
        with contextlib.suppress(Exception):  # a bad spec fails where its own log is emulated
            sc = get_scenario(sp.scenario)
            kinds.setdefault((sc.vehicle, controlled_yaw(sc, sp.control_yaw)), sp)
    for sp in kinds.values():
        with contextlib.suppress(Exception):
            EmulationSpec(sp.scenario, 0, 1.0, sp.control_yaw).emulate()


def take_next(order: list, taken):
    """The next item of ``order`` not yet taken by any of the processes sharing the counter
    ``taken`` (a ``multiprocessing.Value``, or anything with ``value`` and ``get_lock()``);
    None when all are taken. The emulation's processes take logs so, the report's page
    writers pages."""
    with taken.get_lock():
        k = taken.value
        taken.value = k + 1
    return order[k] if k < len(order) else None


def _worker(specs: list[EmulationSpec], order: list[int], taken, results) -> None:
    # a signal only sets a request nobody reads: the parent ends the workers on Ctrl-C, and a
    # KeyboardInterrupt here would print a traceback from a process nobody waits for
    worker_stop_request()
    while (i := take_next(order, taken)) is not None:
        spec = specs[i]
        try:
            results.put((i, spec.emulate(), None))
        except Exception as exc:  # noqa: BLE001 - raised again in the parent
            with contextlib.suppress(Exception):
                results.put((i, None, exc))
                return
            results.put((i, None, YawtuneError(f"emulating {spec.scenario} seed {spec.seed} failed: "
                                               f"{type(exc).__name__}: {exc}")))
            return


def _collect(results, procs: list, got: Callable, stop: StopRequest, *, wait: bool) -> None:
    """Hands each log the workers have sent to ``got(i, log)``: those there now
    (``wait=False``), or at least one, waiting for it (``wait=True``)."""
    while not stop.requested:
        try:
            i, log, error = results.get(timeout=0.1) if wait else results.get_nowait()
        except _queue.Empty:
            if not wait:
                return
            # a worker gone with an error status has logs it never sent (a worker that sent
            # all its logs exits 0); all gone and nothing left to read: some were lost too
            status = next((p.exitcode for p in procs if p.exitcode), None)
            if status is not None or (not any(p.is_alive() for p in procs) and results.empty()):
                raise YawtuneError(f"an emulation process ended (status {status or 0}) before its logs were "
                                   "done (out of memory?)") from None
            continue
        if error is not None:
            raise error
        got(i, log)
        if wait:
            return
