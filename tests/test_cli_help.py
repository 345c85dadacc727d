"""Help text a person reads: every command and sub-command, at 80 columns.

No type names (typer prints ``<bool>`` beside flags and ``<list[Path]>`` beside arguments
unless told otherwise), one argument style (upper-case names), an example in each
command's help, and typer's shell completion.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import typer

from yawtune.cli import app

REPO = Path(__file__).resolve().parents[1]


def _commands(group, prefix: tuple[str, ...] = ()):
    """Every command path of the CLI: (), ("replay",), ("study", "list"), … (a group's
    ``commands`` maps names to commands, and to groups for sub-apps)."""
    yield prefix
    for name, cmd in sorted(group.commands.items()):
        if getattr(cmd, "commands", None):
            yield from _commands(cmd, (*prefix, name))
        else:
            yield (*prefix, name)


COMMANDS = list(_commands(typer.main.get_command(app)))


def test_the_walk_finds_every_command():
    names = {" ".join(c) for c in COMMANDS}
    assert {"replay", "optimise", "scenarios", "columns", "study list", "study show", "study export", "params",
            "params export", "benchmark broad", "emulate", "calibrate"} <= names


@pytest.mark.parametrize("path", COMMANDS, ids=lambda c: " ".join(c) or "yawtune")
def test_help_has_no_type_names_and_an_example(run, path, monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")  # typer draws help on a console of its own, sized from COLUMNS
    code, out, err = run(*path, "--help")
    assert code == 0, err
    for bad in ("<bool>", "list[", "<str>", "<int>", "<float>", "<path>", "<Path>"):
        assert bad not in out, (path, bad)
    assert not re.search(r"<[a-z]+(\[[a-zA-Z]+\])?>", out), out
    lines = out.splitlines()
    assert max(len(line) for line in lines) <= 80
    usage = next(line for line in lines if "Usage:" in line)
    # one argument style: positional arguments are upper-case names (LOG, LOGS..., NAME, FILE, DIR)
    assert not re.search(r"\[[a-z]+\]|\{[A-Za-z]+\}|<[a-z]+>", usage), usage
    if path and path not in (("study",), ("benchmark",)):  # the groups list their commands
        assert "Example: yawtune " + " ".join(path) in " ".join(out.split()), path


def test_shell_completion_is_typers_own():
    env = dict(os.environ, PYTHONPATH=str(REPO), COLUMNS="80")
    r = subprocess.run([sys.executable, "-m", "yawtune", "--help"], capture_output=True, text=True, env=env,
                       timeout=60)
    assert "--install-completion" in r.stdout and "--show-completion" in r.stdout
