"""yawtune.emulator.many: logs emulated side by side are the logs emulated one by one."""

from __future__ import annotations

import os

import pytest

from yawtune.emulator import emulate
from yawtune.emulator.many import EmulationSpec, emulate_many
from yawtune.errors import YawtuneError

SPECS = [EmulationSpec("static_magnet", 1, 6.0), EmulationSpec("rotations", 2, 4.0),
         EmulationSpec("flight", 3, 5.0, control_yaw="unfiltered"), EmulationSpec("static", 1, 3.0),
         EmulationSpec("quad_tools", 4, 7.0)]


def _same(a, b) -> bool:
    return (list(a.data.columns) == list(b.data.columns) and a.data.to_numpy().tobytes() == b.data.to_numpy().tobytes()
            and a.meta == b.meta and a.source == b.source)


@pytest.mark.parametrize("processes", [1, 2, 3])
def test_logs_come_back_in_order_bit_for_bit(processes):
    told = []
    logs = emulate_many(SPECS, processes=processes, on_log=told.append)
    assert told == [1, 2, 3, 4, 5]
    for spec, log in zip(SPECS, logs, strict=True):
        alone = emulate(spec.scenario, seed=spec.seed, duration=spec.duration, control_yaw=spec.control_yaw)
        assert _same(log, alone), spec
    assert logs[2].meta["firmware"]["control_yaw"] == "unfiltered"


def test_every_log_comes_back_once_whoever_emulated_it():
    logs = emulate_many(SPECS, processes=2)
    assert [len(x.data) for x in logs] == [600, 400, 500, 300, 700]


def test_an_error_in_a_worker_is_raised_here_as_it_was_raised_there():
    bad = [*SPECS[:2], EmulationSpec("no_such_scenario", 1, 3.0)]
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
        emulate_many(SPECS[:3], processes=2)
