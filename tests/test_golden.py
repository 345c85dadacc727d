"""Golden-file tests of the command line (in the style of pyulog's tests).

Each case runs ``python -m yawtune …`` on a small committed log from ``tests/data/``
(written by ``tests/data/make_data.py``) and compares what it prints — exactly, after
replacing the repository path by ``<repo>`` and stripping trailing blanks — with the
file of the same name in ``tests/golden/``. The filter is deterministic, so every float
in the JSON must match to the last digit; a change of any number is a change of
behaviour that has to be looked at and then accepted by regenerating:

    python tests/test_golden.py            # or: YAWTUNE_REGEN_GOLDEN=1 pytest tests/test_golden.py

An argument ``<synthetic BROAD: N trials>`` is a directory of N small BROAD-shaped trials
that ``tests/broad_synthetic.py`` writes for the run (the same files every time), so that
``benchmark broad`` is seen at 2, 7 and 39 trials without the real data.

Cases in :data:`IN_TMP` run in a fresh temporary directory that holds a copy of the log (and its sidecar), so
that what they print (the storage URL, the rerun command) names only relative paths: the
``optimise`` case with one worker and ``--seed`` repeats exactly, and ``study show`` reads the
study that the same ``optimise`` command line writes first. Their one clock-dependent line
(``N trials in S s (R trials/s)``) is masked in every case.

Cases named ``*_80.*`` run at ``COLUMNS=80`` (the width rich uses for piped output too), the
others at 100; every line of an 80-column case must fit 80 columns.

and reviewing ``git diff tests/golden``.
"""

from __future__ import annotations

import atexit
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
GOLDEN = REPO / "tests" / "golden"
REGEN = os.environ.get("YAWTUNE_REGEN_GOLDEN") == "1"

# golden file name -> command line (paths relative to the repository)
CASES: dict[str, list[str]] = {
    "columns_small_de.txt": ["columns", "tests/data/small_de.csv"],
    "columns_framed_en.txt": ["columns", "tests/data/framed_en.csv"],
    "columns_headerless.txt": ["columns", "tests/data/headerless.csv", "--mapping", "tests/data/headerless.toml"],
    "columns_framed_en.json": ["columns", "tests/data/framed_en.csv", "--json"],
    "replay_small_de.txt": ["replay", "tests/data/small_de.csv"],
    "replay_small_de.json": ["replay", "tests/data/small_de.csv", "--json"],
    "replay_framed_en.json": ["replay", "tests/data/framed_en.csv", "--json", "-f", "thesis", "-f", "concept1",
                              "--preset", "tab5", "--preset", "tab6", "--set", "mean_size=50"],
    "replay_headerless_clean.json": ["replay", "tests/data/headerless.csv", "--mapping", "tests/data/headerless.toml",
                                     "--json", "-f", "thesis", "-f", "gyro", "--clean", "0:1,2:3"],
    # an 80-column terminal (or output piped, which rich renders at 80): every line must fit
    "replay_small_de_80.txt": ["replay", "tests/data/small_de.csv"],
    "replay_small_de_wide_80.txt": ["replay", "tests/data/small_de.csv", "--wide"],
    "replay_framed_en_80.txt": ["replay", "tests/data/framed_en.csv", "-p", "tab4", "-p", "tab6"],
    "columns_framed_en_80.txt": ["columns", "tests/data/framed_en.csv"],
    "columns_small_de_80.txt": ["columns", "tests/data/small_de.csv"],
    "scenarios_80.txt": ["scenarios"],
    "scenarios_static_magnet_80.txt": ["scenarios", "static_magnet"],
    "params_80.txt": ["params"],
    "params_tab6_80.txt": ["params", "--preset", "tab6"],
    "calibrate_quad_calibration_80.txt": ["calibrate", "logs/quad_calibration.csv", "--method", "minmax"],
    # BROAD's own size is 39 trials (23 undisturbed, 16 with a magnetic disturbance)
    "benchmark_broad_2_80.txt": ["benchmark", "broad", "<synthetic BROAD: 2 trials>"],
    "benchmark_broad_7_80.txt": ["benchmark", "broad", "<synthetic BROAD: 7 trials>"],
    "benchmark_broad_39_80.txt": ["benchmark", "broad", "<synthetic BROAD: 39 trials>"],
    "benchmark_broad_7_wide_80.txt": ["benchmark", "broad", "<synthetic BROAD: 7 trials>", "--wide"],
    # cross-validation: one worker and a seed repeat the folds' studies and the study exactly
    "optimise_cv_80.txt": ["optimise", "--suite", "thesis", "--scenario", "static", "--scenario", "rotations",
                           "--duration", "10", "--train-seeds", "1,2", "--heldout-seeds", "101", "--trials", "8",
                           "--seed", "1", "--cv", "4", "--storage", "s.db", "--study", "cv",
                           "--out", "cv.toml", "--no-progress"],
}
# a seeded one-worker study: the same trials, values and table on every run
_OPTIMISE = ["optimise", "small_de.csv", "--trials", "6", "--seed", "1", "--workers", "1", "--no-progress",
             "--storage", "sqlite:///study.db", "--study", "g", "--out", "g.toml"]
