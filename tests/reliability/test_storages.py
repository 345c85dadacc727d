"""Study storages: corrupt, read-only, full, torn, FIFO and shared (two runs at once) SQLite
and journal storages are one line each, and no finished trial is lost.

Each case runs ``python -m yawtune`` as a real process (helpers in reliability_helpers.py) and
checks the exit status, that stderr is ONE line, that there is no traceback, and that every
input file's checksum is unchanged.
"""

from __future__ import annotations

import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from reliability_helpers import (
    DATA, REPO, _complete_values, _states, checksums, env, in_readonly_mount, needs_unshare, one_line, snapshot,
    yawtune,
)


# -- 8. storage errors ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def study_db(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("study")
    code, _, err = yawtune("optimise", DATA / "small_de.csv", "-n", "12", "--study", "s", "--storage", d / "s.db",
                           "--no-progress", "--out", d / "b.toml", "--seed", "1")
    assert code == 0, err
    with sqlite3.connect(d / "s.db") as con:  # fold the write-ahead log into the file
        con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        con.execute("PRAGMA journal_mode=DELETE")
    return d / "s.db"


def test_8_corrupt_page_is_one_line_naming_the_storage(tmp_path, study_db):
    db = tmp_path / "corrupt.db"
    raw = bytearray(study_db.read_bytes())
    page = int.from_bytes(raw[16:18], "big")
    with sqlite3.connect(study_db) as con:  # the root page of the trials table: every command reads it
        root = con.execute("SELECT rootpage FROM sqlite_master WHERE name = 'trials'").fetchone()[0]
    at = (root - 1) * page
    raw[at: at + page // 2] = b"\xa5" * (page // 2)  # that one page, half overwritten
    db.write_bytes(bytes(raw))
    before = checksums(db, DATA / "small_de.csv")
    for args in (["study", "show", "s"], ["study", "list"],
                 ["optimise", DATA / "small_de.csv", "-n", "20", "--study", "s", "--no-progress",
                  "--out", tmp_path / "b.toml"]):
        code, _, err = yawtune(*args, "--storage", db)
        one_line(code, err, 2, contains=(f"the study storage {db}", "malformed", "the file is damaged"))
        if args[0] == "study":  # reading a study leaves its file as it is (optimise may set WAL mode)
            assert checksums(db) == {str(db): before[str(db)]}
    assert checksums(DATA / "small_de.csv") == {str(DATA / "small_de.csv"): before[str(DATA / "small_de.csv")]}


@needs_unshare
def test_8_read_only_sqlite_study_is_one_line_naming_the_storage(tmp_path, study_db):
    db = tmp_path / "ro.db"
    shutil.copy(study_db, db)
    before = checksums(db)
    code, _, err = in_readonly_mount(db, "optimise", DATA / "small_de.csv", "-n", "20", "--study", "s",
                                     "--no-progress", "--storage", db, "--out", tmp_path / "b.toml")
    one_line(code, err, 2, contains=(f"the study storage {db}", "readonly database", "the storage is read-only"))
    code, out, err = in_readonly_mount(db, "study", "show", "s", "--storage", db)
    assert code == 0 and "Traceback" not in err  # reading a read-only study is fine
    assert checksums(db) == before


def test_19_1_a_storage_that_is_a_fifo_or_device_is_refused(outputs_dir):
    d = outputs_dir
    before = snapshot(d)
    for storage in ("journal:fifo", "journal:stdout") + (("journal:null",) if (d / "null").exists() else ()):
        code, _, err = yawtune("optimise", DATA / "small_de.csv", "-n", "3", "--storage", storage, "--out", "b.toml",
                               cwd=d)
        one_line(code, err, 2, contains=(f"--storage {storage.split(':')[1]}", "cannot keep a study there",
                                         "not a regular file"))
    assert snapshot(d) == before


@needs_unshare
@pytest.mark.parametrize("storage, size_k, fill", [("s.log", 128, 90_000), ("s.log", 128, 110_000),
                                                   ("s.db", 1024, 700_000), ("s.db", 1024, 760_000)])
def test_19_2_a_full_disk_stops_the_run_with_one_line_and_the_study_resumes_whole(tmp_path, storage, size_k, fill):
    """A tmpfs of ``size_k`` KiB (in a private mount namespace: gone with the child), ``fill``
    bytes taken by a filler file: the run stops when the journal or database cannot grow;
    the storage is copied out, the filler removed and the same study resumed."""
    mnt, out = tmp_path / "mnt", tmp_path / "out"
    mnt.mkdir()
    out.mkdir()
    run = [sys.executable, "-m", "yawtune", "optimise", str(DATA / "small_de.csv"), "--study", "s", "--storage",
           str(mnt / storage), "--no-progress", "--seed", "3", "--out", str(out / "b.toml")]
    first = " ".join(f"'{a}'" for a in run) + " -n 100000"
    # the second run asks for the trials the first kept, + 5: $K counted from the copy
    count = (f"{sys.executable} -c \"import sys; sys.path.insert(0, '{REPO / 'tests' / 'reliability'}'); "
             f"from reliability_helpers import _states; print(_states(__import__('pathlib').Path('{out / storage}'))"
             ".get('COMPLETE', 0))\"")
    script = "\n".join([
        "set -u", f"mount -t tmpfs -o size={size_k}k tmpfs '{mnt}'", f"head -c {fill} /dev/zero > '{mnt}/filler'",
        f"{first} > '{out}/run1.out' 2> '{out}/run1.err'; echo $? > '{out}/rc1'",
        f"cp '{mnt / storage}' '{out / storage}'", f"K=$({count})", f"rm '{mnt}/filler'",
        " ".join(f"'{a}'" for a in run) + f" -n $((K + 5)) > '{out}/run2.out' 2> '{out}/run2.err';"
        f" echo $? > '{out}/rc2'", f"cp '{mnt / storage}' '{out}/after{Path(storage).suffix}'"])
    p = subprocess.run(["unshare", "-m", "--propagation", "private", "sh", "-c", script], cwd=tmp_path, env=env(),
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    err1 = (out / "run1.err").read_text()
    one_line(int((out / "rc1").read_text()), err1, 2, contains=(
        f"cannot write to the study storage {mnt / storage}", "full", "free space, then run the same command again"))
    kept = _complete_values(out / storage)
    # the trial being written when the disk filled may stay RUNNING (marking it FAIL needs a
    # write too); the resume marks it FAIL, as any trial of a process that is gone
    assert len(kept) >= 2 and _states(out / storage).get("RUNNING", 0) <= 1, _states(out / storage)
    code2, err2 = int((out / "rc2").read_text()), (out / "run2.err").read_text()
    assert code2 == 0 and "Traceback" not in err2 and err2 == "", err2
    after = _complete_values(out / f"after{Path(storage).suffix}")
    assert len(after) == len(kept) + 5 and all(after[k] == v for k, v in kept.items())  # no finished trial lost
    assert "RUNNING" not in _states(out / f"after{Path(storage).suffix}")


def test_19_2_a_journal_torn_by_a_killed_writer_resumes_with_its_finished_trials(tmp_path, studies):
    shutil.copy(studies / "s.log", tmp_path / "s.log")
    kept = _complete_values(tmp_path / "s.log")
    with open(tmp_path / "s.log", "ab") as f:  # what a write cut short by kill -9 or a full disk leaves
        f.write(b'{"op_code":5,"worker_id":"x","trial_id":3,"sta')
    code, out, err = yawtune("optimise", DATA / "small_de.csv", "-n", str(len(kept) + 3), "--study", "s",
                             "--storage", "s.log", "--no-progress", "--out", "b.toml", "--seed", "1", cwd=tmp_path)
    assert code == 0 and err == "", err
    after = _complete_values(tmp_path / "s.log")
    assert len(after) == len(kept) + 3 and all(after[k] == v for k, v in kept.items())
    assert (tmp_path / "s.log").read_bytes().endswith(b"\n")


@needs_unshare
def test_19_2_a_journal_on_a_read_only_file_system_is_one_line_and_still_readable(tmp_path, studies):
    ro = tmp_path / "ro"
    ro.mkdir()
    shutil.copy(studies / "s.log", ro / "s.log")
    before = snapshot(ro)
    code, _, err = in_readonly_mount(ro, "optimise", DATA / "small_de.csv", "-n", "50", "--study", "s",
                                     "--no-progress", "--storage", ro / "s.log", "--out", tmp_path / "b.toml")
    one_line(code, err, 2, contains=(f"the study storage {ro / 's.log'}", "Read-only file system",
                                     "the storage is read-only"))
    code, out, err = in_readonly_mount(ro, "study", "show", "s", "--storage", ro / "s.log")
    assert code == 0 and "Traceback" not in err and "study s in" in out, err
    assert snapshot(ro) == before


def _two_at_once(tmp_path: Path, storage: str, study: str = "s") -> list[tuple[int, str, str]]:
    """Two `optimise` processes started at the same moment on one study."""
    procs = [subprocess.Popen([sys.executable, "-m", "yawtune", "optimise", str(DATA / "small_de.csv"), "-n", "6",
                               "--study", study, "--storage", storage, "--no-progress", "--out", f"b{k}.toml"],
                              cwd=tmp_path, env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for k in range(2)]
    outputs = [p.communicate(timeout=300) for p in procs]
    return [(p.returncode, out, err) for p, (out, err) in zip(procs, outputs, strict=True)]


@pytest.mark.parametrize("storage", ["new.db", "new.log", "old.db"])
def test_19_4_two_runs_started_together_on_a_new_study_both_join_it(tmp_path, studies, storage):
    if storage == "old.db":  # a new study in an existing database
        shutil.copy(studies / "s.db", tmp_path / "old.db")
    for study in ("x", "y"):  # two rounds: the race is a matter of milliseconds
        for code, out, err in _two_at_once(tmp_path, storage, study):
            assert code == 0 and "Traceback" not in err and err == "", err
            assert f"study {study}: " in out, out
    import optuna

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    st = (f"sqlite:///{tmp_path / storage}" if storage.endswith(".db") else
          optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(tmp_path / storage))))
    names = sorted(s.study_name for s in optuna.get_all_study_summaries(st))
    assert names == (["s", "x", "y"] if storage == "old.db" else ["x", "y"])
    for study in ("x", "y"):
        s = optuna.load_study(study_name=study, storage=st)
        assert "yawtune" in s.user_attrs and sum(t.state.name == "COMPLETE" for t in s.trials) >= 6
