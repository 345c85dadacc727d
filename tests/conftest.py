import os
import sys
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
