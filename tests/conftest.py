import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
BROAD_DIR = SHARED / "data" / "broad"


@pytest.fixture
def broad_dir():
    """The BROAD benchmark trials, which live outside the repository."""
    if not BROAD_DIR.is_dir():
        pytest.skip(f"BROAD benchmark data not found at {BROAD_DIR} (only present beside the project checkout)")
    return BROAD_DIR


os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture
def run(capsys, monkeypatch):
    """run("replay", "x.csv", …) -> (exit status, stdout, stderr), through cli.main()."""
    from yawtune import cli

    # the width rich gives piped output, whatever COLUMNS the shell running pytest has
    # (the 80-column tests hold in any terminal)
    monkeypatch.setattr(cli.console, "width", 80)
    monkeypatch.setattr(cli.err_console, "width", 80)

    def _run(*args):
        monkeypatch.setattr(sys, "argv", ["yawtune", *map(str, args)])
        capsys.readouterr()
        code = 0
        try:
            cli.main()
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        out, err = capsys.readouterr()
        return code, out, err

    return _run


#: Modules whose tests each start ``python -m yawtune`` processes, run multi-process studies
#: or build a report (seconds to a minute each): marked ``slow``, so that
#: ``pytest -m "not slow"`` is the quick loop of the library's own tests (under 90 s on 2
#: cores) while the full suite (the README's command, CI) runs everything.
SLOW_MODULES = {"test_journeys", "test_report", "test_dashboard", "test_tuning",
                "test_tuning_batched", "test_startup", "test_interrupts", "test_cli_help"}
#: folders whose every test starts ``python -m yawtune`` processes (the reliability cases)
SLOW_FOLDERS = {"reliability"}
#: single subprocess cases elsewhere (the goldens start one process each)
SLOW_FUNCTIONS = {"test_golden", "test_bad_input_at_the_process_boundary",
                  "test_benchmark_39_trials_fit_80_columns_whole", "test_variants_from_toml_and_the_cli"}


#: Module fixtures that take seconds each (a report, a PostgreSQL server, studies): the tests
#: using one run in one xdist worker (``--dist loadgroup`` in pyproject.toml), so that it is
#: built once, not once in every worker that happens to get one of its tests.
SHARED_FIXTURES = {"quick_pdf", "postgres_url", "optimised", "study_db", "studies", "fresh"}


def pytest_collection_modifyitems(config, items):
    slow = pytest.mark.slow
    for item in items:
        path = Path(str(item.fspath))
        if (path.stem in SLOW_MODULES or path.parent.name in SLOW_FOLDERS
                or getattr(item, "originalname", item.name) in SLOW_FUNCTIONS):
            item.add_marker(slow)
        shared = sorted(SHARED_FIXTURES.intersection(getattr(item, "fixturenames", ())))
        if shared:
            item.add_marker(pytest.mark.xdist_group(f"{path.stem}:{shared[0]}"))


def _xdist_controller(config) -> bool:
    """Whether this process is pytest-xdist's controller, about to start worker processes."""
    return (config.pluginmanager.hasplugin("xdist") and not hasattr(config, "workerinput")
            and bool(getattr(config.option, "numprocesses", 0)) and not config.option.collectonly)


def pytest_configure(config):
    """The controller compiles the numba kernels into their cache (tests/warm_kernels.py)
    before the workers start: they then load them, instead of each compiling the same
    kernels at the same moment on a fresh install. In a process of its own, with the
    environment the workers get, so that it fills the cache they read."""
    if not _xdist_controller(config):
        return
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, str(REPO / "tests" / "warm_kernels.py")], capture_output=True, text=True,
                         check=False, timeout=900)
    took = time.perf_counter() - t0
    if res.returncode != 0:  # the tests that need a kernel will say what is wrong
        last = (res.stderr.strip().splitlines() or ["?"])[-1]
        print(f"conftest: warming the numba kernels failed after {took:.0f} s: {last}", file=sys.stderr)
