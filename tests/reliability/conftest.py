"""Fixtures shared by the reliability cases: studies made once per module."""

from __future__ import annotations

import contextlib
import os
import shutil
import sqlite3
import stat
from pathlib import Path

import pytest

from reliability_helpers import DATA, yawtune


@pytest.fixture(scope="module")
def studies(tmp_path_factory) -> Path:
    """A directory with a SQLite study (s.db) and a journal study (s.log), 4 trials each, and
    a parameter file (mine.toml)."""
    d = tmp_path_factory.mktemp("studies")
    for storage in ("s.db", "s.log"):
        code, _, err = yawtune("optimise", DATA / "small_de.csv", "-n", "4", "--study", "s", "--storage", storage,
                               "--no-progress", "--out", "mine.toml", "--seed", "1", cwd=d)
        assert code == 0, err
    with sqlite3.connect(d / "s.db") as con:  # one file: its checksum is the study's
        con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        con.execute("PRAGMA journal_mode=DELETE")
    return d


@pytest.fixture
def outputs_dir(studies, tmp_path) -> Path:
    """A copy of ``studies`` with links to its files, a FIFO, a character device (the numbers
    of /dev/null, made here, so the system's is never at risk) and a link to /proc/self/fd/1."""
    d = tmp_path / "w"
    shutil.copytree(studies, d)
    os.link(d / "s.db", d / "hard.db")
    (d / "link.log").symlink_to(d / "s.log")
    os.link(d / "mine.toml", d / "hard.toml")
    (d / "link.toml").symlink_to("mine.toml")
    os.mkfifo(d / "fifo")
    with contextlib.suppress(PermissionError):  # not root: the device cases skip
        os.mknod(d / "null", 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    (d / "stdout").symlink_to("/proc/self/fd/1")
    return d
