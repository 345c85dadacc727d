"""Signals: Ctrl-C and SIGTERM that never land inside numba's compiler, and the stop
request of the trial loop. The one module that sets signal handlers.

:func:`handling_signals` is the one way a handler is set for a block (and the old one put
back; outside the main thread, where Python cannot set handlers, the block runs as it is).
The CLI runs every command inside :func:`ctrl_c_after_compiles`, where SIGTERM is handled
as SIGINT is (a library caller gets the same for a long stage through
:func:`sigterm_as_interrupt`); the trial loop runs inside :func:`stop_on_signals`, whose
:class:`StopRequest` it asks after every batch.

Forked processes (the optimiser's workers, the emulation's, the report's page writers)
follow one rule, :func:`starting_children` and :func:`end_children`: a signal that comes
while they are started is held until every fork is done (raised inside a fork, in
logging's at-fork handler, it left logging's lock held and the next log line hanging);
each child calls :func:`worker_stop_request` once, so a signal only asks it to stop and
never raises a traceback in a process nobody waits for; and the parent ends every child
it started, whatever ended its block (an error, SIGINT, SIGTERM), with signals ignored
meanwhile, before its temporary files are removed (docs/optimise.md, "Signals").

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


def _raise_interrupt(signum, frame) -> None:
    interrupt()  # KeyboardInterrupt, after the numba compile in progress if there is one


@contextlib.contextmanager
def handling_signals(handler, signals=(signal.SIGINT, signal.SIGTERM)):
    """``signals`` go to ``handler`` inside the block, the previous handlers are back after
    it (outside the main thread, where Python cannot set handlers, they are left as they
    are)."""
    try:
        previous = {s: signal.signal(s, handler) for s in signals}
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        for s, old in previous.items():
            signal.signal(s, old)


def ctrl_c_after_compiles():
    """Inside the block, SIGINT and SIGTERM raise ``KeyboardInterrupt`` through
    :func:`interrupt` (Python's own SIGINT handler raises at once, wherever the main thread
    is; its SIGTERM default ends the process without a word and without removing a
    temporary file or ending a forked child)."""
    return handling_signals(_raise_interrupt)


def sigterm_as_interrupt():
    """SIGTERM (``kill``, a scheduler ending the job) handled like Ctrl-C inside the block
    (through :func:`interrupt`): the running trial is marked FAIL and the finished ones
    are kept."""
    return handling_signals(_raise_interrupt, (signal.SIGTERM,))


class StopRequest:
    """Whether a signal asked the trial loop to stop after its running trial (a trial is
    milliseconds long, and cutting one mid-commit leaves the database driver
    complaining). ``requested`` is read by the loop; :meth:`ask` and :meth:`flag` are the
    signal handlers that set it."""

    def __init__(self) -> None:
        self.requested = False

    def ask(self, signum=None, frame=None) -> None:
        """In the main process: the first SIGINT/SIGTERM asks to stop after the running
        trial, a second one stops at once (:func:`interrupt`)."""
        if self.requested:
            interrupt()
        self.requested = True

    def flag(self, signum=None, frame=None) -> None:
        """In a worker: a signal only sets the request; it never raises inside whatever is
        running (the parent kills a worker that takes too long, and marks its trial FAIL)."""
        self.requested = True


@contextlib.contextmanager
def stop_on_signals():
    """Inside the block, SIGINT and SIGTERM ask the trial loop to stop after the running
    trial (:meth:`StopRequest.ask`). Yields the :class:`StopRequest` the loop reads."""
    stop = StopRequest()
    with handling_signals(stop.ask):
        yield stop


def worker_stop_request() -> StopRequest:
    """In a worker process, once: from now on a SIGINT or SIGTERM asks it to stop after its
    running trial, and more of them change nothing. Returns the request its loop reads."""
    # (never switched to SIG_IGN: a signal already pending would then raise "Signal 15
    # ignored due to race condition" in the middle of a database commit)
    stop = StopRequest()
    signal.signal(signal.SIGINT, stop.flag)
    signal.signal(signal.SIGTERM, stop.flag)
    return stop


def _no_op(signum, frame) -> None:
    pass


def ignoring_signals():
    """Inside the block SIGINT and SIGTERM do nothing (a second Ctrl-C must not cut the
    ending of the workers short). A Python no-op rather than SIG_IGN: see
    :func:`worker_stop_request`."""
    return handling_signals(_no_op)


@contextlib.contextmanager
def held_signals():
    """Inside the block SIGINT and SIGTERM are only noted (the :class:`StopRequest` yielded,
    which a loop inside may read to stop early); one that came raises ``KeyboardInterrupt``
    (through :func:`interrupt`) when the block ends without another error."""
    stop = StopRequest()
    with handling_signals(stop.flag):
        yield stop
    if stop.requested:
        interrupt()


def starting_children(procs) -> None:
    """Start the processes ``procs`` (``multiprocessing.Process``) with signals held
    (:func:`held_signals`): a signal meanwhile raises ``KeyboardInterrupt`` once all are
    started, and the caller's :func:`end_children` ends them."""
    with held_signals():
        for p in procs:
            p.start()


def end_children(procs, *, grace: float = 0.0, meanwhile=None) -> list:
    """End the processes ``procs`` this one started, with signals ignored (a second Ctrl-C
    must not leave one behind): SIGTERM to each still running (a child asks itself to stop,
    :func:`worker_stop_request`), up to ``grace`` s for them to end (``meanwhile()`` called
    every 20 ms, e.g. to read a queue a child cannot exit before it is read), then SIGKILL;
    each joined. A process never started is skipped. Returns the processes that were still
    running when they were killed."""
    import os
    import time

    started = [p for p in procs if p.pid is not None]
    killed = []
    with ignoring_signals():
        for p in started:
            if p.is_alive():
                with contextlib.suppress(OSError):
                    os.kill(p.pid, signal.SIGTERM)
        deadline = time.monotonic() + grace
        while any(p.is_alive() for p in started) and time.monotonic() < deadline:
            if meanwhile is not None:
                meanwhile()
            time.sleep(0.02)
        for p in started:
            if p.is_alive():
                killed.append(p)
                p.kill()
        for p in started:
            p.join(timeout=5)
    return killed
