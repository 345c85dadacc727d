"""The sampler of the batched trial loop fits on a bounded history (yawtune/tuning/batched.py:
HISTORY), so that a trial's cost does not grow with the study."""

from __future__ import annotations

import math

import numpy as np
import optuna
from optuna.trial import TrialState, create_trial
from optuna.distributions import FloatDistribution

from yawtune import tuning
from yawtune.tuning import batched as br

optuna.logging.set_verbosity(optuna.logging.ERROR)


def _mirror(values, fail=()):
    study = optuna.create_study()
    dist = {"x": FloatDistribution(0.0, 100.0)}
    study.add_trials([create_trial(state=TrialState.FAIL, params={"x": float(i)}, distributions=dist)
                      if i in fail else create_trial(value=v, params={"x": float(i)}, distributions=dist)
                      for i, v in enumerate(values)])
    return study


def test_the_bounded_mirror_keeps_the_best_quarter_and_the_latest_in_order():
    """Of 50 finished trials and history 20: the 5 best (whatever their age), then the latest
    15 others, in the order they ran; FAIL trials go; the sampler is the same object."""
    values = [float((7 * i) % 50) for i in range(50)]  # a permutation of 0…49
    mirror = _mirror(values, fail={45})
    fresh = br.bounded_mirror(mirror, 20)
    kept = [int(t.params["x"]) for t in fresh.trials]
    best = {i for i, v in enumerate(values) if v < 5}  # the trials of values 0…4
    latest = [i for i in range(49, -1, -1) if i != 45 and i not in best][:15]
    assert kept == sorted(best | set(latest))
    assert len(kept) == 20 and all(t.state == TrialState.COMPLETE for t in fresh.trials)
    assert fresh.sampler is mirror.sampler
    assert fresh.best_value == 0.0


class _Counting(optuna.samplers.RandomSampler):
    """A random sampler that records how many finished trials the study it samples for holds."""

    def __init__(self, seed):
        super().__init__(seed=seed)
        self.seen: list[int] = []

    def before_trial(self, study, trial):
        self.seen.append(len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))))


class _Bowl:
    n_objectives = 1

    def values(self, sets):
        return np.array([[math.log(p.th_gyro / 1.5) ** 2 + math.log(p.mean_size / 70) ** 2] for p in sets])


def _run(tmp_path, history, target=120):
    spec = str(tmp_path / f"h{history}.db")
    st = tuning.open_storage(spec)
    optuna.create_study(study_name="s", storage=st)
    sampler = _Counting(3)
    try:
        br.run_batched("s", st, tuning.parse_space(), _Bowl(), sampler, target, seed=3, history=history)
        done = optuna.load_study(study_name="s", storage=st).get_trials(states=(TrialState.COMPLETE,))
    finally:
        tuning.close_storage(st)
    return sampler.seen, done


def test_the_sampler_sees_at_most_twice_the_history_and_the_study_gets_every_trial(tmp_path):
    """With history 16 the sampler never sees more than 32 finished trials, while the study
    still gets its 120; without a bound (None) it sees them all, as before."""
    seen, done = _run(tmp_path, 16)
    assert len(done) == 120
    assert max(seen) <= 32 and min(seen[40:]) >= 16
    seen_all, done_all = _run(tmp_path, None)
    assert len(done_all) == 120 and max(seen_all) >= 112
