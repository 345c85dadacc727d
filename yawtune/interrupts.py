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
import sys
import threading

_LOCK_EVENT = "numba:compiler_lock"
_pending = False  # an interrupt that came during a compile, raised when the compile ends
_listening = False


def _compiling() -> bool:
    """Whether the calling thread holds numba's compiler lock. Signal handlers run in the
    main thread, so only the main thread's compiles matter. Until numba is imported there
    is no compile (numba is imported only by the commands that run kernels: `--help`
    and completion stay fast)."""
    lock = sys.modules.get("numba.core.compiler_lock")
    return lock is not None and lock.global_compiler_lock.is_locked()


def _listen() -> None:
    """Register, once, the listener that raises the deferred interrupt when the outermost
    compiler-lock hold has ended (numba emits the event's end after each release: the lock
    is then no longer held unless an outer hold goes on)."""
    global _listening
    if _listening:
        return
    event = sys.modules["numba.core.event"]  # loaded with the lock; no import inside a signal handler

    class _CompileEnd(event.Listener):
        def on_start(self, ev) -> None:
            pass

        def on_end(self, ev) -> None:
            global _pending
            if _pending and threading.current_thread() is threading.main_thread() and not _compiling():
                _pending = False
                raise KeyboardInterrupt

    event.register(_LOCK_EVENT, _CompileEnd())
    _listening = True


def interrupt() -> None:
    """Raise ``KeyboardInterrupt`` now, or at the end of the compile in progress."""
    global _pending
    if _compiling():
        _listen()
        _pending = True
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
