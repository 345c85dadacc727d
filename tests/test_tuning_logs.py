"""tuning.training_set: log files or the emulated suite, decided in the tuner."""

from __future__ import annotations

from pathlib import Path

import pytest

from yawtune import tuning
from yawtune.cli import flag_of
from yawtune.errors import YawtuneError

LOGS = Path(__file__).resolve().parents[1] / "logs"


def test_suite_with_changes_and_announcement():
    seen = []
    data = tuning.training_set(scenarios=["static"], train_seeds=[1], heldout_seeds=[101], duration=5.0,
                               announce=seen.append)
    assert seen == [data.suite] and data.suite.scenarios == ("static",)
    assert [tl.label for tl in data.train] == ["static#1"] and [tl.label for tl in data.heldout] == ["static#101"]
    assert data.heldout[0].split == tuning.SPLIT_HELDOUT_SEEDS
    # a spawned worker rebuilds exactly the training logs
    assert [tl.fingerprint() for tl in data.source()] == [tl.fingerprint() for tl in data.train]


def test_log_files_with_a_held_out_file():
    data = tuning.training_set([LOGS / "static.csv"], holdout=[LOGS / "rotations.csv"])
    assert data.suite is None and data.source.paths == (str(LOGS / "static.csv"),)
    assert [tl.split for tl in data.train + data.heldout] == [tuning.SPLIT_TRAIN, tuning.SPLIT_HELDOUT]


@pytest.mark.parametrize("kwargs, library, cli", [
    ({"suite": "thesis"}, "give either paths or suite, not both", "give either LOGS or --suite, not both"),
    ({"train_seeds": [1]}, "train_seeds belongs to suite; with paths, hold logs out with holdout FILE",
     "--train-seeds belongs to --suite; with LOGS, hold logs out with --holdout FILE"),
])
def test_suite_options_with_log_files_are_refused(kwargs, library, cli):
    with pytest.raises(YawtuneError) as info:
        tuning.training_set([LOGS / "static.csv"], **kwargs)
    assert str(info.value) == library and info.value.render(flag_of) == cli

