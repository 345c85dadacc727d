"""Cross-validation over logs, the honest recommendation and the aggregate over logs:
yawtune/tuning/cv.py, results.recommend, filters.batch.aggregate_logs."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pytest

from yawtune import tuning
from yawtune.errors import YawtuneError
from yawtune.filters.batch import AGGREGATES, CVAR_ALPHA, BatchEvaluator, aggregate_logs
from yawtune.filters.params import FilterParams
from yawtune.tuning.cv import (assign_folds, candidate_configurations, cross_validate, fold_seed, restrict_variants,
                               verdict)
from yawtune.tuning.objective import Evaluator
from yawtune.tuning.records import CrossValidation, OptimiseResult, StudyDetail
from yawtune.tuning.results import preset_sets, recommend

# a few short emulated logs: 4 training logs (two scenarios × seeds 1, 2) and 2 held out (seed 101)
SUITE = dict(scenarios=["static", "rotations"], train_seeds=[1, 2], heldout_seeds=[101], duration=10.0)


@dataclass
class _Log:
    label: str
    prepared: object


def _fake(labels_sources):
    return [_Log(label, SimpleNamespace(log=SimpleNamespace(source=source))) for label, source in labels_sources]


@pytest.fixture(scope="module")
def logs():
    suite = tuning.THESIS_SUITE.with_changes(**SUITE)
    return tuning.suite_logs(suite)


# ---- folds ------------------------------------------------------------------------------------
def test_leave_one_out_when_k_reaches_the_number_of_logs():
    logs = _fake([(f"l{i}", f"f{i}.csv") for i in range(5)])
    for k in (5, 6, 100):
        assert assign_folds(logs, k, seed=3) == [[0], [1], [2], [3], [4]]


@pytest.mark.parametrize("seed", (None, 0, 1, 7))
def test_folds_hold_whole_logs_balanced_and_repeat_from_the_seed(seed):
    # two windows of a.csv and two seeds' tuning logs of one source are one log each
    logs = _fake([("a[0:10]", "a.csv"), ("b", "b.csv"), ("a[20:30]", "a.csv"), ("c", "c.csv"), ("d", "d.csv"),
                  ("e", "e.csv"), ("b again", "b.csv")])
    folds = assign_folds(logs, 3, seed)
    assert folds == assign_folds(logs, 3, seed)  # deterministic
    assert sorted(i for f in folds for i in f) == list(range(7))  # every log once
    fold_of = {i: k for k, f in enumerate(folds) for i in f}
    assert fold_of[0] == fold_of[2] and fold_of[1] == fold_of[6]  # no log straddles folds
    sizes = sorted(len({logs[i].prepared.log.source for i in f}) for f in folds)
    assert sizes == [1, 2, 2]  # 5 whole logs over 3 folds


def test_another_seed_can_deal_other_folds():
    logs = _fake([(f"l{i}", f"f{i}") for i in range(12)])
    assert len({tuple(map(tuple, assign_folds(logs, 3, s))) for s in range(6)}) > 1


def test_too_few_folds_or_logs_are_refused_naming_the_parameter():
    logs = _fake([("a", "a"), ("b", "b")])
    with pytest.raises(YawtuneError, match="at least 2 folds") as e:
        assign_folds(logs, 1, param="cv")
    assert e.value.param == "cv"
    with pytest.raises(YawtuneError, match="at least 2 training logs"):
        assign_folds(logs[:1], 4)
    # two windows of one file are one log
    with pytest.raises(YawtuneError, match="there is 1"):
        assign_folds(_fake([("a1", "a.csv"), ("a2", "a.csv")]), 2)


def test_fold_seeds_differ_from_each_other_and_from_the_study_seed():
    seeds = [fold_seed(5, k) for k in range(4)]
    assert len(set(seeds)) == 4 and 5 not in seeds and fold_seed(None, 2) is None
    assert all(0 <= s < 2**32 for s in [fold_seed(2**32 - 1, k) for k in range(4)])


# ---- configurations ----------------------------------------------------------------------------
def test_configurations_of_a_space_with_switches():
    space = tuning.parse_space(["variants=bias_estimation,guard"])
    rows = candidate_configurations(space)
    assert [c.label for c, _ in rows] == ["tuned thresholds", "tuned + bias_estimation", "tuned + guard",
                                         "tuned + bias_estimation,guard"]
    thresholds, bias, guard, both = (sp for _, sp in rows)
    assert thresholds.names == ["th_gyro", "th_norm", "th_diff", "mean_size"]
    assert "bias_estimation" in bias.names and "bias_gain" in bias.names and "guard" not in bias.names
    assert "guard_rate" in guard.names and "bias_gain" not in guard.names
    assert both == space
    assert restrict_variants(tuning.parse_space(), ()) == tuning.parse_space()
    assert [c.label for c, _ in candidate_configurations(tuning.parse_space())] == ["tuned"]


# ---- the verdict and the recommendation --------------------------------------------------------
def test_verdict_when_the_tuned_set_wins():
    v = verdict("cross-validated", "rmse", [3.0, 5.0, 4.0, 4.4],
                [("tab4", [6.0, 6.0, 5.0, 5.0]), ("tab6", [5.0, 4.0, 6.0, 5.0])])
    assert v.tuned_wins and v.best_preset == "tab6"
    assert v.line == ("cross-validated rmse: tuned 4.1 ± 0.84 vs best preset tab6 5 ± 0.82 (n = 4 logs): "
                      "use the tuned set")


def test_verdict_when_a_preset_wins():
    v = verdict("held-out", "rmse_abs", [7.0, 9.0], [("tab3", [8.0, 9.5]), ("tab6", [5.0, 6.0])])
    assert not v.tuned_wins and v.best_preset == "tab6"
    assert v.line == ("held-out rmse_abs: tuned 8 ± 1.4 vs best preset tab6 5.5 ± 0.71 (n = 2 logs): use tab6, "
                      "the tuned set does not beat it")
    # a tie is not a win; a tuned set without a finite score never wins
    assert not verdict("held-out", "rmse", [5.0], [("tab6", [5.0])]).tuned_wins
    assert not verdict("held-out", "rmse", [math.nan], [("tab6", [5.0])]).tuned_wins


def test_recommend_writes_the_preset_of_the_verdict_it_loses():
    space = tuning.parse_space()
    presets = preset_sets(space)
    best = space.params({"th_gyro": 1.0}, name="optimised")
    win = verdict("held-out", "rmse", [1.0], [("tab4", [2.0])])
    lose = verdict("cross-validated", "rmse", [3.0, 3.0], [("tab6", [2.0, 2.0]), ("tab4", [4.0, 4.0])])
    cv = SimpleNamespace(verdict=lose)
    p, rec = recommend(best, presets, win, cv)
    assert p.name == "tab6" and rec.set == "tab6" and rec.basis == "cross-validated"
    assert "does not beat it on the cross-validated logs" in rec.reason
    p, rec = recommend(best, presets, win, None)
    assert p is best and rec.set == "optimised" and rec.basis == "held-out"
    p, rec = recommend(best, presets)
    assert p is best and rec.basis is None and "training logs only" in rec.reason


# ---- the aggregate ------------------------------------------------------------------------------
def test_aggregates_of_per_log_scores():
    x = np.array([1.0, 4.0, 2.0, 3.0, 10.0])
    assert aggregate_logs(x, "mean") == float(np.mean(x))
    assert aggregate_logs(x, "max") == 10.0
    assert CVAR_ALPHA == 0.5 and aggregate_logs(x, "cvar") == pytest.approx((10 + 4 + 3) / 3)  # worst ⌈2.5⌉ = 3
    for a in AGGREGATES:  # one log: all three are its value
        assert aggregate_logs([2.5], a) == 2.5
        assert math.isnan(aggregate_logs([1.0, math.nan], a))
    with pytest.raises(YawtuneError, match="choose mean, max, cvar") as e:
        tuning.Evaluator([object()], "thesis", "rmse", aggregate="median")
    assert e.value.param == "aggregate"


@pytest.mark.parametrize("aggregate", AGGREGATES)
def test_both_evaluators_aggregate_alike(logs, aggregate):
    train = logs[0]
    sets = [FilterParams.preset("tab4"), FilterParams.preset("tab6").replace(mean_size=20)]
    batch = BatchEvaluator.from_logs(train, "thesis", "rmse", threads=1, aggregate=aggregate).values(sets)
    one = Evaluator(train, "thesis", "rmse", aggregate=aggregate)
    (scored,) = tuning.score_sets(sets[:1], train, "thesis", "rmse")
    for j, p in enumerate(sets):
        assert tuple(batch[j]) == one.values(p)
    assert batch[0, 0] == aggregate_logs([r["rmse"] for r in scored["per_log"]], aggregate)
    if aggregate == "mean":  # today's number, bit for bit
        assert batch[0, 0] == scored["by_split"]["train"]


# ---- cross_validate and optimise(cv=…) -----------------------------------------------------------
def test_cross_validate_scores_each_log_with_the_set_tuned_without_it(logs):
    train, _ = logs
    cv = cross_validate(train, 2, trials=6, seed=3)
    assert isinstance(cv, CrossValidation) and cv.folds == 2 and cv.objective == "rmse"
    (c,) = cv.configurations
    assert cv.chosen == c.label == "tuned"
    held = [lab for f in c.folds for lab in f.heldout]
    assert sorted(held) == sorted(cv.logs) == sorted(tl.label for tl in train)
    for f in c.folds:  # the fold's score is the canonical score of its set on its logs
        p = FilterParams.from_dict(f.params)
        fold_logs = [tl for tl in train if tl.label in f.heldout]
        (e,) = tuning.score_sets([p], fold_logs, "thesis", "rmse")
        assert f.tuned == e["by_split"]["train"]
        assert f.presets == [float(np.mean([p.per_log[cv.logs.index(x)] for x in f.heldout])) for p in cv.presets]
    assert c.tuned.n == 4 and c.tuned.mean == pytest.approx(np.mean(c.per_log))
    again = cross_validate(train, 2, trials=6, seed=3)
    assert again.to_json() == cv.to_json()  # seeded: the same folds, studies and scores
    assert CrossValidation.from_dict(cv.to_json()) == cv


@pytest.fixture(scope="module")
def optimised(logs, tmp_path_factory):
    """One study with --cv 4 (leave one log out) and held-out logs: the tuned set wins the
    cross-validation and loses on the held-out seed to tab3 (measured: 0.126 vs 0.164
    cross-validated, 0.192 vs 0.122 held out at 20 s; the test checks the outcome it gets)."""
    train, held = logs
    d = tmp_path_factory.mktemp("cv")
    storage = f"sqlite:///{d / 's.db'}"
    s = tuning.optimise(train, held, trials=12, storage=storage, study_name="cv", seed=1, out=d / "cv.toml", cv=4)
    return s, storage, d


def test_optimise_with_cv_reports_the_folds_and_both_verdicts(optimised):
    s, storage, d = optimised
    assert isinstance(s, OptimiseResult)
    cv = s.cross_validation
    assert cv.folds == 4 and [len(f.heldout) for f in cv.chosen_configuration.folds] == [1, 1, 1, 1]
    assert cv.verdict.basis == "cross-validated" and s.heldout_verdict.basis == "held-out"
    assert s.heldout_verdict.tuned.n == 2 and cv.verdict.tuned.n == 4
    # the held-out verdict agrees with the table
    assert s.heldout_verdict.tuned.mean == pytest.approx(s.table[0].heldout)
    assert s.heldout_verdict.best_preset == s.heldout_gain.best_preset
    # the recommendation follows the verdicts
    rec = s.recommendation
    losing = [v for v in (s.heldout_verdict, cv.verdict) if not v.tuned_wins]
    assert rec.set == (losing[0].best_preset if losing else "optimised")
    j = s.to_json()
    assert j["cross_validation"]["verdict"]["line"] == cv.verdict.line
    assert j["recommendation"]["set"] == rec.set and len(j["cross_validation"]["configurations"][0]["folds"]) == 4


def test_the_toml_holds_the_recommended_set_and_the_verdicts(optimised):
    s, storage, d = optimised
    text = (d / "cv.toml").read_text()
    data = tomllib.loads(text)
    written = FilterParams.from_toml(d / "cv.toml")
    rec = s.recommendation
    assert written.name == rec.set and written.to_dict() == rec.params
    assert [v["basis"] for v in data["verdict"]] == ["held-out", "cross-validated"]
    assert data["verdict"][1]["line"] == s.cross_validation.verdict.line
    cvt = data["cross_validation"]
    assert cvt["folds"] == 4 and cvt["seed"] == 1 and cvt["presets"] == ["tab3", "tab4", "tab5", "tab6"]
    assert [f["tuned"] for f in cvt["fold"]] == [f.tuned for f in s.cross_validation.chosen_configuration.folds]
    assert s.heldout_verdict.line in text
    if rec.set != "optimised":
        assert text.startswith(f"# {rec.set}: the set yawtune optimise recommends for study 'cv'")
        assert "yawtune study export cv" in text


def test_the_study_keeps_the_verdicts_for_show_export_and_the_report(optimised, tmp_path):
    s, storage, d = optimised
    shown = tuning.show_study("cv", storage)
    assert isinstance(shown, StudyDetail)
    assert shown.cross_validation == s.cross_validation and shown.recommendation == s.recommendation
    assert shown.heldout_verdict == s.heldout_verdict
    # study export writes the tuned set (the study's best trial), saying what optimise recommended
    path, p = tuning.export_study("cv", tmp_path / "x.toml", storage)
    assert p.to_dict() | {"name": "x"} == tuning.best_params("cv", storage).to_dict() | {"name": "x"}
    text = path.read_text()
    assert ("recommended the thesis preset" in text) == (s.recommendation.set != "optimised")


def test_a_study_with_another_aggregate_is_not_resumed(logs, tmp_path):
    train, _ = logs
    storage = f"sqlite:///{tmp_path / 's.db'}"
    s = tuning.optimise(train, [], trials=6, storage=storage, study_name="m", seed=1, out=None, aggregate="max")
    assert s.aggregate == "max" and s.best.train_check == max(r["rmse"] for r in s.table[0].per_log)
    assert s.best.values[0] == s.best.train_check  # the canonical re-score, as the study combined it
    assert tuning.show_study("m", storage).config["aggregate"] == "max"
    with pytest.raises(YawtuneError, match="by the max, this run by the mean"):
        tuning.optimise(train, [], trials=8, storage=storage, study_name="m", seed=1, out=None)


def test_cv_chooses_the_configuration_the_study_then_tunes(logs, tmp_path):
    """With variant switches searched, --cv cross-validates the thresholds alone and each
    switch, and the study tunes the configuration with the best cross-validated mean."""
    train, _ = logs
    space = tuning.parse_space(["variants=guard"])
    s = tuning.optimise(train, [], trials=6, space=space, storage=f"sqlite:///{tmp_path / 's.db'}",
                        study_name="v", seed=1, out=None, cv=2)
    cv = s.cross_validation
    assert [c.label for c in cv.configurations] == ["tuned thresholds", "tuned + guard"]
    best = min(cv.configurations, key=lambda c: c.tuned.mean)
    assert cv.chosen == best.label and cv.verdict.tuned == best.tuned
    assert ("guard" in s.space["search"]) == (cv.chosen == "tuned + guard")
    # the library call with configurations (as variants.Configuration) gives the same numbers
    from yawtune.tuning.variants import Configuration

    again = cross_validate(train, 2, [Configuration("tuned thresholds"), Configuration("tuned + guard",
                                                                                        variants=("guard",))],
                           trials=6, seed=1)
    assert [c.tuned for c in again.configurations] == [c.tuned for c in cv.configurations]
