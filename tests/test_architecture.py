"""The architecture as checks: Optuna's private modules are reached from one module
only, and no module of the package imports one of the layers above its own (``lint-imports``
with pyproject.toml's contract; CI runs it too)."""

from __future__ import annotations

import ast
import re
import shutil
import subprocess
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "yawtune"
OPTUNA_DOOR = PACKAGE / "tuning" / "_optuna_rdb.py"


def _private_optuna_imports(path: Path) -> list[str]:
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        found += [f"{path.relative_to(PACKAGE)}:{node.lineno}: {n}" for n in names
                  if n.startswith("optuna") and any(part.startswith("_") for part in n.split("."))]
    return found


def test_only_the_optuna_door_imports_optuna_internals():
    found = [f for p in PACKAGE.rglob("*.py") if p != OPTUNA_DOOR for f in _private_optuna_imports(p)]
    assert not found, found
    assert _private_optuna_imports(OPTUNA_DOOR)  # the door itself does (else this test checks nothing)


def test_no_private_optuna_attribute_outside_the_door():
    """``study._storage``, ``trial._trial_id`` and the like: only in the door."""
    private = ("._storage", "._study_id", "._trial_id", "._backend")
    found = [f"{p.relative_to(PACKAGE)}:{k + 1}" for p in PACKAGE.rglob("*.py") if p != OPTUNA_DOOR
             for k, line in enumerate(p.read_text(encoding="utf-8").splitlines())
             if any(a in line for a in private) and not line.lstrip().startswith("#")]
    assert not found, found


def test_the_layers_contract_holds():
    exe = shutil.which("lint-imports")
    if exe is None:
        pytest.skip("import-linter is not installed (it is in the test extra)")
    r = subprocess.run([exe], cwd=PACKAGE.parent, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "4 kept, 0 broken" in r.stdout


def _contract(name: str) -> dict:
    import tomllib

    config = tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text(encoding="utf-8"))
    return next(c for c in config["tool"]["importlinter"]["contracts"] if c["name"] == name)


def _modules(folder: Path, prefix: str) -> set[str]:
    return {f"{prefix}.{p.stem}" for p in folder.iterdir()
            if (p.suffix == ".py" and p.stem != "__init__") or (p / "__init__.py").is_file()}


def test_the_contracts_name_every_module_they_are_about():
    """The two forbidden contracts list their source modules one by one (import-linter has
    no "all but"): a new module must be listed too, or it would escape the contract."""
    emulator_door = set(_contract("the tuner reaches the emulator only through tuning.suite")["source_modules"])
    assert emulator_door == _modules(PACKAGE / "tuning", "yawtune.tuning") - {"yawtune.tuning.suite"}
    optuna_door = set(_contract("optuna only inside yawtune.tuning")["source_modules"])
    assert optuna_door == _modules(PACKAGE, "yawtune") - {"yawtune.tuning", "yawtune.__main__"}


#: what the top level of the repository holds: the layout the README names, and the files
#: that configure it (CI, git, the docs site)
TOP_LEVEL = {"pyproject.toml", "README.md", "yawtune", "logs", "reports", "tests", "benchmarks", "docs",
             "mkdocs.yml", "setup.py", ".ci", ".gitignore"}


def test_the_top_level_holds_only_the_named_layout():
    root = Path(__file__).resolve().parents[1]
    if shutil.which("git") is None or not (root / ".git").exists():
        pytest.skip("not a git checkout: the tracked files cannot be listed")
    tracked = subprocess.run(["git", "ls-files"], cwd=root, capture_output=True, text=True, check=True).stdout
    top = {line.split("/", 1)[0] for line in tracked.splitlines() if line}
    assert top <= TOP_LEVEL, f"files at the top level that the layout does not name: {sorted(top - TOP_LEVEL)}"


#: what a user of the repository reads: every text file there must cite only documents the user
#: has (the thesis, docs/), never the specification yawtune was built from nor tracker numbers
CITED_TREES = ("yawtune", "tests", "docs", "benchmarks", "logs")
CITED_FILES = ("README.md", "mkdocs.yml", "pyproject.toml")
#: built from pieces so that this line does not match itself
UNAVAILABLE_CITATION = re.compile("SP" + "EC|iss" + r"ue [0-9]")


def _text_files(root: Path):
    for name in CITED_FILES:
        yield root / name
    for tree in CITED_TREES:
        yield from (p for p in sorted((root / tree).rglob("*"))
                    if p.is_file() and "__pycache__" not in p.parts)


def test_no_citation_of_a_document_the_user_does_not_have():
    root = Path(__file__).resolve().parents[1]
    found = []
    for path in _text_files(root):
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, FileNotFoundError):
            continue  # binary (a PDF, an HDF5 file) or absent: nothing a person reads as text
        found += [f"{path.relative_to(root)}:{i}: {line.strip()}" for i, line in enumerate(text.splitlines(), 1)
                  if UNAVAILABLE_CITATION.search(line)]
    assert not found, ("cite docs/design.md (design §N) or name the feature instead of:\n"
                       + "\n".join(found))
