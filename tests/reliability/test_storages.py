"""Study storages: corrupt, read-only, full, torn, FIFO and shared (two runs at once) SQLite
and journal storages are one line each, and no finished trial is lost.

Each case runs ``python -m yawtune`` as a real process (helpers in reliability_helpers.py) and
checks the exit status, that stderr is ONE line, that there is no traceback, and that every
input file's checksum is unchanged.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from reliability_helpers import (
    DATA, LOGS, REPO, _complete_values, _states, checksums, env, in_readonly_mount, needs_unshare, one_line, snapshot,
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


# -- the file behind a storage, whatever spelling names it --------------------------------------------
def _storage_dir(studies: Path, tmp_path: Path) -> Path:
    """A copy of ``studies`` in write-ahead-log mode (as optimise leaves a database), with a
    symlink and a hard link to the database and a symlink to the journal."""
    d = tmp_path / "st"
    shutil.copytree(studies, d)
    with sqlite3.connect(d / "s.db") as con:
        con.execute("PRAGMA journal_mode=WAL")
    os.link(d / "s.db", d / "hard.db")
    (d / "link.db").symlink_to("s.db")
    (d / "link.log").symlink_to(d / "s.log")
    return d


#: spellings of the one database (ABS: its absolute path)
DB_SPELLINGS = ["s.db", "./s.db", "ABS/s.db", "link.db", "hard.db", "sqlite:///s.db", "sqlite:///ABS/s.db",
                "sqlite:///file:s.db?uri=true", "sqlite:///./link.db"]
JOURNAL_SPELLINGS = ["s.log", "journal:s.log", "journal:ABS/s.log", "link.log"]


def _spelled(text: str, d: Path) -> str:
    return text.replace("ABS", str(d))


@pytest.mark.parametrize("command", ["optimise", "study-export", "report"])
@pytest.mark.parametrize("storage", DB_SPELLINGS + JOURNAL_SPELLINGS)
def test_an_output_onto_the_study_storage_is_refused_in_every_spelling(studies, tmp_path, run, command, storage,
                                                                       monkeypatch):
    d = _storage_dir(studies, tmp_path)
    target = "s.log" if storage in JOURNAL_SPELLINGS else "s.db"
    before = snapshot(d)
    monkeypatch.chdir(d)
    args = {"optimise": ["optimise", DATA / "small_de.csv", "-n", "3", "--study", "s", "--no-progress"],
            "study-export": ["study", "export", "s"], "report": ["report", "--quick", "--study", "s"]}[command]
    for out in (target, d / target, f"link.{target.split('.')[1]}", "hard.db" if target == "s.db" else target):
        code, _, err = run(*args, "--storage", _spelled(storage, d), "--out", out)
        line = one_line(code, err, 2, contains=(f"--out {Path(out)}",))
        # (the report takes a .pdf name only: its refusal comes first)
        assert ("study storage" in line and "give another file name" in line) or (
            command == "report" and "give a .pdf file name" in line), line
    assert snapshot(d) == before  # byte for byte, and no -wal, -shm or -journal beside it


@pytest.mark.parametrize("args", [["replay", "LOG", "-f", "gyro", "--out"], ["replay", "LOG", "-f", "gyro", "--plot"],
                                  ["emulate", "static", "--duration", "2", "--out"],
                                  ["calibrate", "LOG", "--method", "minmax", "--gyro-bias", "0,0,0", "--out"],
                                  ["params", "--preset", "tab6", "--out"], ["params", "export", "mine.toml", "--out"]])
@pytest.mark.parametrize("out", ["s.db", "ABS/s.db", "link.db", "hard.db", "s.log", "link.log"])
def test_an_output_of_a_command_without_storage_onto_a_study_storage_is_refused(studies, tmp_path, run, args, out,
                                                                                monkeypatch):
    d = _storage_dir(studies, tmp_path)
    before = snapshot(d)
    monkeypatch.chdir(d)
    out = _spelled(out, d)
    code, _, err = run(*[DATA / "small_de.csv" if a == "LOG" else a for a in args], out)
    line = one_line(code, err, 2, contains=(f"{Path(out)}",))
    assert "study storage" in line or "give a .csv" in line or "use a .png" in line or ".csv" in line, line
    assert snapshot(d) == before


# -- read-only means read-only ----------------------------------------------------------------------------
READERS = [["study", "list"], ["study", "show", "s"], ["study", "export", "s", "--out", "OUT/x.toml"]]


def _users_own(d: Path) -> dict[str, Path]:
    """A SQLite file of the user's own tables, and an empty file."""
    with sqlite3.connect(d / "mine.db") as con:
        con.execute("CREATE TABLE people (name TEXT)")
        con.execute("INSERT INTO people VALUES ('Ada')")
    (d / "empty.db").write_bytes(b"")
    return {"mine.db": d / "mine.db", "empty.db": d / "empty.db"}


