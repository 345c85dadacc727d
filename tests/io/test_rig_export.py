"""An export of a public IMU data set's layout (tests/io/rig_export.py: a title line, a
group line over a component line, SI units, rounded repeated stamps, missing samples, one
decimal comma) replays by position (``#N``) with the scores of the log it was made from."""

from __future__ import annotations

from pathlib import Path

import pytest
from rig_export import COLUMNS, mapping_text, write_rig_export

from yawtune import load_log, replay
from yawtune.log import Log

REPO = Path(__file__).resolve().parents[2]
LOG = REPO / "logs" / "static_magnet.csv"


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    d = tmp_path_factory.mktemp("rig")
    log = load_log(LOG)
    path = d / "rig.csv"
    info = write_rig_export(log, path, sidecar=REPO / "logs" / "static_magnet.yawtune.json")
    mapping = d / "rig.toml"
    mapping.write_text(mapping_text(), encoding="utf-8")
    return log, path, mapping, info


def _scores(log):
    return {r["label"]: r["scores"] for r in replay(log, keep_outputs=False).to_json()["results"]}


def test_the_export_reads_by_position_with_one_warning_per_repair(made):
    log, path, mapping, info = made
    read = load_log(path, mapping=mapping)
    assert len(read) == len(info["rows"]) == len(log) - 9
    assert read.meta["warnings"][:2] == [
        f"1 cell(s) with a decimal comma in a file of decimal points, first at line {info['comma_line']}: "
        "read as numbers",
        f"4 repeated time stamp(s) (rounded, within one median step), first at line {info['repeat_line']}: "
        "spread evenly between their neighbours (--strict-time refuses them)",
    ]
    # units converted back: rad/s → deg/s, m/s² → g, µT → G
    for name, _factor, _unit in COLUMNS[1:]:
        expected = log.array(name)[info["rows"]]
        got = read.array(name)
        tol = 5e-3 if name == "gyro_z" else 1e-9  # the decimal-comma cell was written with 3 digits
        assert abs(got - expected).max() <= tol * max(1.0, abs(expected).max()), name
    # a repaired stamp lies halfway between its neighbours
    t = read.t
    r = list(info["rows"]).index(500)
    assert t[r] == pytest.approx((t[r - 1] + t[r + 1]) / 2)


def test_the_export_replays_with_the_scores_of_its_log(made):
    log, path, mapping, info = made
    original = _scores(log)
    exported = _scores(load_log(path, mapping=mapping))
    same_rows = _scores(Log(log.data.iloc[info["rows"]].reset_index(drop=True), source="kept", meta=dict(log.meta)))
    assert original.keys() == exported.keys() == same_rows.keys()
    for label in original:
        for score in ("rmse", "drift", "max_abs"):
            # the missing samples move the scores a little; the repaired stamps and the
            # conversions hardly at all
            assert exported[label][score] == pytest.approx(original[label][score], abs=0.2), (label, score)
            assert exported[label][score] == pytest.approx(same_rows[label][score], abs=2e-3), (label, score)


def test_the_export_is_refused_with_strict_time(made):
    from yawtune.errors import YawtuneError

    _log, path, mapping, info = made
    with pytest.raises(YawtuneError, match=rf"time repeats at line {info['repeat_line']} "):
        load_log(path, mapping=mapping, strict_time=True)
    strict = path.with_name("strict.toml")
    strict.write_text(mapping_text().replace("header_lines = 2", 'header_lines = 2\ntime = "strict"'))
    with pytest.raises(YawtuneError, match=rf"time repeats at line {info['repeat_line']} "):
        load_log(path, mapping=strict)
