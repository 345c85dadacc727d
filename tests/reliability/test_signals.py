"""Signals: SIGINT and SIGTERM sent to real child processes stop a study or a report within
seconds, keep every finished trial and leave no half-written file.

Each case runs ``python -m yawtune`` as a real process (helpers in reliability_helpers.py) and
checks the exit status, that stderr is ONE line, that there is no traceback, and that every
input file's checksum is unchanged.
"""

from __future__ import annotations

import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from reliability_helpers import (DATA, checksums, env, one_line, snapshot, yawtune)


# -- 10. SIGINT / SIGTERM with workers ------------------------------------------------------------------
def _trial_states(db: Path) -> dict[str, int]:
    with sqlite3.connect(db) as con:
        return dict(con.execute("SELECT state, COUNT(*) FROM trials GROUP BY state").fetchall())


def _start_optimise(tmp_path: Path, *args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "yawtune", "optimise", str(DATA / "small_de.csv"), "-n", "100000",
                             "--study", "s", "--storage", str(tmp_path / "s.db"), "--no-progress",
                             "--out", str(tmp_path / "b.toml"), *args],
                            cwd=tmp_path, env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _wait_for_trials(db: Path, n: int, timeout: float = 20.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if _trial_states(db).get("COMPLETE", 0) >= n:
                return
        except sqlite3.Error:
            pass
        time.sleep(0.1)
    raise AssertionError(f"no {n} finished trials within {timeout} s")


@pytest.mark.parametrize("sig, workers, group", [(signal.SIGINT, 2, False), (signal.SIGTERM, 2, False),
                                                 (signal.SIGINT, 2, True), (signal.SIGTERM, 1, False)],
                         ids=["SIGINT-parent-2-workers", "SIGTERM-parent-2-workers", "SIGINT-group-2-workers",
                              "SIGTERM-1-worker"])
def test_10_signal_with_two_workers_stops_within_3_s_and_keeps_finished_trials(tmp_path, sig, workers, group):
    before = checksums(DATA / "small_de.csv", DATA / "small_de.json")
    p = _start_optimise(tmp_path, "--workers", str(workers))
    try:
        _wait_for_trials(tmp_path / "s.db", 5)
        t0 = time.monotonic()
        if group:  # what a terminal's Ctrl-C does: every process of the group gets it
            os.killpg(p.pid, sig)
        else:  # the parent only (kill PID, a job scheduler)
            p.send_signal(sig)
        out, err = p.communicate(timeout=30)
        took = time.monotonic() - t0
    finally:
        if p.poll() is None:
            p.kill()
    one_line(p.returncode, err, 130, contains="interrupted: finished trials are kept in the study")
    assert took < 3.0, took
    states = _trial_states(tmp_path / "s.db")
    assert "RUNNING" not in states and states["COMPLETE"] >= 5, states
    # the hint is a command that can be pasted: on its own lines after "to continue it:"
    hint = out[out.index("to continue it:"):].replace(" \\\n", " ")
    command = " ".join(hint.split()[3:])
    assert command.startswith("yawtune optimise") and command.endswith("--study s --trials 100000"), hint
    assert checksums(DATA / "small_de.csv", DATA / "small_de.json") == before


def test_10_resume_marks_trials_of_a_killed_process_fail(tmp_path):
    import optuna

    from yawtune.tuning.runner import OWNER_ATTR

    code, _, err = yawtune("optimise", DATA / "small_de.csv", "-n", "6", "--study", "s", "--storage",
                           tmp_path / "s.db", "--no-progress", "--out", tmp_path / "b.toml")
    assert code == 0, err
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead_pid = int(gone.stdout)  # a process that has ended: what `kill -9` leaves behind
    optuna.logging.set_verbosity(optuna.logging.ERROR)
    study = optuna.load_study(study_name="s", storage=f"sqlite:///{tmp_path / 's.db'}")
    orphan = study.ask()
    orphan.set_user_attr(OWNER_ATTR, f"{socket.gethostname()}:{dead_pid}")
    alive = study.ask()  # owned by this (living) test process: another run's, left alone
    alive.set_user_attr(OWNER_ATTR, f"{socket.gethostname()}:{os.getpid()}")
    assert _trial_states(tmp_path / "s.db")["RUNNING"] == 2
    code, _, err = yawtune("optimise", DATA / "small_de.csv", "-n", "8", "--study", "s", "--storage",
                           tmp_path / "s.db", "--no-progress", "--out", tmp_path / "b.toml")
    assert code == 0 and err == "", err
    trials = {t.number: t.state.name for t in study.get_trials()}
    assert trials[orphan.number] == "FAIL" and trials[alive.number] == "RUNNING"


# -- 11. Ctrl-C while the suite is emulated -------------------------------------------------------------
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_11_interrupt_while_the_suite_is_emulated_says_nothing_was_stored(tmp_path, sig):
    p = subprocess.Popen([sys.executable, "-m", "yawtune", "optimise", "-n", "5", "--storage", str(tmp_path / "s.db"),
                          "--no-progress", "--out", str(tmp_path / "b.toml")],
                         cwd=tmp_path, env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        first = p.stdout.readline()  # printed right before the suite is emulated (seconds of work)
        assert first.startswith("suite 'thesis'"), first
        time.sleep(0.3)
        p.send_signal(sig)
        _, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
    line = one_line(p.returncode, err, 130)
    assert line == "yawtune: interrupted before the first trial; nothing stored"
    assert not (tmp_path / "s.db").exists() and not (tmp_path / "b.toml").exists()


def test_11_interrupt_while_a_first_run_compiles_its_kernels(tmp_path):
    # an empty numba cache: the first second after the suite line is spent compiling, and
    # LLVM's callbacks into Python swallow an interrupt raised inside them (the signal was
    # lost, or a traceback followed): yawtune.signals defers it to the compile's end
    p = subprocess.Popen([sys.executable, "-m", "yawtune", "optimise", "-n", "5", "--storage", str(tmp_path / "s.db"),
                          "--no-progress", "--out", str(tmp_path / "b.toml")],
                         cwd=tmp_path, env=env(NUMBA_CACHE_DIR=str(tmp_path / "numba")), stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    try:
        first = p.stdout.readline()
        assert first.startswith("suite 'thesis'"), first
        time.sleep(1.0)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert "Exception ignored" not in err, err
    assert one_line(p.returncode, err, 130) == "yawtune: interrupted before the first trial; nothing stored"


def test_19_5_ctrl_c_while_the_report_is_written_keeps_the_earlier_pdf_with_its_pngs(tmp_path):
    r = tmp_path / "r"
    (r / "figures").mkdir(parents=True)
    (r / "e.pdf").write_bytes(b"%PDF the earlier report")
    for k in range(3):
        (r / "figures" / f"{k:02d}_earlier.png").write_bytes(f"earlier {k}".encode())
    before = snapshot(tmp_path)
    p = subprocess.Popen([sys.executable, "-m", "yawtune", "report", "--quick", "--out", str(r / "e.pdf")],
                         cwd=tmp_path, env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline and p.poll() is None:  # the first PNG of the new set is written
            if any(s.is_dir() and any(s.iterdir()) for s in (r / "figures").glob(".png-set.*.tmp")):
                break
            time.sleep(0.05)
        assert p.poll() is None, p.communicate()
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    line = one_line(p.returncode, "\n".join(x for x in err.splitlines() if not x.startswith("report:")), 130)
    assert line == f"yawtune: interrupted; the report was not written ({r / 'e.pdf'} is the earlier one, untouched)"
    assert snapshot(tmp_path) == before  # the PDF and its PNGs as they were, no temporary left
