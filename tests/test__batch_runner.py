"""The batched ask/tell prototype keeps the optimiser's guarantees (yawtune/_batch_runner.py)."""

import multiprocessing
import os
import signal
import time
from pathlib import Path

import numpy as np
import optuna
import pytest
from optuna.trial import TrialState

from yawtune import _batch_runner as br
from yawtune import tuning
from yawtune.filters.batch import BatchEvaluator
from yawtune.io import load_log
from yawtune.log import Log

LOGS = Path(__file__).resolve().parents[1] / "logs"
optuna.logging.set_verbosity(optuna.logging.ERROR)


def short(name: str, n: int = 1500) -> Log:
    log = load_log(LOGS / f"{name}.csv")
    return Log(log.data.iloc[:n].reset_index(drop=True), source=f"{name}[:{n}]", meta=dict(log.meta))


@pytest.fixture(scope="module")
def setup():
    train = [tuning.tuning_log(short(n), n, "train") for n in ("gyro_drift", "rotations_magnet", "static_magnet")]
    space = tuning.parse_space()
    return train, space, BatchEvaluator.from_logs(train, "thesis", "rmse", threads=1)


def new_study(tmp_path, name="s"):
    spec = str(tmp_path / "study.db")
    st = tuning.open_storage(spec)
    study = optuna.create_study(study_name=name, storage=st, load_if_exists=True)
    if not study.trials:
        for v in tuning.preset_starts(tuning.parse_space()):
            study.enqueue_trial(v)
    return spec, st


def run(spec, setup, target, batch=5, seed=1, name="s"):
    _, space, ev = setup
    st = tuning.open_storage(spec)
    try:
        return br.run_batched(name, st, space, ev, tuning.make_sampler("tpe", seed), target, batch=batch, seed=seed)
    finally:
        tuning.close_storage(st)


def trials_of(spec, name="s"):
    return optuna.load_study(study_name=name, storage=tuning.open_storage(spec)).get_trials()


def test_target_presets_and_values(tmp_path, setup):
    train, space, _ = setup
    spec, _ = new_study(tmp_path)
    assert run(spec, setup, 23) == 23
    trials = trials_of(spec)
    assert len(trials) == 23 and all(t.state == TrialState.COMPLETE for t in trials)
    # the four thesis presets first, then sampled sets
    presets = tuning.preset_starts(space)
    assert [t.params for t in trials[:4]] == presets
    # each stored value is today's Evaluator value of the stored parameters, bit for bit
    ev = tuning.Evaluator(train, "thesis", "rmse")
    for t in trials:
        assert t.values == [ev.values(space.params(t.params))[0]]


def test_same_seed_repeats_the_study(tmp_path, setup):
    a, _ = new_study(tmp_path / "a")
    b, _ = new_study(tmp_path / "b")
    run(a, setup, 30, seed=5)
    run(b, setup, 30, seed=5)
    ta, tb = trials_of(a), trials_of(b)
    assert [t.params for t in ta] == [t.params for t in tb]
    assert [t.values for t in ta] == [t.values for t in tb]
    assert len({tuple(sorted(t.params.items())) for t in ta}) == 30  # sampled, not repeated


def test_resume_extends_to_the_new_total(tmp_path, setup):
    spec, _ = new_study(tmp_path)
    run(spec, setup, 12)
    first = [(t.params, t.values) for t in trials_of(spec)]
    assert run(spec, setup, 20) == 8
    trials = trials_of(spec)
    assert len(trials) == 20 and [(t.params, t.values) for t in trials[:12]] == first
    assert run(spec, setup, 20) == 0


def _worker(spec, setup, target, seed):
    run(spec, setup, target, batch=4, seed=seed)


def test_two_workers_share_one_study(tmp_path, setup):
    spec, _ = new_study(tmp_path)
    ctx = multiprocessing.get_context("fork")
    procs = [ctx.Process(target=_worker, args=(spec, setup, 40, 10 + i)) for i in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(timeout=120)
    assert [p.exitcode for p in procs] == [0, 0]
    trials = trials_of(spec)
    done = [t for t in trials if t.state == TrialState.COMPLETE]
    assert 40 <= len(done) <= 40 + 2 * 4 - 1
    assert not [t for t in trials if t.state in (TrialState.RUNNING, TrialState.WAITING)]
    # each preset evaluated once, not once per worker
    keys = [tuple(sorted(t.params.items())) for t in done]
    assert len(set(keys)) == len(keys)


def test_sigkill_loses_no_finished_trial(tmp_path, setup):
    spec, _ = new_study(tmp_path)
    ctx = multiprocessing.get_context("fork")
    p = ctx.Process(target=_worker, args=(spec, setup, 10_000, 3))
    p.start()
    st = tuning.open_storage(spec)
    study = optuna.load_study(study_name="s", storage=st)
    deadline = time.monotonic() + 60
    while len(study.get_trials(states=(TrialState.COMPLETE,))) < 15 and time.monotonic() < deadline:
        time.sleep(0.05)
    os.kill(p.pid, signal.SIGKILL)
    p.join()
    trials = trials_of(spec)
    killed_at = len(trials)
    assert killed_at >= 15
    # only finished trials reach the storage: nothing half-written, nothing left RUNNING
    assert all(t.state == TrialState.COMPLETE and np.isfinite(t.values[0]) for t in trials)
    run(spec, setup, killed_at + 6)
    after = trials_of(spec)
    assert len(after) == killed_at + 6
    assert [t.params for t in after[:killed_at]] == [t.params for t in trials]
