"""One call run in a forked process while the report goes on: the pages' PNGs beside the
PDF, the peer filters' scores beside the study. The child has the parent's memory (its
emulated logs, its figures) without pickling it; only the call's result comes back."""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable

from ..errors import YawtuneError


def can_fork() -> bool:
    """Whether a second core and fork are there (else a call runs in this process)."""
    from ..emulator.many import default_processes

    return default_processes() > 1 and "fork" in multiprocessing.get_all_start_methods()


class ForkedCall:
    """``fn(*args)`` in a forked process, started now; :meth:`result` waits for its value
    (an exception raised there is raised here as a one-line :class:`YawtuneError` naming
    ``what``). Where :func:`can_fork` is false the call runs in :meth:`result`. Leave it
    through :meth:`stop` (a ``finally``): a child whose result is not wanted is ended."""

    def __init__(self, what: str, fn: Callable, *args) -> None:
        self.what, self.fn, self.args = what, fn, args
        self.proc = self.pipe = None
        if can_fork():
            from ..signals import starting_children

            ctx = multiprocessing.get_context("fork")
            self.pipe, child = ctx.Pipe(duplex=False)
            self.proc = ctx.Process(target=_child, args=(fn, args, child), daemon=True)
            try:
                starting_children([self.proc])
            except KeyboardInterrupt:
                self.stop()
                raise
            finally:
                child.close()

    def result(self):
        if self.proc is None:
            return self.fn(*self.args)
        try:
            ok, value = self.pipe.recv()
        except EOFError:
            self.proc.join(timeout=5)
            raise YawtuneError(f"{self.what}: the process running it ended (status {self.proc.exitcode}; "
                               "out of memory?)") from None
        if not ok:
            raise YawtuneError(f"{self.what}: {value}")
        return value

    def stop(self) -> None:
        from ..signals import end_children

        if self.proc is None:
            return
        # one that has sent its result is ending; after an interrupt or an error here its
        # result is not wanted, and it is ended before the files it writes are removed
        end_children([self.proc], grace=0.2)
        self.pipe.close()

    def __enter__(self) -> ForkedCall:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def _child(fn: Callable, args: tuple, pipe) -> None:
    from ..signals import worker_stop_request

    worker_stop_request()  # Ctrl-C reaches the parent too, which ends this process
    try:
        value = fn(*args)
    except Exception as exc:  # noqa: BLE001 - sent to the parent, which raises it as one line
        pipe.send((False, f"{type(exc).__name__}: {exc}"))
    else:
        pipe.send((True, value))
