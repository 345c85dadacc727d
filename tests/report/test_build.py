"""build_report refuses a bad optimised set (--params, --study, --storage) before it
emulates anything: the report's first stage is 7–12 s of emulation."""

import pytest

from yawtune.errors import YawtuneError
from yawtune.report import build, evaluation


@pytest.fixture
def no_emulation(monkeypatch):
    """build_report whose emulation fails the test if it is reached."""

    def emulated(*args, **kwargs):
        raise AssertionError("the report emulated before it checked its inputs")

    monkeypatch.setattr(evaluation.Evaluation, "emulate_all", emulated)


def _study_without_trials(db):
    """A study made as `yawtune optimise` makes one (the presets enqueued), whose only trial
    run so far failed."""
    import optuna

    from yawtune.tuning.study import _open_study
    from yawtune.tuning.space import parse_space

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    storage = f"sqlite:///{db}"
    _open_study("empty", storage, 1, {"objective": "rmse"}, parse_space())
    study = optuna.load_study(study_name="empty", storage=storage)
    study.tell(study.ask(), state=optuna.trial.TrialState.FAIL)
    return storage


def _refused(tmp_path, **given) -> YawtuneError:
    with pytest.raises(YawtuneError) as exc:
        build.build_report(tmp_path / "r.pdf", quick=True, **given)
    assert not (tmp_path / "r.pdf").exists()
    return exc.value


def test_a_missing_params_file_is_refused_before_the_emulation(tmp_path, no_emulation):
    err = _refused(tmp_path, params=tmp_path / "none.toml")
    assert "none.toml" in str(err)


def test_an_out_of_range_params_file_is_refused_before_the_emulation(tmp_path, no_emulation):
    toml = tmp_path / "bad.toml"
    toml.write_text("[filter]\nth_gyro = -3.0\n")
    err = _refused(tmp_path, params=toml)
    assert "th_gyro" in str(err)


def test_an_unknown_study_is_refused_before_the_emulation(tmp_path, no_emulation):
    storage = _study_without_trials(tmp_path / "s.db")
    err = _refused(tmp_path, study="nosuch", storage=storage)
    assert "nosuch" in str(err)


def test_a_missing_storage_is_refused_before_the_emulation(tmp_path, no_emulation):
    _refused(tmp_path, study="s", storage=str(tmp_path / "none.db"))


def test_a_study_without_a_finished_trial_is_refused_before_the_emulation(tmp_path, no_emulation):
    storage = _study_without_trials(tmp_path / "s.db")
    err = _refused(tmp_path, study="empty", storage=storage)
    assert "no finished trial" in str(err)
