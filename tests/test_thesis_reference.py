"""The thesis filter's kernels reproduce, bit for bit, the numbers they computed before
they were rewritten for speed (the fixture of tests/data/make_thesis_reference.py)."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from yawtune.calibration import Calibration
from yawtune.filters.params import FilterParams
from yawtune.filters.thesis import ThesisFilter

DATA = Path(__file__).resolve().parent / "data"
sys.path.insert(0, str(DATA))
import make_thesis_reference as ref  # noqa: E402

EXPECTED = json.loads((DATA / "thesis_reference.json").read_text())
INPUTS = dict(np.load(DATA / "thesis_reference_inputs.npz"))


def test_fixture_covers_every_stage_and_output():
    assert len(EXPECTED) == 3 * 3 + len(ref.configs()) * 9
    assert len(INPUTS["t"]) == ref.N


def test_kernels_reproduce_the_reference_bit_for_bit():
    got = ref.compute(INPUTS)
    wrong = sorted(k for k in EXPECTED if got.get(k) != EXPECTED[k])
    assert not wrong, f"{len(wrong)} of {len(EXPECTED)} outputs differ, e.g. {wrong[:5]}"


@pytest.mark.parametrize("tilt, variant", [("corrected", "thesis"), ("thesis", "reject"), ("off", "concept1")])
def test_chunks_across_block_edges_reproduce_the_reference(tilt, variant):
    # cuts next to powers of two: where a blocked or unrolled kernel changes its path
    f64 = {k: v.astype(np.float64) for k, v in INPUTS.items()}
    cal = Calibration(gyro_bias=f64["bias"], hard_iron=f64["hard_iron"], soft_iron=f64["soft_iron"])
    key, _, _, kw = next(c for c in ref.configs() if c[1] == tilt and c[2] == variant)
    f = ThesisFilter(FilterParams(**kw), cal, variant)
    cuts = [0, 1, 2, 7, 8, 9, 255, 256, 257, 511, 1024, 1031, 2047, 2048, 2399, 2400]
    parts = [f.update(f64["t"][a:b], f64["gyro"][a:b], f64["mag"][a:b], f64["roll"][a:b], f64["pitch"][a:b])
             for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
    for name in parts[0]:
        whole = np.concatenate([p[name] for p in parts])
        assert ref.digest(whole) == EXPECTED[f"filter/{key}/{name}"], name
