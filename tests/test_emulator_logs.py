"""The emulated logs shipped in logs/ must be exactly what the emulator makes today.

If this fails after a change to the emulator (or to the core it runs), regenerate them:

    python -m yawtune.emulator.regenerate        # = yawtune emulate --all logs --seed 1

and commit logs/ with the change.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest

from yawtune import cli
from yawtune.emulator import SCENARIOS
from yawtune.emulator.regenerate import LOGS_SEED, REPO_LOGS, regenerate
from yawtune.io.i8quatplay import read_i8quatplay

HOW = "logs/ is out of step with the emulator: run `python -m yawtune.emulator.regenerate` and commit logs/"


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    d = tmp_path_factory.mktemp("logs")
    regenerate(d)
    return d


def test_every_scenario_is_shipped_and_small():
    names = {p.stem for p in REPO_LOGS.glob("*.csv")}
    assert names == set(SCENARIOS), f"logs/ has {sorted(names)}; {HOW}"
    for n in SCENARIOS:
        assert (REPO_LOGS / f"{n}.json").is_file(), f"{n}.json missing; {HOW}"
    total = sum(p.stat().st_size for p in REPO_LOGS.iterdir() if p.suffix in (".csv", ".json"))
    assert total < 20e6, total


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_shipped_log_equals_a_fresh_emulation(name, fresh):
    for suffix in (".csv", ".json"):
        shipped = (REPO_LOGS / f"{name}{suffix}").read_bytes()
        assert shipped == (fresh / f"{name}{suffix}").read_bytes(), f"{name}{suffix}: {HOW}"


def test_shipped_logs_read_back_with_their_scenario():
    for name, sc in SCENARIOS.items():
        log = read_i8quatplay(REPO_LOGS / f"{name}.csv")
        assert log.meta["seed"] == LOGS_SEED and log.meta["scenario"]["name"] == name
        assert len(log) == round(sc.short_duration * 100)
        assert log.meta["warnings"] == []
        assert np.isfinite(log.array("yaw_filtered")).all()


def test_cli_all_writes_the_same_files(tmp_path, fresh, monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["yawtune", "emulate", "--all", str(tmp_path), "--seed", str(LOGS_SEED)])
    try:
        cli.main()
    except SystemExit as exc:
        assert exc.code in (0, None)
    assert "wrote 17 logs" in capsys.readouterr().out
    for p in fresh.iterdir():
        assert (tmp_path / p.name).read_bytes() == p.read_bytes(), p.name