@pytest.mark.parametrize("storage", ["mine.db", "empty.db", "sqlite:///mine.db", "sqlite:///empty.db?mode=ro"])
@pytest.mark.parametrize("args", READERS + [["report", "--quick", "--study", "s", "--out", "OUT/r.pdf"],
                                            ["optimise", "LOG", "-n", "3", "--study", "s", "--out", "OUT/b.toml"]])
def test_a_sqlite_file_that_is_not_an_optuna_storage_is_refused_and_left_as_it_is(tmp_path, run, storage, args,
                                                                                  monkeypatch):
    d = tmp_path / "own"
    d.mkdir()
    _users_own(d)
    before = snapshot(d)
    monkeypatch.chdir(d)
    if args[0] == "optimise" and "mode=ro" in storage:
        contains = ("opens the database read-only", "optimise writes")
    elif args[0] == "optimise" and "empty" in storage:
        pytest.skip("an empty file is where optimise makes a new storage")
    else:
        contains = ("no Optuna study storage",)
    out = tmp_path / "out"
    code, out_text, err = run(*[DATA / "small_de.csv" if a == "LOG" else str(a).replace("OUT", str(out))
                                for a in args], "--storage", storage)
    one_line(code, err, 2, contains=(f"--storage {storage}", *contains))
    assert snapshot(d) == before and not out.exists()


@pytest.mark.parametrize("storage", ["s.db", "sqlite:///s.db", "sqlite:///s.db?mode=ro",
                                     "sqlite:///file:s.db?mode=ro&uri=true", "sqlite:///ABS/s.db?immutable=1"])
@pytest.mark.parametrize("args", READERS)
def test_reading_a_study_writes_nothing_and_warns_nothing(studies, tmp_path, run, storage, args, monkeypatch):
    d = _storage_dir(studies, tmp_path)
    before = snapshot(d)
    monkeypatch.chdir(d)
    code, out, err = run(*[str(a).replace("OUT", str(tmp_path)) for a in args], "--storage", _spelled(storage, d))
    assert code == 0 and err == "", err  # no SAWarning about mode=ro, no Python warning line
    assert "s" in out
    assert snapshot(d) == before  # no -wal/-shm created: the file is opened read-only and immutable


@needs_unshare
@pytest.mark.parametrize("args", READERS)
def test_a_study_in_a_read_only_directory_is_read_without_side_files(studies, tmp_path, args):
    d = _storage_dir(studies, tmp_path)
    before = snapshot(d)
    args = [str(a).replace("OUT", str(tmp_path)) for a in args]
    code, out, err = in_readonly_mount(d, *args, "--storage", d / "s.db")
    assert code == 0 and err == "", err
    assert snapshot(d) == before


def test_a_truncated_database_is_one_line_and_leaves_no_side_file(studies, tmp_path, run, monkeypatch):
    d = _storage_dir(studies, tmp_path)
    (d / "cut.db").write_bytes((d / "s.db").read_bytes()[:1500])  # WAL mode, its first page cut
    before = snapshot(d)
    monkeypatch.chdir(d)
    for args in READERS:
        code, _, err = run(*[str(a).replace("OUT", str(tmp_path)) for a in args], "--storage", "cut.db")
        one_line(code, err, 2, contains=("the study storage cut.db", "malformed", "the file is damaged"))
    assert snapshot(d) == before


