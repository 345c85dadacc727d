"""The parameter catalogue (yawtune.filters.params.PARAMETERS) and the annotated TOML."""

from __future__ import annotations

import dataclasses
import math

import pytest

from yawtune.errors import YawtuneError
from yawtune.filters.params import PARAMETERS, PRESETS, FilterParams
from yawtune.tuning import UNITS


def test_the_catalogue_has_every_field_of_filter_params_in_order():
    names = [f.name for f in dataclasses.fields(FilterParams) if f.name != "name"]
    assert list(PARAMETERS) == names
    for spec in PARAMETERS.values():
        assert spec.unit and spec.valid and spec.meaning and spec.section, spec.name
        assert "\n" not in spec.meaning  # one line


def test_validation_uses_the_catalogue_ranges():
    # the edges: closed where the catalogue says so, open where it does not
    ok = {"alpha_max": (0.0, 1.0), "trust_step": (1.0,), "mean_size": (1, 100_000), "period": (1, 100_000)}
    for name, values in ok.items():
        for v in values:
            assert getattr(FilterParams().replace(**{name: v}), name) == v
    bad = {"th_gyro": (0.0, -1.0, math.inf, math.nan), "trust_step": (0.0, 1.5), "alpha_max": (-0.1, 1.1),
           "mean_size": (0, 100_001), "tilt": ("sideways",), "heading": ("north",)}
    for name, values in bad.items():
        for v in values:
            with pytest.raises(YawtuneError, match=f"parameter {name} = "):
                FilterParams().replace(**{name: v})
    assert not PARAMETERS["th_diff"].ok(math.inf) and PARAMETERS["th_diff"].ok(1e9)


def test_the_tuner_units_come_from_the_catalogue():
    assert UNITS["th_norm"] == PARAMETERS["th_norm"].unit == "G/period"
    assert UNITS["mean_size"] == "samples"


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_the_annotated_toml_reads_back_as_the_same_set(tmp_path, name):
    p = PRESETS[name].replace(hold=True, tilt="thesis")
    path = tmp_path / "p.toml"
    text = p.to_toml(annotated=True)
    path.write_text(text, encoding="utf-8")
    back = FilterParams.from_toml(path)
    assert back == p and back.name == p.name
    comments = [line for line in text.splitlines() if line.startswith("# th_norm")]
    assert comments == ["# th_norm [G/period; > 0 (1e9: off)]: " + PARAMETERS["th_norm"].meaning
                        + "; thesis §3.3, §4.2.2, Tab. 3"]
