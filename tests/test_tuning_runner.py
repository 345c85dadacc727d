"""The optimiser's runner (yawtune/tuning/runner.py): the parent's side of several workers."""

import os
import queue
import signal

import pytest

from yawtune.tuning import runner


class _Events:
    """A queue whose first read is hit by a signal half-way through, as a terminal's Ctrl-C
    can hit the parent while it receives a worker's message."""

    def __init__(self, items, sig):
        self.items = list(items)
        self.sig = sig
        self.reads = 0

    def get(self, timeout=None):
        self.reads += 1
        if self.reads == 1:
            os.kill(os.getpid(), self.sig)  # its handler runs at the next bytecode: mid-read
        if not self.items:
            raise queue.Empty
        return self.items.pop(0)


class _Alive:
    def is_alive(self):
        return True


class _Progress:
    def __init__(self):
        self.trials = []

    def update(self, state, values):
        self.trials.append((state, values))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_while_the_parent_reads_an_event_stops_after_the_read(sig):
    first = runner.WorkerEvent("trial", 0, 7, "COMPLETE", [1.25])
    events = _Events([first, runner.WorkerEvent("trial", 1, 8, "COMPLETE", [0.5]), runner.WorkerEvent("done", 0)], sig)
    progress = _Progress()
    errors = []
    before = signal.getsignal(sig)
    interrupted = runner._collect(events, [_Alive(), _Alive()], progress, errors)
    assert interrupted is True
    # the message being read when the signal came arrived whole; nothing after it was read
    assert progress.trials == [("COMPLETE", [1.25])] and events.reads == 1 and errors == []
    assert len(events.items) == 2  # left for the drain after the workers are stopped
    assert signal.getsignal(sig) is before  # the parent's handlers are back
