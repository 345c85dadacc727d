"""What `yawtune optimise` refuses or warns about before it loads a log (tuning/study.py's
check_run): --trials 0 and --workers 0, more workers than cores."""

import pytest

from yawtune import tuning
from yawtune.emulator import many


@pytest.fixture
def no_logs(monkeypatch):
    def loaded(*args, **kwargs):
        raise AssertionError("the logs were loaded before the options were checked")

    monkeypatch.setattr(tuning, "training_set", loaded)


@pytest.mark.parametrize("option", ["--trials", "--workers"])
def test_zero_trials_or_workers_are_refused_before_the_logs_load(run, no_logs, option):
    code, _, err = run("optimise", "--suite", "thesis", option, "0", "--no-progress")
    assert code == 2 and "Traceback" not in err
    assert err.strip().startswith("yawtune: error:") and option in err and "give at least 1" in err, err


def test_more_workers_than_cores_is_one_warning_line(monkeypatch):
    monkeypatch.setattr(many, "default_processes", lambda: 2)
    assert tuning.check_run(400, 2) is None
    line = tuning.check_run(400, 16)
    assert line == "16 workers on 2 cores run no faster than 2 (each holds its own logs)"
    assert len("warning: " + line) <= 80
