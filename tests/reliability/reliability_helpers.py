"""Helpers of the reliability cases: run ``python -m yawtune`` as a real process, check that
stderr is one message, checksum and snapshot files, and make BROAD-like trials and read
study storages with Optuna's own readers."""

from __future__ import annotations

import hashlib
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "tests" / "data"
LOGS = REPO / "logs"


# --------------------------------------------------------------------------------------------
def env(**extra) -> dict[str, str]:
    e = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""), COLUMNS="100",
             PYTHONUNBUFFERED="1")
    e.update(extra)
    return e


def yawtune(*args, cwd: Path = REPO, stdout=None, **extra) -> tuple[int, str, str]:
    p = subprocess.run([sys.executable, "-m", "yawtune", *map(str, args)], cwd=cwd, env=env(**extra),
                       stdout=stdout if stdout is not None else subprocess.PIPE, stderr=subprocess.PIPE,
                       text=True, timeout=180)
    return p.returncode, p.stdout or "", p.stderr


def checksums(*paths: Path) -> dict[str, str]:
    """sha256 of every file named, and of every file in the directories named."""
    out = {}
    for p in paths:
        files = sorted(q for q in p.rglob("*") if q.is_file()) if p.is_dir() else [p]
        for f in files:
            out[str(f)] = hashlib.sha256(f.read_bytes()).hexdigest()
    return out


def one_message(code: int, err: str, status: int, *, contains: str | tuple[str, ...] = ()) -> str:
    """A warning or note: one message, which the CLI wraps to the terminal's width (its
    continuation lines are indented); returned with its lines joined."""
    assert "Traceback" not in err, err
    assert code == status, (code, err)
    lines = err.splitlines()
    assert lines and not lines[0].startswith(" ") and all(x.startswith("  ") for x in lines[1:]), err
    text = " ".join(x.strip() for x in lines)
    for part in (contains,) if isinstance(contains, str) else contains:
        assert part in text, (part, text)
    return text


def one_line(code: int, err: str, status: int, *, contains: str | tuple[str, ...] = ()) -> str:
    assert "Traceback" not in err, err
    assert code == status, (code, err)
    lines = err.splitlines()
    assert len(lines) == 1, err
    for text in (contains,) if isinstance(contains, str) else contains:
        assert text in lines[0], (text, lines[0])
    return lines[0]


def can_unshare() -> bool:
    if not shutil.which("unshare") or not shutil.which("mount"):
        return False
    return subprocess.run(["unshare", "-m", "--propagation", "private", "true"], capture_output=True).returncode == 0


needs_unshare = pytest.mark.skipif(not can_unshare(), reason="unshare -m (a private mount namespace) not permitted "
                                   "here; a read-only bind mount is how these cases make a place unwritable to root")


def in_readonly_mount(target: Path, *args, **extra) -> tuple[int, str, str]:
    """``python -m yawtune ARGS`` with ``target`` bind-mounted read-only (for this child only)."""
    cmd = " ".join([f"mount --bind -o ro '{target}' '{target}' &&", sys.executable, "-m", "yawtune",
                    *[f"'{a}'" for a in map(str, args)]])
    p = subprocess.run(["unshare", "-m", "--propagation", "private", "sh", "-c", cmd], cwd=REPO, env=env(**extra),
                       capture_output=True, text=True, timeout=180)
    return p.returncode, p.stdout, p.stderr


def snapshot(d: Path) -> dict[str, tuple]:
    """Each entry of ``d`` (not followed): a link's target, a FIFO's or a device's type and
    number, a regular file's sha256. A FIFO is never opened (that would block)."""
    st = stat
    out = {}
    for p in sorted(d.rglob("*")):
        mode = os.lstat(p).st_mode
        if st.S_ISLNK(mode):
            out[p.name] = ("symlink", os.readlink(p))
        elif st.S_ISFIFO(mode):
            out[p.name] = ("fifo",)
        elif st.S_ISCHR(mode):
            out[p.name] = ("char device", os.lstat(p).st_rdev)
        elif st.S_ISREG(mode):
            out[p.name] = ("file", hashlib.sha256(p.read_bytes()).hexdigest())
        elif st.S_ISDIR(mode):
            out[p.name] = ("dir",)
    return out


def _broad_like(path: Path, n: int = 400, **change) -> Path:
    """A small BROAD-like trial (still, level, movement all through) with datasets or the
    sampling_rate replaced by ``change`` (None removes one)."""
    h5py = pytest.importorskip("h5py")
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    data = {"imu_gyr": np.zeros((n, 3)), "imu_acc": np.tile([0.0, 0.0, 9.81], (n, 1)),
            "imu_mag": np.tile([0.0, 20.0, -40.0], (n, 1)), "opt_quat": q, "movement": np.ones(n, dtype=bool)}
    rate = change.pop("sampling_rate", 100.0)
    data.update(change)
    with h5py.File(path, "w") as h:
        h.attrs["sampling_rate"] = rate
        for k, v in data.items():
            if v is not None:
                h[k] = v
    return path


def _states(storage: Path) -> dict[str, int]:
    """Trial states of study 's' in a SQLite or journal storage (a journal read by Optuna's own reader)."""
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    st = (f"sqlite:///{storage}" if storage.suffix == ".db" else JournalStorage(JournalFileBackend(str(storage))))
    counts: dict[str, int] = {}
    for t in optuna.load_study(study_name="s", storage=st).trials:
        counts[t.state.name] = counts.get(t.state.name, 0) + 1
    return counts


def _complete_values(storage: Path) -> dict[int, list[float]]:
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    st = (f"sqlite:///{storage}" if storage.suffix == ".db" else JournalStorage(JournalFileBackend(str(storage))))
    return {t.number: list(t.values) for t in optuna.load_study(study_name="s", storage=st).trials
            if t.state.name == "COMPLETE"}
