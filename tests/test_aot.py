"""yawtune._aot: the ahead-of-time kernels give the JIT's numbers bit for bit, are used only
when current and when the arguments fit, and a first run that compiles says so once."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from yawtune import _aot
from yawtune.filters.params import FilterParams
from yawtune.filters.thesis import filter_steps
from yawtune.io import load_log
from yawtune.replay import PreparedLog
from yawtune.scoring._pass import score_pass

REPO = Path(__file__).resolve().parents[1]

needs_aot = pytest.mark.skipif(not _aot.available(), reason="yawtune._kernels not built (python setup.py build_ext "
                                                            "--inplace, or pip install)")


def _steps():
    prepared = PreparedLog(load_log(REPO / "logs" / "static_magnet.csv"))
    return prepared, prepared.steps("thesis")


@needs_aot
def test_sensor_filter_and_score_equal_the_jit_bit_for_bit(monkeypatch):
    log, steps = _steps()
    params = FilterParams()
    aot = filter_steps(steps, params)
    t = np.ascontiguousarray(log.t, dtype=np.float64)
    ref = np.linspace(0.0, 3.0, len(t))  # a slow turn as the reference
    mask = np.ones(len(t), dtype=np.bool_)
    work = np.empty((2, len(t)))
    got = _aot.compiled(score_pass).aot(aot["yaw"], aot["ready"], ref, mask, np.zeros(1), False, False, True,
                                             work, t, True)

    monkeypatch.setattr(_aot, "_module", False)
    monkeypatch.setattr(_aot, "_entries", {})
    from yawtune.filters.thesis._core import _filter_kernel

    assert _aot.compiled(_filter_kernel) is _filter_kernel  # without the extension: the JIT itself
    _, jit_steps = _steps()
    for name in ("d_norm", "mag_heading", "d_yaw_gyro"):
        assert getattr(steps, name).tobytes() == getattr(jit_steps, name).tobytes(), name
    jit = filter_steps(jit_steps, params)
    for name, values in aot.items():
        assert values.tobytes() == jit[name].tobytes(), name
    want = score_pass(jit["yaw"], jit["ready"], ref, mask, np.zeros(1), False, False, True, work, t, True)
    assert np.array(got).tobytes() == np.array(want).tobytes()
    assert len(t) // 2 < got[0] <= len(t)  # most of the log scored: the comparison is not of empty passes


@needs_aot
def test_arguments_the_build_does_not_take_go_to_the_jit():
    rng = np.random.default_rng(3)
    yaw = rng.normal(size=2000).cumsum()
    ready = np.ones(2000, dtype=np.bool_)
    entry = _aot.compiled(score_pass)
    args = (np.zeros(2000), np.ones(2000, dtype=np.bool_), np.zeros(1), False, False, False, np.empty((2, 2000)),
            np.zeros(0), False)
    strided = np.repeat(yaw, 2)[::2]  # the same values, not contiguous: the build would read them wrongly
    assert not strided.flags.c_contiguous
    want = np.array(score_pass(yaw, ready, *args)).tobytes()
    assert np.array(entry(strided, ready, *args)).tobytes() == np.array(entry.aot(yaw, ready, *args)).tobytes() == want
    # a float32 heading: the JIT compiles for it (the build takes float64 only)
    assert entry(yaw.astype(np.float32), ready, *args)[0] == 2000


def test_a_stale_build_is_not_used(monkeypatch):
    class Stale:
        @staticmethod
        def source_digest():
            return _aot.source_digest() ^ 1

    monkeypatch.setattr(_aot, "_module", None)
    monkeypatch.setitem(sys.modules, "yawtune._kernels", Stale)
    assert not _aot.available()
    monkeypatch.setattr(_aot, "_module", None)
    monkeypatch.setenv("YAWTUNE_NO_AOT", "1")
    assert not _aot.available()


_KERNEL = """
import sys
from numba import njit
from yawtune import _aot

_aot.announce_compiles()

@njit(cache=True)
def twice(x):
    return 2 * x

@njit(cache=True)
def thrice(x):
    return 3 * x

print(twice(2) + thrice(2))
"""


def _run_on_a_terminal(env: dict, cwd: Path) -> tuple[str, str]:
    """(stdout, stderr) of ``import kern``, stderr on a pseudo-terminal (the line is for a
    terminal only)."""
    import pty

    master, slave = pty.openpty()
    try:
        res = subprocess.run([sys.executable, "-c", "import kern"], env=env, stdout=subprocess.PIPE, stderr=slave,
                             text=True, check=True, cwd=cwd, timeout=120)
    finally:
        os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:  # EIO: the terminal's other end is closed and everything read
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    return res.stdout, b"".join(chunks).decode()


@pytest.mark.slow
def test_only_a_first_run_says_it_compiles(tmp_path):
    (tmp_path / "kern.py").write_text(textwrap.dedent(_KERNEL))
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"),
               PYTHONPATH=os.pathsep.join([str(REPO), str(tmp_path)]))
    out, first = _run_on_a_terminal(env, tmp_path)
    assert out.strip() == "10"
    assert first.count(_aot.MESSAGE) == 1  # two kernels compiled, one line
    out, second = _run_on_a_terminal(env, tmp_path)
    assert out.strip() == "10" and _aot.MESSAGE not in second  # both loaded from the cache
    # piped, a compile says nothing: logs and golden files do not depend on the cache
    (tmp_path / "cache2").mkdir()
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "cache2")
    res = subprocess.run([sys.executable, "-c", "import kern"], env=env, capture_output=True, text=True, check=True,
                         cwd=tmp_path)
    assert res.stdout.strip() == "10" and _aot.MESSAGE not in res.stderr
