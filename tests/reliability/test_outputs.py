"""Outputs: an --out (or --plot, a sidecar, a PNG set, a kernel cache) never destroys an input or
the study storage, an unwritable or odd target is refused before any work, and an interrupted
write leaves the earlier file whole.

Each case runs ``python -m yawtune`` as a real process (helpers in reliability_helpers.py) and
checks the exit status, that stderr is ONE line, that there is no traceback, and that every
input file's checksum is unchanged.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from reliability_helpers import (
    DATA, LOGS, REPO, _broad_like, checksums, env, in_readonly_mount, needs_unshare, one_line, snapshot, yawtune,
)


@pytest.fixture
def victim(tmp_path) -> Path:
    """A copy of a shipped log with its sidecar (the files a careless --out could destroy)."""
    shutil.copy(LOGS / "static.csv", tmp_path / "victim.csv")
    shutil.copy(LOGS / "static.yawtune.json", tmp_path / "victim.yawtune.json")
    return tmp_path / "victim.csv"


# -- 1. --out onto an input ---------------------------------------------------------------------------
@pytest.mark.parametrize("spelling", ["victim.csv", "./victim.csv", "ABS", "link.csv", "hard.csv"])
def test_1_replay_out_onto_its_input_is_refused(victim, spelling):
    d = victim.parent
    (d / "link.csv").symlink_to(victim)
    os.link(victim, d / "hard.csv")
    before = checksums(d)
    out = str(victim) if spelling == "ABS" else spelling
    code, _, err = yawtune("replay", "victim.csv", "-f", "gyro", "--out", out, cwd=d)
    one_line(code, err, 2, contains=(f"--out {Path(out)}", "is the input", "give another file name"))
    assert checksums(d) == before
    assert (d / "link.csv").is_symlink()  # not replaced by a plain file


@pytest.mark.parametrize("command", [["calibrate", "victim.csv", "--method", "minmax", "--out", "victim.csv"],
                                     ["calibrate", "victim.csv", "--out", "victim.yawtune.json"],
                                     ["optimise", "victim.csv", "-n", "2", "--out", "victim.csv"],
                                     ["optimise", "victim.csv", "-n", "2", "--storage", "journal:victim.csv"],
                                     ["replay", "victim.csv", "--out", "x.csv", "--plot", "x.csv"]])
def test_1_calibrate_and_optimise_out_onto_an_input_or_its_sidecar_are_refused(victim, command):
    d = victim.parent
    before = checksums(d)
    code, _, err = yawtune(*command, cwd=d)
    line = one_line(code, err, 2, contains="--")
    assert "is the input" in line or "use a .png" in line, line
    assert checksums(d) == before


# -- 2. sidecar clashes ---------------------------------------------------------------------------------
def test_2_sidecar_cannot_collide_with_the_output_users_name(tmp_path):
    code, out, err = yawtune("emulate", "static", "--duration", "3", "--out", "foo.json", cwd=tmp_path)
    assert code == 0 and err == "", err
    assert "wrote foo.json and foo.yawtune.json" in out
    side = json.loads((tmp_path / "foo.yawtune.json").read_text(encoding="utf-8"))
    assert side["format"] == "yawtune-sidecar" and side["scenario"]["name"] == "static"
    assert (tmp_path / "foo.json").read_text(encoding="utf-8").startswith("Zeit [s];")  # the CSV, whole


def test_2_replay_json_into_x_json_leaves_the_sidecar_alone(victim):
    d = victim.parent
    before = checksums(victim, d / "victim.yawtune.json")
    with open(d / "victim.json", "w", encoding="utf-8") as fh:  # what `… --json > victim.json` does
        code, _, err = yawtune("replay", "victim.csv", "-f", "thesis", "--json", cwd=d, stdout=fh)
    assert code == 0 and "Traceback" not in err and err == "", err
    obj = json.loads((d / "victim.json").read_text(encoding="utf-8"))
    assert obj["results"][0]["label"] == "thesis[firmware]"  # the sidecar's firmware parameters were read
    assert checksums(victim, d / "victim.yawtune.json") == before


def test_2_emulate_out_whose_sidecar_is_the_csv_is_refused(tmp_path):
    (tmp_path / "x.csv").write_text("keep me\n")
    (tmp_path / "x.yawtune.json").symlink_to(tmp_path / "x.csv")
    before = checksums(tmp_path / "x.csv")
    code, _, err = yawtune("emulate", "static", "--duration", "3", "--out", "x.csv", cwd=tmp_path)
    one_line(code, err, 2, contains=("--out x.csv", "the CSV and its sidecar", "would be one file"))
    assert checksums(tmp_path / "x.csv") == before


# -- 7. unwritable outputs, before any work -------------------------------------------------------------
@pytest.mark.parametrize("command, shown", [
    (["replay", "NOLOG.csv", "--out", "/proc/x.csv"], "--out /proc/x.csv"),
    (["replay", "NOLOG.csv", "--plot", "/proc/self/x.png"], "--plot /proc/self/x.png"),
    (["calibrate", "NOLOG.csv", "--out", "/sys/x.toml"], "--out /sys/x.toml"),
    (["replay", "NOLOG.csv", "--out", "FILE/x.csv"], "is not a directory"),
    (["emulate", "static", "--out", "/proc/a.csv"], "--out /proc/a.csv"),
    (["emulate", "--all", "/proc/logs"], "--all /proc/logs"),
    (["optimise", "NOLOG.csv", "--out", "/proc/best.toml"], "--out /proc/best.toml"),
])
def test_7_unwritable_outputs_are_refused_before_any_work(tmp_path, command, shown):
    (tmp_path / "FILE").write_text("a file, not a directory")
    before = checksums(tmp_path)
    # NOLOG.csv does not exist: an error about the output proves it came before reading the log
    t0 = time.monotonic()
    code, out, err = yawtune(*command, cwd=tmp_path)
    one_line(code, err, 2, contains=(shown, "cannot write"))
    assert "NOLOG" not in err and out == "" and checksums(tmp_path) == before
    assert time.monotonic() - t0 < 30


@needs_unshare
def test_7_read_only_directory_is_refused_before_any_work(tmp_path, victim):
    ro = tmp_path / "ro"
    ro.mkdir()
    before = checksums(tmp_path)
    code, out, err = in_readonly_mount(ro, "replay", victim, "-f", "gyro", "--out", ro / "r.csv")
    one_line(code, err, 2, contains=(f"--out {ro / 'r.csv'}", "Read-only file system"))
    code, out, err = in_readonly_mount(ro, "emulate", "static", "--out", ro / "e.csv")
    one_line(code, err, 2, contains=(f"--out {ro / 'e.csv'}", "Read-only file system"))
    assert checksums(tmp_path) == before and not list(ro.iterdir())


# -- 9. numba cache fallback ----------------------------------------------------------------------------
@needs_unshare
def test_9_read_only_install_with_unwritable_home_still_runs(tmp_path):
    pkg = tmp_path / "install"
    shutil.copytree(REPO / "yawtune", pkg / "yawtune", ignore=shutil.ignore_patterns("__pycache__"))
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    before = checksums(LOGS / "static.csv")
    cmd = (f"mount --bind -o ro '{pkg}' '{pkg}' && {sys.executable} -m yawtune replay '{LOGS / 'static.csv'}' "
           "-f thesis --json")
    e = env(PYTHONPATH=str(pkg), HOME="/proc/no-home", TMPDIR=str(tmp))
    e.pop("NUMBA_CACHE_DIR", None)
    e.pop("XDG_CACHE_HOME", None)
    p = subprocess.run(["unshare", "-m", "--propagation", "private", "sh", "-c", cmd], cwd=tmp_path, env=e,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0 and "Traceback" not in p.stderr and p.stderr == "", p.stderr
    assert json.loads(p.stdout)["results"][0]["label"] == "thesis[firmware]"
    cache = tmp / f"yawtune-numba-cache-{os.getuid()}"
    assert cache.is_dir() and any(cache.rglob("*.nbi")), "the kernels were cached in the temporary directory"
    assert not list((pkg / "yawtune").rglob("__pycache__"))  # nothing written into the install
    assert checksums(LOGS / "static.csv") == before


@pytest.mark.parametrize("args, contains", [
    (["optimise", "LOG", "-n", "6", "--study", "s", "--storage", "s.db", "--out", "s.db"], "is the study storage"),
    (["optimise", "LOG", "-n", "6", "--study", "s", "--storage", "s.db", "--out", "hard.db"],
     "is the study storage s.db"),
    (["optimise", "LOG", "-n", "6", "--study", "s", "--storage", "journal:s.log", "--out", "s.log"],
     "is the study storage"),
    (["optimise", "LOG", "-n", "6", "--study", "s", "--storage", "s.log", "--out", "link.log"],
     "is the study storage s.log"),
    (["study", "export", "s", "--storage", "s.db", "--out", "s.db"], "is the study storage"),
    (["study", "export", "s", "--storage", "s.log", "--out", "link.log"], "is the study storage s.log"),
    (["study", "export", "s", "--storage", "s.db", "--out", "hard.db"], "is the study storage s.db"),
])
def test_19_1_an_output_that_is_the_study_storage_is_refused(outputs_dir, args, contains):
    d = outputs_dir
    before = snapshot(d)
    args = [DATA / "small_de.csv" if a == "LOG" else a for a in args]
    code, out, err = yawtune(*args, cwd=d)
    one_line(code, err, 2, contains=(f"--out {args[-1]}", contains, "give another file name"))
    assert snapshot(d) == before


@pytest.mark.parametrize("args", [
    ["params", "export", "mine.toml", "--out", "mine.toml"],
    ["params", "export", "mine.toml", "--out", "hard.toml"],
    ["params", "export", "link.toml", "--out", "mine.toml"],
    ["params", "export", "mine.toml", "--format", "toml", "--out", "./link.toml"],
    ["params", "--params", "mine.toml", "--out", "hard.toml"],
])
def test_19_1_an_output_that_is_an_input_of_the_command_is_refused(outputs_dir, args):
    d = outputs_dir
    before = snapshot(d)
    code, out, err = yawtune(*args, cwd=d)
    one_line(code, err, 2, contains=(f"--out {Path(args[-1])}", "is the input", "give another file name"))
    assert snapshot(d) == before and out == ""


@pytest.mark.parametrize("args", [
    ["params", "export", "mine.toml", "--out", "OUT"],
    ["params", "--preset", "tab6", "--out", "OUT"],
    ["study", "export", "s", "--storage", "s.db", "--out", "OUT"],
    ["replay", "LOG", "-f", "gyro", "--out", "OUT"],
    ["calibrate", "LOG", "--method", "minmax", "--gyro-bias", "0,0,0", "--out", "OUT"],
    ["emulate", "static", "--duration", "2", "--out", "OUT"],
    ["optimise", "LOG", "-n", "6", "--study", "s", "--storage", "s.db", "--out", "OUT"],
])
@pytest.mark.parametrize("target, kind", [("fifo", "a FIFO"), ("null", "a character device"),
                                          ("stdout", "a FIFO")])
def test_19_1_an_output_that_is_not_a_regular_file_is_refused_and_left_as_it_is(outputs_dir, args, target, kind):
    d = outputs_dir
    if not (d / target).exists() and not (d / target).is_symlink():
        pytest.skip("mknod needs root")
    target_name = target
    if args[0] in ("replay", "emulate"):  # they want a .csv name: a link of that name to it
        target_name = target + ".csv"
        (d / target_name).symlink_to(target)
    before = snapshot(d)
    args = [DATA / "small_de.csv" if a == "LOG" else target_name if a == "OUT" else a for a in args]
    code, out, err = yawtune(*args, cwd=d)
    one_line(code, err, 2, contains=(f"--out {target_name}", f"it is {kind}, not a regular file"))
    assert snapshot(d) == before


def test_19_1_an_output_through_a_symlink_writes_its_target_and_keeps_the_link(outputs_dir):
    d = outputs_dir
    (d / "real.toml").write_text("old\n")
    (d / "to_real.toml").symlink_to("real.toml")
    code, out, err = yawtune("params", "--preset", "tab6", "--out", "to_real.toml", cwd=d)
    assert code == 0 and err == "", err
    assert os.readlink(d / "to_real.toml") == "real.toml"
    assert "\nth_gyro = 0.2\n" in (d / "real.toml").read_text()  # tab6's, where the link leads
    assert not list(d.glob(".*.tmp"))


# -- 19.5 late errors and stale files --------------------------------------------------------------------
@pytest.mark.parametrize("case, contains", [
    ("bad-log", "bad.csv: no column is recognised"),
    ("truncated-broad", "02_t.hdf5: not a readable HDF5 file"),
    ("broad-without-movement", "01_m.hdf5: no 'movement' dataset"),
    ("proc-out", "--out /proc/x.pdf: cannot write"),
    ("figures-a-file", "--out r/figures/00_title.png: cannot write"),
    ("fifo-log", "--logs fifo.csv: is not a regular file"),
])
def test_19_5_report_refuses_bad_inputs_and_outputs_before_any_work(tmp_path, case, contains):
    args = ["report", "--quick", "--out", "r/e.pdf"]
    if case == "bad-log":
        (tmp_path / "bad.csv").write_text("garbage;x\n1;2\n", encoding="utf-8")
        args += ["--logs", "bad.csv"]
    elif case == "truncated-broad":
        (tmp_path / "br").mkdir()
        _broad_like(tmp_path / "br" / "01_ok.hdf5")
        (tmp_path / "br" / "02_t.hdf5").write_bytes((tmp_path / "br" / "01_ok.hdf5").read_bytes()[:3000])
        args += ["--broad", "br"]
    elif case == "broad-without-movement":
        (tmp_path / "br").mkdir()
        _broad_like(tmp_path / "br" / "01_m.hdf5", movement=None)
        args += ["--broad", "br"]
    elif case == "proc-out":
        args[-1] = "/proc/x.pdf"
    elif case == "figures-a-file":
        (tmp_path / "r").mkdir()
        (tmp_path / "r" / "figures").write_text("a file where the PNGs would go\n")
    else:
        os.mkfifo(tmp_path / "fifo.csv")
        args += ["--logs", "fifo.csv"]
    before = snapshot(tmp_path)
    t0 = time.monotonic()
    code, out, err = yawtune(*args, cwd=tmp_path)
    one_line(code, err, 2, contains=contains)
    assert time.monotonic() - t0 < 30, "refused only after the work"  # the report's work takes > 30 s here
    assert snapshot(tmp_path) == before


def test_19_5_png_set_moves_the_figures_after_the_file_and_keeps_the_old_set_on_an_error(tmp_path):
    from yawtune.fileio import png_set, write_atomic

    figs = tmp_path / "figures"
    figs.mkdir()
    (figs / "00_old.png").write_bytes(b"old 0")
    (figs / "07_gone.png").write_bytes(b"old 7: a page the new set has not")
    (figs / "notes.txt").write_text("the user's own file")
    before = snapshot(tmp_path)
    with pytest.raises(KeyboardInterrupt), png_set(figs) as staging:
        (staging / "00_old.png").write_bytes(b"new 0")
        raise KeyboardInterrupt  # Ctrl-C before the PDF was written
    assert snapshot(tmp_path) == before  # the earlier set, whole, and no staging directory
    with png_set(figs) as staging:
        (staging / "00_old.png").write_bytes(b"new 0")
        (staging / "01_new.png").write_bytes(b"new 1")
        write_atomic(tmp_path / "e.pdf", b"%PDF new")
        assert not (figs / "01_new.png").exists()  # not before the block ends (the PDF is written)
    assert sorted(p.name for p in figs.iterdir()) == ["00_old.png", "01_new.png", "notes.txt"]
    assert (figs / "00_old.png").read_bytes() == b"new 0"


def test_19_5_an_interrupted_first_set_leaves_no_empty_figures_directory(tmp_path):
    from yawtune.fileio import png_set

    figs = tmp_path / "reports" / "figures"
    (tmp_path / "reports").mkdir()
    with pytest.raises(KeyboardInterrupt), png_set(figs) as staging:
        (staging / "00_title.png").write_bytes(b"new 0")
        raise KeyboardInterrupt  # Ctrl-C while the first report there was written
    assert list((tmp_path / "reports").iterdir()) == []  # as it was: the set made figures/, and took it back
    with png_set(figs) as staging:
        (staging / "00_title.png").write_bytes(b"new 0")
    assert [p.name for p in figs.iterdir()] == ["00_title.png"]


def test_19_5_temporaries_of_a_killed_writer_are_removed_by_the_next_write(tmp_path):
    from yawtune.fileio import png_set, write_atomic

    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead = int(gone.stdout)  # a process that has ended, as kill -9 leaves one
    figs = tmp_path / "figures"
    figs.mkdir()
    (tmp_path / f".e.pdf.{dead}.0123abcd.tmp").write_bytes(b"half a PDF")
    (tmp_path / f".e.pdf.{os.getpid()}.0123abcd.tmp").write_bytes(b"a living writer's")
    (tmp_path / f".other.pdf.{dead}.0123abcd.tmp").write_bytes(b"another file's")
    (figs / f".png-set.{dead}.0123abcd.tmp").mkdir()
    (figs / f".png-set.{dead}.0123abcd.tmp" / "00_x.png").write_bytes(b"half a set")
    with png_set(figs):
        write_atomic(tmp_path / "e.pdf", b"%PDF")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["e.pdf", "figures", f".e.pdf.{os.getpid()}.0123abcd.tmp", f".other.pdf.{dead}.0123abcd.tmp"])
    assert list(figs.iterdir()) == []
