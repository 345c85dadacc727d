"""Compile yawtune's numba kernels into their cache once, before pytest-xdist starts its
workers (tests/conftest.py runs this in the controller). Without it every worker of a
fresh install (CI's new virtual environment) compiled the same kernels at the same moment,
each in its first tests. Not a test: it only runs the kernels on short logs."""

from __future__ import annotations

import contextlib


def main() -> None:
    from yawtune import tuning
    from yawtune.filters import FILTERS
    from yawtune.filters.batch import OBJECTIVES, BatchEvaluator
    from yawtune.replay import replay
    from yawtune.tuning.suite import emulated_log

    space = tuning.parse_space()
    base = space.base()
    logs = []
    # one short log of each scenario of the default suite: every vehicle, yaw control and sensor model
    for scenario in tuning.THESIS_SUITE.scenarios:
        log = emulated_log(scenario, 1, 3.0)
        replay(log, filters=tuple(FILTERS))
        logs.append(tuning.tuning_log(log, scenario, "train"))
    for threads in (None, 1):
        for objective in OBJECTIVES:
            # (an objective these logs cannot score: its kernels wait for its tests)
            with contextlib.suppress(Exception):
                BatchEvaluator.from_logs(logs, "thesis", objective, threads=threads).values([base, base])


if __name__ == "__main__":
    main()
