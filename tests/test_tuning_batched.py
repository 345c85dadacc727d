"""The batched trial loop of ``yawtune optimise`` keeps the optimiser's guarantees (yawtune/tuning/batched.py)."""

import multiprocessing
import os
import signal
import time
from pathlib import Path

import numpy as np
import optuna
import pytest
from optuna.trial import TrialState

from yawtune.tuning import batched as br
from yawtune import tuning
from yawtune.errors import YawtuneError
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


def run(spec, setup, target, batch=5, seed=1, name="s", workers=1):
    _, space, ev = setup
    st = tuning.open_storage(spec)
    try:
        return br.run_batched(name, st, space, ev, tuning.make_sampler("tpe", seed), target, batch=batch, seed=seed,
                              workers=workers, owner="host:1")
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


def _worker(spec, setup, target, seed, workers=1):
    run(spec, setup, target, batch=4, seed=seed, workers=workers)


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
    assert len(done) == 40  # counted and written in one transaction: exactly the target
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


def test_two_workers_on_a_journal_end_within_one_trial(tmp_path, setup):
    """A journal cannot count and write atomically: the last 2·K trials go one at a time,
    so two runners end at most 1 above the target."""
    spec = str(tmp_path / "study.log")
    st = tuning.open_storage(spec)
    optuna.create_study(study_name="s", storage=st)
    ctx = multiprocessing.get_context("fork")
    procs = [ctx.Process(target=_worker, args=(spec, setup, 37, 20 + i, 2)) for i in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(timeout=120)
    assert [p.exitcode for p in procs] == [0, 0]
    done = [t for t in trials_of(spec) if t.state == TrialState.COMPLETE]
    assert 37 <= len(done) <= 38


def test_write_finished_never_exceeds_the_target(tmp_path, setup):
    """The count inside the write's transaction: a batch that would pass the target is cut."""
    spec, st = new_study(tmp_path)
    study = optuna.load_study(study_name="s", storage=st)
    mirror = optuna.create_study()
    frozen = []
    for x in (1.0, float("nan"), 2.0, 3.0):
        tr = mirror.ask()
        tr.suggest_float("th_gyro", 0.01, 30.0, log=True)
        frozen.append(mirror.tell(tr, x))
    assert [f.state for f in frozen] == [TrialState.COMPLETE, TrialState.FAIL, TrialState.COMPLETE,
                                         TrialState.COMPLETE]
    written, exact = br.write_finished(study, frozen, target=2)
    assert exact and len(written) == 3          # COMPLETE, FAIL, COMPLETE: the third COMPLETE is dropped
    assert [t.state for t in trials_of(spec) if t.state.is_finished()] == written_states(written)
    written, _ = br.write_finished(study, frozen, target=2)
    assert written == []                        # the study has its 2


def written_states(frozen):
    return [f.state for f in frozen]


def test_trials_carry_their_owner_and_a_two_objective_study_runs(tmp_path, setup):
    train, space, _ = setup
    spec = str(tmp_path / "study.db")
    st = tuning.open_storage(spec)
    optuna.create_study(study_name="m", storage=st, directions=["minimize", "minimize"])
    ev = BatchEvaluator.from_logs(train, "thesis", "rmse", "not_ready", threads=1)
    seen = []
    n = br.run_batched("m", st, space, ev, tuning.make_sampler("tpe", 3, 2), 13, batch=4, seed=3,
                       owner="somehost:42", on_trial=seen.append)
    trials = trials_of(spec, "m")
    assert n == 13 == len(trials) == len(seen)
    assert all(t.user_attrs[br.OWNER_ATTR] == "somehost:42" for t in trials)
    ref = tuning.Evaluator(train, "thesis", "rmse", "not_ready")
    for t in trials:
        assert tuple(t.values) == ref.values(space.params(t.params))
    assert [list(t.values) for t in seen] == [list(t.values) for t in trials]


# ---- through tuning.optimise, the engine of `yawtune optimise` -------------------------------


def _optimise(setup, storage, trials, **kw):
    train, space, _ = setup
    held = [tuning.tuning_log(short("static"), "static", tuning.SPLIT_HELDOUT)]
    return tuning.optimise(train, held, trials=trials, storage=str(storage), study_name="o", out=None,
                           space=space, **kw)


def test_optimise_with_one_worker_and_a_seed_repeats_the_study(tmp_path, setup):
    a = _optimise(setup, tmp_path / "a.db", 21, seed=4)
    b = _optimise(setup, tmp_path / "b.db", 21, seed=4)
    ta, tb = trials_of(str(tmp_path / "a.db"), "o"), trials_of(str(tmp_path / "b.db"), "o")
    assert len(ta) == 21 and [(t.params, t.values) for t in ta] == [(t.params, t.values) for t in tb]
    # the presets first; each trial records this process as its owner; the bar got every trial
    assert [t.params for t in ta[:4]] == tuning.preset_starts(setup[1])
    assert {t.user_attrs[br.OWNER_ATTR] for t in ta} == {tuning.runner.owner_tag()}
    assert a["trials"]["this_run"] == b["trials"]["this_run"] == 21
    assert a["best"]["values"] == b["best"]["values"] == [min(t.values[0] for t in ta)]
    _optimise(setup, tmp_path / "c.db", 21, seed=5)
    assert [t.params for t in trials_of(str(tmp_path / "c.db"), "o")][4:] != [t.params for t in ta][4:]


def test_optimise_two_workers_end_exactly_at_the_target_on_sqlite(tmp_path, setup):
    s = _optimise(setup, tmp_path / "w.db", 45, seed=1, workers=2)
    trials = trials_of(str(tmp_path / "w.db"), "o")
    # the study holds exactly 45; the runs' own count can say one more: on SQLite both workers
    # may pop the same enqueued preset (no row lock), and both report it though it is stored once
    assert 45 <= s["trials"]["this_run"] <= 46
    assert len([t for t in trials if t.state == TrialState.COMPLETE]) == 45
    assert not [t for t in trials if t.state in (TrialState.RUNNING, TrialState.WAITING)]
    assert len({t.user_attrs[br.OWNER_ATTR] for t in trials}) == 2      # both workers ran trials


def test_optimise_two_objectives_gives_a_pareto_front(tmp_path, setup):
    s = _optimise(setup, tmp_path / "p.db", 16, seed=2, second="not_ready").to_json()
    front = s["pareto_front"]
    assert front and all(len(m["values"]) == 2 for m in front)
    values = [tuple(t.values) for t in trials_of(str(tmp_path / "p.db"), "o")]
    for m in front:  # a member is dominated by no trial
        assert not any(v[0] <= m["values"][0] and v[1] <= m["values"][1] and v != tuple(m["values"])
                       for v in values)


def test_a_held_out_log_that_is_a_training_log_is_refused(tmp_path, setup):
    train, space, _ = setup
    for held in (train[:1], [tuning.tuning_log(short("gyro_drift"), "gyro_drift", tuning.SPLIT_HELDOUT)]):
        with pytest.raises(YawtuneError, match="^held-out log gyro_drift is also a training log") as exc:
            tuning.optimise(train, held, trials=4, storage=str(tmp_path / "h.db"), study_name="o", out=None,
                            space=space)
        assert exc.value.param == "holdout"
    assert not (tmp_path / "h.db").exists()


def test_optimise_refuses_to_resume_with_other_training_data(tmp_path, setup):
    train, space, _ = setup
    _optimise(setup, tmp_path / "f.db", 6, seed=1)
    before = [(t.params, t.values) for t in trials_of(str(tmp_path / "f.db"), "o")]
    with pytest.raises(YawtuneError, match="other training"):
        tuning.optimise(train[:2], [], trials=12, storage=str(tmp_path / "f.db"), study_name="o", out=None,
                        space=space, seed=1)
    assert [(t.params, t.values) for t in trials_of(str(tmp_path / "f.db"), "o")] == before
