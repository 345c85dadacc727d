"""Log manifests: a good one is read; each kind of bad entry is one line naming the entry."""

import pytest

from yawtune.errors import YawtuneError
from yawtune.manifest import read_manifest

GOOD = '''
[[log]]
path = "a.csv"
clean = [[0, 120], [200, 300]]
checkpoints = [[245, 0], [100, 90.5]]
calibration = "cal.toml"

[[log]]
path = "sub/b.csv"
split = "held-out"
clean = "0:1,2:3"
checkpoints = ["5:-90"]
label = "bee"
'''


@pytest.fixture
def folder(tmp_path):
    (tmp_path / "a.csv").write_text("t\n0\n")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "b.csv").write_text("t\n1\n")  # another log: a copy of a.csv is refused
    (tmp_path / "cal.toml").write_text("[calibration]\nhard_iron = [0.01, -0.02, 0.03]\n")
    return tmp_path


def write(folder, text):
    p = folder / "flights.toml"
    p.write_text(text)
    return p


def test_good_manifest(folder):
    m = read_manifest(write(folder, GOOD))
    a, b = m.entries
    assert (a.index, a.path, a.split, a.label) == (1, folder / "a.csv", "train", "a")
    assert a.clean == [(0.0, 120.0), (200.0, 300.0)]
    assert a.checkpoints == [(100.0, 90.5), (245.0, 0.0)]  # sorted by time
    assert a.load_calibration().hard_iron.tolist() == [0.01, -0.02, 0.03]
    assert (b.split, b.label, b.clean, b.checkpoints, b.calibration) == (
        "held-out", "bee", [(0.0, 1.0), (2.0, 3.0)], [(5.0, -90.0)], None)
    assert m.train == [a] and m.held_out == [b]


BAD = [
    ('[[log]]\nsplit = "train"\n', r"flights.toml: log 1: needs path = \"FILE\""),
    ('[[log]]\npath = "a.csv"\n[[log]]\npath = "nope.csv"\n', r"flights.toml: log 2 \(nope.csv\): no such log file"),
    ('[[log]]\npath = "a.csv"\nsplit = "test"\n', r"log 1 \(a.csv\): split 'test': choose train or held-out"),
    ('[[log]]\npath = "a.csv"\nclean = [[5, 1]]\n', r"log 1 \(a.csv\): clean window \[5, 1\]: the end must be after"),
    ('[[log]]\npath = "a.csv"\nclean = [[0, "x"]]\n', r"log 1 \(a.csv\): clean entry \[0, 'x'\]: a pair of two"),
    ('[[log]]\npath = "a.csv"\nclean = "0-5"\n', r"log 1 \(a.csv\): clean '0-5': write it as"),
    ('[[log]]\npath = "a.csv"\ncheckpoints = [[1, 2, 3]]\n', r"log 1 \(a.csv\): checkpoints entry \[1, 2, 3\]"),
    ('[[log]]\npath = "a.csv"\ncalibration = "missing.toml"\n', r"log 1 \(a.csv\): .*missing.toml: no such calib"),
    ('[[log]]\npath = "a.csv"\nwindows = [[0, 1]]\n', r"log 1 \(a.csv\): unknown key 'windows'"),
    ('[[log]]\npath = "a.csv"\n[[log]]\npath = "./a.csv"\n', r"log 2 \(./a.csv\): the same file as log 1"),
    ('[[log]]\npath = "a.csv"\n[[log]]\npath = "sub/b.csv"\nlabel = "a"\n', r"log 2 \(sub/b.csv\): label .a. is alr"),
    ('[[log]]\npath = "a.csv"\nsplit = "held-out"\n', r"flights.toml: every log is held-out"),
    ('title = "x"\n', r"flights.toml: unknown table 'title'"),
    ('', r"flights.toml: no logs"),
    ('[[log]\n', r"flights.toml: the manifest file does not parse as TOML"),
]


@pytest.mark.parametrize(("text", "message"), BAD)
def test_bad_entries(folder, text, message):
    with pytest.raises(YawtuneError, match=message) as exc:
        read_manifest(write(folder, text))
    assert "\n" not in str(exc.value)


def test_missing_manifest(tmp_path):
    with pytest.raises(YawtuneError, match="no such manifest file"):
        read_manifest(tmp_path / "flights.toml")