@pytest.mark.parametrize("storage", ["sqlite://", "sqlite:///:memory:", "sqlite:///file:x?mode=memory&uri=true"])
def test_an_in_memory_storage_is_refused_with_its_reason(tmp_path, run, storage, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for args in READERS:
        code, _, err = run(*[str(a).replace("OUT", str(tmp_path)) for a in args], "--storage", storage)
        one_line(code, err, 2, contains=(f"--storage {storage}", "in-memory SQLite database", "holds no study"))
    code, _, err = run("optimise", DATA / "small_de.csv", "-n", "3", "--study", "s", "--out", "b.toml",
                       "--storage", storage)
    one_line(code, err, 2, contains=(f"--storage {storage}", "the study would be lost when optimise ends"))
    assert list(tmp_path.iterdir()) == []


# -- study names, the aggregate, resuming ----------------------------------------------------------------
@pytest.mark.parametrize("name, contains", [("a b", "not ' '"), ("a/b", "not '/'"), ("a;b", "not ';'"),
                                            ("x" * 300, "the name is 300 characters long; give at most 100")])
def test_a_study_name_that_is_not_one_file_name_is_refused_before_any_work(tmp_path, run, monkeypatch, name,
                                                                            contains):
    monkeypatch.chdir(tmp_path)
    code, out, err = run("optimise", DATA / "small_de.csv", "-n", "3", "--study", name, "--no-progress")
    one_line(code, err, 2, contains=("--study", contains))
    assert out == "" and list(tmp_path.iterdir()) == []  # no storage, no reports/NAME.toml


@pytest.fixture(scope="module")
def cvar_study(tmp_path_factory) -> Path:
    """A cvar study of two logs (static, rotations), 4 trials, in c.db."""
    d = tmp_path_factory.mktemp("cvar")
    for name in ("static", "rotations"):
        shutil.copy(LOGS / f"{name}.csv", d / f"{name}.csv")
        shutil.copy(LOGS / f"{name}.yawtune.json", d / f"{name}.yawtune.json")
    code, _, err = yawtune("optimise", "static.csv", "rotations.csv", "-n", "4", "--study", "c", "--storage", "c.db",
                           "--aggregate", "cvar", "--no-progress", "--out", "c.toml", "--seed", "1", cwd=d)
    assert code == 0, err
    return d


def test_study_list_and_show_name_the_aggregate(cvar_study):
    code, out, err = yawtune("study", "list", "--storage", "c.db", cwd=cvar_study)
    assert code == 0 and err == "" and "cvar(rmse)" in out, (out, err)
    code, out, err = yawtune("study", "list", "--storage", "c.db", "--json", cwd=cvar_study)
    assert json.loads(out)[0]["aggregate"] == "cvar"
    code, out, err = yawtune("study", "show", "c", "--storage", "c.db", cwd=cvar_study)
    assert code == 0 and err == "" and "objective cvar(rmse)" in out and "┃ cvar(rmse) ┃" in out.replace(
        "  ", " "), out


def test_resuming_with_the_same_logs_in_another_order_is_the_same_study(cvar_study, tmp_path):
    shutil.copytree(cvar_study, tmp_path / "c")
    code, out, err = yawtune("optimise", "rotations.csv", "static.csv", "-n", "6", "--study", "c", "--storage",
                             "c.db", "--aggregate", "cvar", "--no-progress", "--out", "c.toml", cwd=tmp_path / "c")
    assert code == 0 and err == "", err
    assert "study c: 6 finished trials (2 this run)" in out, out


def test_resuming_with_another_search_space_names_only_what_differs_whole(cvar_study, tmp_path):
    shutil.copytree(cvar_study, tmp_path / "c")
    before = snapshot(tmp_path / "c")
    code, out, err = yawtune("optimise", "static.csv", "rotations.csv", "-n", "6", "--study", "c", "--storage",
                             "c.db", "--aggregate", "cvar", "--param", "th_gyro=0.1:2", "--no-progress",
                             "--out", "c.toml", cwd=tmp_path / "c")
    line = one_line(code, err, 2, contains=(
        "study 'c' was made with another search space (search th_gyro 0.01…30 (log) → 0.1…2 (log)); resume it "
        "with the same options or choose another --study name",))
    assert line.count("…") == 2 and "th_norm" not in line and "mean_size" not in line
    assert snapshot(tmp_path / "c") == before


# -- library warnings ------------------------------------------------------------------------------------
def _nan_for_long_means(monkeypatch, above: float):
    """Every set is scored on the same samples, so a set that is never ready scores as its
    gyro (docs/scoring.md) and no real log gives a NaN objective any more; a NaN is stood in
    for here by the evaluator returning one for the sets whose mean_size is above ``above``."""
    import numpy as np

    from yawtune.filters.batch import BatchEvaluator

    values = BatchEvaluator.values

    def patched(self, sets, *args, **kwargs):
        out = np.array(values(self, sets, *args, **kwargs), dtype=float)
        out[[s.mean_size > above for s in sets]] = np.nan
        return out

    monkeypatch.setattr(BatchEvaluator, "values", patched)


def test_trials_that_score_nothing_fail_without_a_python_warning(run, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _nan_for_long_means(monkeypatch, 490)
    code, out, err = run("optimise", DATA / "small_de.csv", "-n", "8", "--param", "mean_size=300:700",
                         "--storage", "s.db", "--study", "s", "--no-progress", "--out", "b.toml", "--seed", "2")
    assert code == 0 and "Warning" not in err and err == "", err
    assert re.search(r"study s: 8 finished trials \(8 this run, [1-9]\d* failed\)", out), out


def test_a_space_where_no_trial_scores_stops_with_one_line(run, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _nan_for_long_means(monkeypatch, 0)
    code, out, err = run("optimise", DATA / "small_de.csv", "-n", "4", "--param", "mean_size=600:700",
                         "--storage", "s.db", "--study", "s", "--no-progress", "--out", "b.toml")
    one_line(code, err, 2, contains=("the last 200 trials all failed: nothing was scored", "narrow the --param ranges"))
    assert "Warning" not in err and not (tmp_path / "b.toml").exists()