#: cases run in a fresh temporary directory: name -> (files copied into it, commands run before)
IN_TMP: dict[str, tuple[list[str], list[list[str]]]] = {
    "optimise_small_de_seed_80.txt": (["tests/data/small_de.csv", "tests/data/small_de.json"], []),
    "study_show_80.txt": (["tests/data/small_de.csv", "tests/data/small_de.json"], [_OPTIMISE]),
    "optimise_cv_80.txt": ([], []),
}
CASES["optimise_small_de_seed_80.txt"] = _OPTIMISE
CASES["study_show_80.txt"] = ["study", "show", "g", "--storage", "sqlite:///study.db"]
#: cases whose output may be wider than their terminal (asked for with --wide)
WIDE = {"replay_small_de_wide_80.txt", "benchmark_broad_7_wide_80.txt"}
#: cases whose stderr is a progress report, which depends on how fast the machine is: it
#: is checked to be only that, and left out of the golden file
PROGRESS = {n: re.compile(r"BROAD trials: \d+/\d+ .*") for n in CASES if n.startswith("benchmark_broad_")}
SYNTHETIC_BROAD = re.compile(r"<synthetic BROAD: (\d+) trials>")
#: the one line of ``optimise`` that depends on how fast the machine is
TIMING = re.compile(r"^\d+ trials in [\d.]+ s \([\d.]+ trials/s\)$", re.MULTILINE)
_synthetic_dirs: dict[int, Path] = {}


def synthetic_broad(count: int) -> Path:
    """A directory of ``count`` synthetic BROAD trials, written once per run."""
    if count not in _synthetic_dirs:
        sys.path.insert(0, str(REPO / "tests"))
        from broad_synthetic import write_trials

        root = Path(tempfile.mkdtemp(prefix="yawtune-broad-"))
        atexit.register(shutil.rmtree, root, ignore_errors=True)
        _synthetic_dirs[count] = write_trials(root / f"{count}_trials", count)
    return _synthetic_dirs[count]


def width_of(name: str) -> int:
    """The terminal width a case runs at: 80 for ``*_80.*``, else 100."""
    return 80 if name.rsplit(".", 1)[0].endswith("_80") else 100


def run_cli(args: list[str], columns: int = 100, cwd: Path = REPO) -> tuple[int, str, str]:
    args = [str(synthetic_broad(int(m[1]))) if (m := SYNTHETIC_BROAD.fullmatch(a)) else a for a in args]
    env = {k: v for k, v in os.environ.items()
           if k not in ("FORCE_COLOR", "NO_COLOR", "TTY_COMPATIBLE", "TTY_INTERACTIVE", "COLUMNS", "LINES")}
    env.update(PYTHONPATH=str(REPO) + os.pathsep + env.get("PYTHONPATH", ""), COLUMNS=str(columns), LINES="40")
    p = subprocess.run([sys.executable, "-m", "yawtune", *args], cwd=cwd, env=env, capture_output=True,
                       text=True, encoding="utf-8", timeout=120)
    return p.returncode, p.stdout, p.stderr


