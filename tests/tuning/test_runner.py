"""The optimiser's worker processes (tuning/runner.py): exactly --trials finished trials
whatever the workers, and a signal to one worker that leaves the others to finish."""

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SMALL = REPO / "tests" / "data" / "small_de.csv"


def _env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(REPO), PYTHONUNBUFFERED="1", COLUMNS="100")


def _optimise(tmp_path: Path, *args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "yawtune", "optimise", str(SMALL), "--study", "s",
                             "--no-progress", "--out", str(tmp_path / "s.toml"), *map(str, args)],
                            cwd=tmp_path, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _complete(db: Path) -> int:
    try:
        with sqlite3.connect(db) as con:
            return con.execute("SELECT COUNT(*) FROM trials WHERE state = 'COMPLETE'").fetchone()[0]
    except sqlite3.Error:
        return 0


def _workers(pid: int) -> list[int]:
    """The worker processes of ``pid`` (its children but multiprocessing's resource tracker)."""
    kids = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout.split()
    return [int(k) for k in kids if b"resource_tracker" not in Path(f"/proc/{k}/cmdline").read_bytes()]


@pytest.mark.slow
def test_many_workers_on_a_journal_end_with_exactly_the_trials_asked(tmp_path):
    # a journal file cannot count and write in one transaction: 16 workers took 400 to 438
    p = _optimise(tmp_path, "-n", 48, "-j", 8, "--storage", tmp_path / "s.log")
    out, err = p.communicate(timeout=600)
    assert p.returncode == 0, err
    assert "study s: 48 finished trials (48 this run)" in out, out


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_a_signal_to_one_of_two_workers_leaves_the_other_to_finish(tmp_path, sig):
    db = tmp_path / "s.db"
    p = _optimise(tmp_path, "-n", 200, "-j", 2, "--storage", db)
    try:
        deadline = time.monotonic() + 300
        while _complete(db) < 12 and time.monotonic() < deadline and p.poll() is None:
            time.sleep(0.1)
        workers = _workers(p.pid)
        assert len(workers) == 2 and _complete(db) < 200, (workers, _complete(db))
        os.kill(workers[0], sig)
        out, err = p.communicate(timeout=600)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, err
    # counts that add up, the TOML written, no "continue" hint, and one line saying what happened
    assert "study s: 200 finished trials (200 this run)" in out, out
    assert _complete(db) == 200
    assert (tmp_path / "s.toml").is_file() and "to continue it" not in out
    how = "stopped on a signal" if sig == signal.SIGTERM else "was killed by SIGKILL"
    assert err.splitlines() == [f"warning: worker 0 {how}; the others finished the 200 trials"], err
