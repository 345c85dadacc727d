"""One output, one "tab3": the presets a study is compared with are the presets under its
own variant switches, named for them, in the result table and in the cross-validation."""

import re
import shutil
from pathlib import Path

import pytest

from yawtune import tuning
from yawtune.tuning.cv import cross_validate
from yawtune.tuning.objective import score_sets
from yawtune.tuning.results import preset_sets
from yawtune.tuning.space import parse_space
from yawtune.tuning.variants import configurations

REPO = Path(__file__).resolve().parents[2]


def test_presets_under_a_switch_are_named_for_it():
    assert [p.name for p in preset_sets(parse_space())] == ["tab3", "tab4", "tab5", "tab6"]
    blended = preset_sets(parse_space(["blend=time_constant"]))
    assert [p.name for p in blended] == ["tab3 (+blend)", "tab4 (+blend)", "tab5 (+blend)", "tab6 (+blend)"]
    assert all(p.blend == "time_constant" for p in blended) and blended[0].th_diff == 0.1


@pytest.mark.slow
def test_the_cross_validation_compares_the_chosen_configuration_with_its_own_presets():
    (tc,) = [c for c in configurations(["blend"]) if c.label == "tuned time_constant (open)"]
    suite = tuning.THESIS_SUITE.with_changes(scenarios=["static_magnet", "rotations_magnet"], train_seeds=[1, 2],
                                             heldout_seeds=[101], duration=5)
    train, _ = tuning.suite_logs(suite)
    cv = cross_validate(train, 2, [tc], trials=2, seed=1, filter_name="thesis", objective="rmse")
    assert [p.name for p in cv.presets] == ["tab3 (+blend)", "tab4 (+blend)", "tab5 (+blend)", "tab6 (+blend)"]
    assert "(+blend)" in cv.verdict.line
    # the numbers are those of the presets under the blend, not of the plain presets
    (own,) = score_sets(preset_sets(tc.space())[:1], train, "thesis", "rmse")
    (plain,) = score_sets(preset_sets(parse_space())[:1], train, "thesis", "rmse")
    assert cv.presets[0].score.mean == pytest.approx(own["by_split"]["train"])
    assert abs(own["by_split"]["train"] - plain["by_split"]["train"]) > 1e-3


@pytest.mark.slow
def test_the_sets_table_shows_the_switches(run, tmp_path, monkeypatch):
    for f in ("small_de.csv", "small_de.json"):
        shutil.copy(REPO / "tests" / "data" / f, tmp_path)
    monkeypatch.chdir(tmp_path)
    code, out, err = run("optimise", "small_de.csv", "--trials", "2", "--seed", "1", "--workers", "1",
                         "--no-progress", "--storage", "sqlite:///s.db", "--study", "s",
                         "--param", "blend=time_constant")
    assert code == 0, err
    sets = out.split("the sets", 1)[1].split("mean over the logs", 1)[0]
    assert "variants" in sets
    rows = {line.split("│")[1].strip(): line.split("│")[-2].strip() for line in sets.splitlines()
            if line.startswith("│")}
    assert rows["optimised"] == "blend" and rows["tab3 (+blend)"] == "blend"
    scores = out.split("mean over the logs", 1)[1]
    assert "tab3 (+blend)" in scores and not re.search(r"│ tab3 +│", scores)  # no plain tab3 beside it