def normalise(text: str) -> str:
    text = text.replace(str(REPO) + os.sep, "<repo>/").replace(str(REPO), "<repo>")
    text = TIMING.sub("<N trials in T s>", text)
    return "\n".join(line.rstrip() for line in text.splitlines()) + "\n"


def render(name: str, args: list[str]) -> str:
    """What the golden file holds: the output, and for text cases a header and stderr."""
    if name in IN_TMP:
        files, before = IN_TMP[name]
        with tempfile.TemporaryDirectory(prefix="yawtune-golden-") as tmp:
            for f in files:
                shutil.copy(REPO / f, tmp)
            for command in before:
                code, out, err = run_cli(command, width_of(name), Path(tmp))
                assert code == 0, (command, out, err)
            code, out, err = run_cli(args, width_of(name), Path(tmp))
    else:
        code, out, err = run_cli(args, width_of(name))
    assert "Traceback" not in err, err
    if name.endswith(".json"):
        assert code == 0 and err == "", (code, err)
        return normalise(out)
    text = f"$ yawtune {' '.join(args)}\n{out}"
    if name in PROGRESS:  # the progress lines left out, the warnings kept
        lines = err.splitlines()
        progress = [line for line in lines if PROGRESS[name].fullmatch(line)]
        assert progress, err
        err = "".join(f"{line}\n" for line in lines if line not in progress)
    if err:
        text += f"--- stderr\n{err}"
    return normalise(text + f"--- exit {code}\n")


#: cases that take more than a few seconds (the optimiser's cross-validation: 5 studies)
SLOW = {"optimise_cv_80.txt"}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n for n in sorted(CASES)])
def test_golden(name):
    got = render(name, CASES[name])
    path = GOLDEN / name
    if REGEN:
        GOLDEN.mkdir(exist_ok=True)
        path.write_text(got, encoding="utf-8")
    assert path.exists(), f"{path} is missing: run `python tests/test_golden.py` to create it"
    want = path.read_text(encoding="utf-8")
    assert got == want, f"output of `yawtune {' '.join(CASES[name])}` changed; if intended, regenerate (see module doc)"
    if name.endswith(".json"):
        obj = json.loads(want)
        assert obj  # the golden file is a real result, not an empty object
        if name.startswith("replay_"):
            assert all(isinstance(r["scores"]["rmse"], float) for r in obj["results"])


@pytest.mark.parametrize("name", sorted(n for n in CASES if width_of(n) == 80 and n not in WIDE))
def test_80_column_output_fits_80_columns(name):
    """What a person at an 80-column terminal (or a pipe) sees: no line is wider."""
    text = (GOLDEN / name).read_text(encoding="utf-8")
    # the first line is the command that ran (the golden's header), not what it printed
    wide = [line for line in text.splitlines()[1:] if len(line) > 80]
    assert not wide, f"{name}: {len(wide)} line(s) over 80 columns, e.g. {wide[0]!r}"


def test_every_golden_file_has_a_case():
    """A golden file without a command is a stale leftover."""
    assert sorted(p.name for p in GOLDEN.iterdir()) == sorted(CASES)


if __name__ == "__main__":
    GOLDEN.mkdir(exist_ok=True)
    for stale in set(p.name for p in GOLDEN.iterdir()) - set(CASES):
        (GOLDEN / stale).unlink()
        print(f"removed tests/golden/{stale}")
    for name, args in CASES.items():
        (GOLDEN / name).write_text(render(name, args), encoding="utf-8")
        print(f"wrote tests/golden/{name}")
