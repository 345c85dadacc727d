"""yawtune.emulator.many: logs emulated side by side are the logs emulated one by one."""

from __future__ import annotations

import os

import pytest

from yawtune.emulator import emulate
from yawtune.emulator.many import EmulationSpec, emulate_many
from yawtune.errors import YawtuneError

EMULATIONS = [EmulationSpec("static_magnet", 1, 6.0), EmulationSpec("rotations", 2, 4.0),
         EmulationSpec("flight", 3, 5.0, control_yaw="unfiltered"), EmulationSpec("static", 1, 3.0),
         EmulationSpec("quad_tools", 4, 7.0)]


def _same(a, b) -> bool:
    return (list(a.data.columns) == list(b.data.columns) and a.data.to_numpy().tobytes() == b.data.to_numpy().tobytes()
            and a.meta == b.meta and a.source == b.source)


@pytest.mark.parametrize("processes", [1, 2, 3])
def test_logs_come_back_in_order_bit_for_bit(processes):
    told = []
    logs = emulate_many(EMULATIONS, processes=processes, on_log=told.append)
    assert told == [1, 2, 3, 4, 5]
    for spec, log in zip(EMULATIONS, logs, strict=True):
        alone = emulate(spec.scenario, seed=spec.seed, duration=spec.duration, control_yaw=spec.control_yaw)
        assert _same(log, alone), spec
    assert logs[2].meta["firmware"]["control_yaw"] == "unfiltered"


@pytest.mark.parametrize("processes", [1, 2])
def test_meanwhile_runs_once_here_before_this_process_takes_a_log(processes, monkeypatch):
    """``meanwhile`` (the report's imports) runs in this process, once, after numba's warm-up
    and before this process emulates a log of its share; the logs are the same."""
    parent, events = os.getpid(), []
    real = EmulationSpec.emulate

    def emulate_noting(self):
        if os.getpid() == parent:  # _load_kernels' warm-up: 1 s logs of seed 0, before the fork
            events.append("warm-up" if (self.seed, self.duration) == (0, 1.0) else "log")
        return real(self)

    monkeypatch.setattr(EmulationSpec, "emulate", emulate_noting)
    logs = emulate_many(EMULATIONS, processes=processes, meanwhile=lambda: events.append(f"meanwhile {os.getpid()}"))
    assert events.count(f"meanwhile {parent}") == 1 and len([e for e in events if "meanwhile" in e]) == 1
    mine = [e for e in events if e != "warm-up"]
    assert mine[0] == f"meanwhile {parent}" and mine.count("log") >= 1
    assert (events.count("warm-up") > 0) == (processes > 1)
    for spec, log in zip(EMULATIONS, logs, strict=True):
        assert len(log.data) == round(spec.duration * 100)


def test_every_log_comes_back_once_whoever_emulated_it():
    logs = emulate_many(EMULATIONS, processes=2)
    assert [len(x.data) for x in logs] == [600, 400, 500, 300, 700]


def test_an_error_in_a_worker_is_raised_here_as_it_was_raised_there():
    bad = [*EMULATIONS[:2], EmulationSpec("no_such_scenario", 1, 3.0)]
    with pytest.raises(YawtuneError, match="no_such_scenario"):
        emulate_many(bad, processes=2)


def test_a_worker_that_dies_is_one_line_not_a_hang(monkeypatch):
    parent = os.getpid()

    def die(self):
        if os.getpid() != parent:
            os._exit(3)
        return emulate(self.scenario, seed=self.seed, duration=self.duration)

    monkeypatch.setattr(EmulationSpec, "emulate", die)  # the forked workers inherit it
    with pytest.raises(YawtuneError, match=r"ended \(status 3\)"):
        emulate_many(EMULATIONS[:3], processes=2)
