"""Ctrl-C and SIGTERM that never land inside numba's compiler.

Numba compiles (or loads from its cache) a kernel on its first call, and LLVM calls back
into Python from C while it does (the object cache's notify and get-object callbacks). A
``KeyboardInterrupt`` raised by a signal handler inside such a callback cannot travel
through the C frames: Python prints "Exception ignored on calling ctypes callback
function" and goes on, so the interrupt is lost, or the compile is left without its
object code and a later call fails with a traceback ("no compiled object yet"). Both were
seen when a first run of ``yawtune optimise`` was interrupted while it emulated the suite.

:func:`interrupt` is what the handlers call instead of raising: outside a compile it
raises ``KeyboardInterrupt`` at once; inside one it notes the interrupt, and the
interrupt is raised when the compile ends (the compiler lock released, numba's
``numba:compiler_lock`` event), in Python code that can unwind. A compile takes well
under a second from the cache and a few seconds at most from scratch.

:func:`handled` is the other half, for the exit status: CPython (3.11 to 3.13, measured)
marks a ``KeyboardInterrupt`` that passed through ``exec()`` as unhandled even when it
was caught, and at exit then kills the process with SIGINT instead of exiting with the
status the program chose (a Ctrl-C during a lazy import of scipy or a dataclass
definition is enough; seen as ``-2`` instead of 130 in the reliability tests).
"""

from __future__ import annotations

import contextlib
import signal
import threading

from numba.core import event

_LOCK_EVENT = "numba:compiler_lock"


class _CompileGuard(event.Listener):
    """Counts the main thread's compiler-lock holds in progress (signal handlers run in
    the main thread, so only its compiles matter) and raises a deferred interrupt when
    the outermost one ends."""

    def __init__(self) -> None:
        self.depth = 0
        self.pending = False

    def on_start(self, ev) -> None:
        if threading.current_thread() is threading.main_thread():
            self.depth += 1

    def on_end(self, ev) -> None:
        if threading.current_thread() is not threading.main_thread():
            return
        self.depth = max(0, self.depth - 1)  # (0: imported while a hold was running)
        if self.depth == 0 and self.pending:
            self.pending = False
            raise KeyboardInterrupt

    def compiling(self) -> bool:
        return self.depth > 0


# registered once, on import: a listener costs a call per compiler-lock hold, and every
# handler that calls interrupt() must know about a compile from its start
_GUARD = _CompileGuard()
event.register(_LOCK_EVENT, _GUARD)


def interrupt() -> None:
    """Raise ``KeyboardInterrupt`` now, or at the end of the compile in progress."""
    if _GUARD.compiling():
        _GUARD.pending = True
        return
    raise KeyboardInterrupt


def handled() -> None:
    """Clear the interpreter's unhandled-interrupt mark (see the module docstring), so
    that ``sys.exit(status)`` after a caught interrupt exits with ``status``. Every
    top-level evaluation clears the mark when it starts, and an empty one is the only
    public way to reach it."""
    exec("pass")


def _sigint(signum, frame) -> None:
    interrupt()


@contextlib.contextmanager
def ctrl_c_after_compiles():
    """Inside the block, SIGINT raises through :func:`interrupt` (Python's own handler
    raises at once, wherever the main thread is); the previous handler is back after
    it. Only the main thread can set handlers: elsewhere the block runs unchanged."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, _sigint)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
