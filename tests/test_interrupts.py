"""Ctrl-C and numba's compiler (yawtune/signals.py): an interrupt that comes while a
kernel compiles is raised when the compile has ended, never inside it."""

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numba import njit
from numba.core import event
from numba.core.compiler_lock import global_compiler_lock

from yawtune import signals


def test_outside_a_compile_the_interrupt_is_raised_at_once():
    with pytest.raises(KeyboardInterrupt):
        signals.interrupt()


def test_inside_the_compiler_lock_ctrl_c_waits_for_its_release():
    reached = []
    with signals.ctrl_c_after_compiles(), pytest.raises(KeyboardInterrupt):
        with global_compiler_lock:
            with global_compiler_lock:  # nested holds: only the outermost release raises
                os.kill(os.getpid(), signal.SIGINT)
                reached.append("after the signal")
            reached.append("inner release")
        reached.append("outer release")  # not reached: raised at the outer release
    assert reached == ["after the signal", "inner release"]


class _SigintDuringCompile(event.Listener):
    """Sends SIGINT from inside numba's compiler, at its first pass."""

    def __init__(self):
        self.sent = False

    def on_start(self, ev):
        if not self.sent:
            self.sent = True
            os.kill(os.getpid(), signal.SIGINT)

    def on_end(self, ev):
        pass


def test_a_kernel_interrupted_while_it_compiles_is_compiled_whole():
    @njit(cache=False)
    def heading_sum(a):
        s = 0.0
        for x in a:
            s += x
        return s

    seen = {}
    with signals.ctrl_c_after_compiles(), event.install_listener("numba:run_pass", _SigintDuringCompile()):
        try:
            heading_sum(np.arange(4.0))
        except KeyboardInterrupt:
            seen["signatures"] = list(heading_sum.signatures)
    # raised once the compile had finished: the kernel is there and works (Python's own
    # handler raises inside the first compiler pass, before there is any signature)
    assert len(seen["signatures"]) == 1
    assert heading_sum(np.arange(4.0)) == 6.0


def test_the_previous_handler_is_back_after_the_block():
    before = signal.getsignal(signal.SIGINT)
    with signals.ctrl_c_after_compiles():
        assert signal.getsignal(signal.SIGINT) is not before
    assert signal.getsignal(signal.SIGINT) is before


def test_a_caught_interrupt_that_passed_through_exec_keeps_the_exit_status(tmp_path):
    # dataclasses and scipy's lazy imports run exec(): a Ctrl-C that lands there is
    # caught by the CLI, yet CPython would then exit by SIGINT (-2) instead of with 130.
    # Run with -m, as `python -m yawtune` is (a script file exits through another path)
    script = tmp_path / "interrupted.py"
    script.write_text("import sys\nfrom yawtune import signals\n"
                      "try:\n    exec('raise KeyboardInterrupt')\nexcept KeyboardInterrupt:\n    pass\n"
                      "signals.handled()\nsys.exit(130)\n")
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    done = subprocess.run([sys.executable, "-m", "interrupted"], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 130, (done.returncode, done.stderr)


def _sleeper(seconds):
    import time

    signals.worker_stop_request()  # as every forked child does: a signal only asks it to stop
    time.sleep(seconds)


def test_a_signal_while_children_start_is_raised_after_the_last_start_and_they_are_ended():
    import multiprocessing

    ctx = multiprocessing.get_context("fork")
    procs = [ctx.Process(target=_sleeper, args=(60,)) for _ in range(2)]
    first_start = procs[0].start

    def start_then_signal():
        first_start()
        os.kill(os.getpid(), signal.SIGTERM)  # between the two forks

    procs[0].start = start_then_signal
    try:
        with signals.ctrl_c_after_compiles(), pytest.raises(KeyboardInterrupt):
            signals.starting_children(procs)
        assert all(p.is_alive() for p in procs)  # both forked before the interrupt was raised
    finally:
        killed = signals.end_children(procs, grace=0.5)
    # a child that only notes SIGTERM (it sleeps on) is killed after the grace
    assert killed == procs and [p.exitcode for p in procs] == [-signal.SIGKILL] * 2
