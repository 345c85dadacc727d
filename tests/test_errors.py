"""YawtuneError's param mechanism: the library speaks Python's words, the CLI its flags."""

from __future__ import annotations

import ast
import pickle
import re
from pathlib import Path

import pytest
import typer

from yawtune import tuning
from yawtune.cli import app, flag_of
from yawtune.errors import YawtuneError

PACKAGE = Path(__file__).resolve().parents[1] / "yawtune"

# Messages that still name a flag in the library: existing tests pin these library
# messages word for word (tests/test_i8quatplay.py, tests/test_broad.py), so they stay.
PINNED = {
    "io/i8quatplay/plan.py": {"--mapping"},
    "io/i8quatplay/reader.py": {"--fix-gaps"},
    "io/__init__.py": {"--mapping", "--rate", "--fix-gaps"},
    "log.py": {"--fix-gaps"},
}
FLAG = re.compile(r"--[a-z][a-z-]*")


def test_value_form_reads_as_python_in_the_library_and_as_the_flag_in_the_cli():
    exc = YawtuneError("give at least 1", param="trials", value=0)
    assert str(exc) == "trials = 0: give at least 1"
    assert exc.param == "trials"
    assert exc.render(flag_of) == "--trials 0: give at least 1"


def test_placeholders_name_the_parameter_and_the_others_it_mentions():
    exc = YawtuneError("{sampler} cmaes optimises one objective; use tpe or random with {second}",
                       param="sampler", also=("second",))
    assert str(exc) == "sampler cmaes optimises one objective; use tpe or random with second"
    assert exc.render(flag_of) == "--sampler cmaes optimises one objective; use tpe or random with --second-objective"
    # braces that are not a named parameter are left alone
    assert str(YawtuneError("a {dict}", param="x")) == "a {dict}"
    assert str(YawtuneError("plain message")) == "plain message"


def test_flag_table():
    assert flag_of("trials") == "--trials"
    assert flag_of("train_seeds") == "--train-seeds"
    assert flag_of("filter_name") == "--filter"
    assert flag_of("items") == "--param"
    assert flag_of("paths") == "LOGS"


def test_param_survives_pickling():
    """Worker processes send their YawtuneError to the parent, which raises it for the CLI."""
    exc = pickle.loads(pickle.dumps(YawtuneError("choose a, b", param="objective", value="'x'")))
    assert exc.param == "objective" and exc.render(flag_of) == "--objective 'x': choose a, b"


def test_the_tuner_raises_with_its_parameter_names():
    with pytest.raises(YawtuneError) as info:
        tuning.optimise([], [], trials=0)
    assert info.value.param == "trials" and str(info.value) == "trials = 0: give at least 1"
    with pytest.raises(YawtuneError) as info:
        tuning.parse_space(["th_gyro=2:1"])
    assert info.value.param == "items"
    assert str(info.value) == "items = 'th_gyro=2:1': empty range; LOW must be below HIGH"
    assert info.value.render(flag_of) == "--param 'th_gyro=2:1': empty range; LOW must be below HIGH"
    with pytest.raises(YawtuneError) as info:
        tuning.get_suite("thesis").with_changes(holdout=list(tuning.THESIS_SUITE.scenarios))
    assert str(info.value) == "holdout names every scenario: nothing would be left to train on"


def _messages(tree: ast.AST):
    """(line, text, param names) of every YawtuneError(...) call: its string pieces
    and the names of its param=/also= keywords."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", getattr(node.func, "attr", None)) == "YawtuneError":
            texts = [n.value for a in node.args for n in ast.walk(a)
                     if isinstance(n, ast.Constant) and isinstance(n.value, str)]
            names = [n.value for k in node.keywords if k.arg in ("param", "also") for n in ast.walk(k.value)
                     if isinstance(n, ast.Constant) and isinstance(n.value, str)]
            yield node.lineno, " ".join(texts), names


def _library_modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        if not rel.startswith("cli/"):  # the command line names its flags
            yield rel, ast.parse(path.read_text(encoding="utf-8"))


def test_no_library_message_names_a_cli_flag():
    found = []
    for rel, tree in _library_modules():
        for line, text, _ in _messages(tree):
            found += [f"{rel}:{line}: {flag}" for flag in FLAG.findall(text) if flag not in PINNED.get(rel, ())]
        # flags kept apart from the message (a tuple of option names) count too
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and FLAG.fullmatch(node.value) \
                    and node.value not in PINNED.get(rel, ()):
                found.append(f"{rel}:{node.lineno}: {node.value}")
    assert not found, "library messages naming CLI flags:\n" + "\n".join(found)


def test_every_parameter_a_message_names_is_an_option_of_the_cli():
    command = typer.main.get_command(app)
    shown = set()

    def walk(cmd):
        for p in cmd.params:
            shown.update(p.opts)
            shown.add(p.name.upper())
        for sub in getattr(cmd, "commands", {}).values():
            walk(sub)

    walk(command)
    names = {name for _, tree in _library_modules() for _, _, ns in _messages(tree) for name in ns}
    assert {"trials", "items", "second", "storage", "clean", "checkpoints"} <= names
    assert not [n for n in names if flag_of(n) not in shown], sorted(n for n in names if flag_of(n) not in shown)
