"""yaw_filter.h: a parameter set as the firmware's #defines, and parsed back."""

import shutil
import subprocess

import numpy as np
import pytest

from yawtune.errors import YawtuneError
from yawtune.filters.header import parse_c_header
from yawtune.filters.params import FilterParams

TOML = """[filter]
th_gyro = 0.4172
th_norm = 0.0833
th_diff = 1.2345678901234567
mean_size = 37
period = 7
alpha_max = 0.05
trust_step = 0.25
tilt = "thesis"
heading = "absolute"
hold = true
"""


def test_header_round_trips_the_toml(tmp_path):
    path = tmp_path / "best.toml"
    path.write_text(TOML)
    params = FilterParams.from_toml(path)
    header = params.to_c_header()
    values = parse_c_header(header)
    # each float as the shortest decimal of its C float (float32), which reads back as that float32
    want = {k: float(str(np.float32(v))) if isinstance(v, float) else v
            for k, v in params.to_dict().items() if k != "name"}
    assert values == want
    assert all(np.float32(values[k]) == np.float32(v) for k, v in params.to_dict().items() if isinstance(v, float))
    # units and the derived sample time of correct_yaw: 7 samples × 10 ms
    assert "#define YAW_FILTER_TH_DIFF" in header and "1.2345679f" in header
    assert "/* deg per filter period" in header and "/* G per filter period" in header
    assert "#define YAW_FILTER_SAMPLE_TIME       70 " in header
    assert "#define YAW_FILTER_MEAN_SIZE         37 " in header


@pytest.mark.parametrize("preset", ["tab3", "tab4", "tab5", "tab6"])
def test_presets_round_trip(preset):
    p = FilterParams.preset(preset)
    assert FilterParams.from_dict(parse_c_header(p.to_c_header())) == p


def test_bad_define_is_one_line():
    with pytest.raises(YawtuneError, match=r"yaw_filter.h: line 2: YAW_FILTER_TH_GYRO = 'abc' is not a valid value"):
        parse_c_header("/* x */\n#define YAW_FILTER_TH_GYRO abc\n")
    with pytest.raises(YawtuneError, match="YAW_FILTER_TILT"):
        parse_c_header("#define YAW_FILTER_TILT 7\n")
    assert parse_c_header("#define OTHER 1\n#define YAW_FILTER_PERIOD (12)  // ms\n") == {"period": 12}


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler (cc) on this machine")
def test_header_compiles_as_c(tmp_path):
    (tmp_path / "yaw_filter.h").write_text(FilterParams.preset("tab4").to_c_header())
    (tmp_path / "main.c").write_text('#include <stdio.h>\n#include "yaw_filter.h"\n'
                                     'int main(void){printf("%g %d\\n", YAW_FILTER_TH_DIFF, YAW_FILTER_PERIOD);}\n')
    subprocess.run(["cc", "-Wall", "-Werror", "-o", str(tmp_path / "m"), str(tmp_path / "main.c")], check=True)
    assert subprocess.run([str(tmp_path / "m")], capture_output=True, text=True).stdout == "0.2 10\n"
