"""Start-up: the commands that only parse, list or complete load neither pandas
nor numba. Shell completion runs the program on every TAB, so each of these costs a
person a wait. Each case runs in a fresh interpreter and reads its ``sys.modules``;
the time itself is measured by ``benchmarks/bench_startup.py``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("pandas", "numba", "matplotlib", "scipy")

# runs the CLI as the `yawtune` script does, then prints the heavy modules that were loaded
_PROBE = """
import json, sys
argv = json.loads(sys.argv[1])
heavy = json.loads(sys.argv[2])
def report():
    sys.__stdout__.write("\\nLOADED " + json.dumps([m for m in heavy if m in sys.modules]) + "\\n")
if argv is None:
    import yawtune.cli
    report()
else:
    import atexit
    atexit.register(report)
    sys.argv = ["yawtune", *argv]
    from yawtune.cli import main
    main()
"""


def _loaded(argv: list[str] | None, heavy=HEAVY, env: dict | None = None, cwd: Path = REPO) -> tuple[list[str], str]:
    """(the heavy modules loaded, the output) of ``yawtune argv`` (None: ``import yawtune.cli``)."""
    proc = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(argv), json.dumps(list(heavy))],
                          capture_output=True, text=True, cwd=cwd, timeout=120,
                          env={**os.environ, "COLUMNS": "80", **(env or {})})
    marker = [line for line in proc.stdout.splitlines() if line.startswith("LOADED ")]
    assert marker, f"no report from the probe: {proc.stdout!r} {proc.stderr!r}"
    return json.loads(marker[-1][len("LOADED "):]), proc.stdout + proc.stderr


@pytest.mark.parametrize("argv", [
    None,
    ["--help"],
    ["replay", "--help"],
    ["params"],
    ["params", "--preset", "tab6"],
    ["scenarios"],
    ["scenarios", "static_magnet"],
    ["repaly", "logs/static_magnet.csv"],  # a typo of a command
    ["replay", "--filtr", "thesis", "logs/static_magnet.csv"],  # a typo of an option
    ["optimise", "--trials", "many"],  # a value that does not parse
], ids=lambda a: "import yawtune.cli" if a is None else " ".join(a))
def test_commands_that_only_parse_or_list_load_neither_pandas_nor_numba(argv):
    loaded, out = _loaded(argv)
    assert loaded == [], f"`yawtune {' '.join(argv or [])}` loaded {loaded}:\n{out}"


def test_study_list_reads_its_storage_without_pandas_or_numba(tmp_path):
    loaded, out = _loaded(["study", "list", "--storage", str(tmp_path / "none.db")])
    assert "no study storage" in out
    assert loaded == [], out


def test_shell_completion_loads_neither_pandas_nor_numba():
    loaded, out = _loaded([], env={"_YAWTUNE_COMPLETE": "complete_bash", "COMP_WORDS": "yawtune rep",
                                   "COMP_CWORD": "1"})
    assert out.split()[:2] == ["replay", "report"], out
    assert loaded == []


def test_a_replay_loads_what_it_needs():
    # the probe itself is sound: a command that runs the filter does load both
    loaded, out = _loaded(["replay", "logs/static_magnet.csv", "-f", "thesis", "--json"])
    assert '"filter": "thesis"' in out
    assert {"pandas", "numba"} <= set(loaded)


def test_the_package_names_load_on_first_use():
    code = ("import sys, yawtune\n"
            "assert 'pandas' not in sys.modules and 'numba' not in sys.modules\n"
            "from yawtune import replay, load_log, PreparedLog, FilterParams, YawtuneError\n"
            "import yawtune.replay\n"
            "assert callable(replay) and replay.__module__ == 'yawtune.replay', replay\n"
            "assert yawtune.replay is replay\n"  # the function, not the submodule of the same name
            "r = replay(load_log('logs/static_magnet.csv'), filters=['thesis'])\n"
            "print(type(r).__name__, sorted(set(yawtune.__all__) - set(dir(yawtune))))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["ReplayResult", "[]"]
