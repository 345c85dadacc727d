"""SIGTERM (``kill PID``, a scheduler ending a job) handled as Ctrl-C in every stage of
``yawtune report``: exit 130 with the interrupt's message, no forked child left running and
no temporary file left behind, the earlier report untouched (docs/optimise.md, "Signals")."""

import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

# Runs the CLI as `python -m yawtune` does, and says on stderr when the report enters a stage
# (its own progress goes there too, every 5 s, too coarse to aim a signal with).
STAGES = '''
import sys
from yawtune.report import build

_step = build.ReportProgress.step


def step(self, stage, fraction):
    if stage is not None and stage != self._stage:
        sys.stderr.write(f"STAGE {stage}\\n")
        sys.stderr.flush()
    _step(self, stage, fraction)


build.ReportProgress.step = step
from yawtune.cli.common import main

sys.argv[0] = "yawtune"
main()
'''


def _session_processes(sid: int) -> list[str]:
    """The processes of session ``sid`` that are not zombies: ``pid command``."""
    alive = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()  # after "pid (comm) ": state ppid pgrp session
        if int(fields[3]) == sid and fields[0] != "Z":
            alive.append(f"{d.name} {stat[stat.index('(') + 1:stat.rindex(')')]}")
    return alive


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def numba_cache(tmp_path_factory) -> Path:
    """One numba cache for every case, warmed by an emulation and a replay first (a cold
    cache would make the first case's stages seconds longer)."""
    cache = tmp_path_factory.mktemp("numba")
    env = dict(os.environ, PYTHONPATH=str(REPO), NUMBA_CACHE_DIR=str(cache))
    done = subprocess.run([sys.executable, "-m", "yawtune", "replay", str(REPO / "logs" / "static.csv"), "--json"],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return cache


@pytest.mark.slow
@pytest.mark.parametrize("stage, after", [("emulating", 0.5), ("optimisation", 1.0), ("figures", 0.3),
                                          ("summary table", 0.3), ("writing", 0.5)])
def test_sigterm_in_each_report_stage_ends_it_as_ctrl_c_does(tmp_path, numba_cache, stage, after):
    (tmp_path / "stages.py").write_text(STAGES)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "reports" / "evaluation.pdf"
    out.parent.mkdir()
    out.write_bytes(b"%PDF-1.4 the earlier report\n")
    before = _sha(out)
    env = dict(os.environ, PYTHONPATH=f"{tmp_path}{os.pathsep}{REPO}", NUMBA_CACHE_DIR=str(numba_cache),
               TMPDIR=str(tmp), PYTHONUNBUFFERED="1", COLUMNS="200")
    p = subprocess.Popen([sys.executable, "-m", "stages", "report", "--quick", "--out", str(out)], cwd=tmp_path,
                         env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    seen = []
    try:
        for line in p.stderr:
            if line.startswith("STAGE "):
                seen.append(line[6:].strip())
                if seen[-1] == stage:
                    break
        assert seen and seen[-1] == stage, (stage, seen)
        time.sleep(after)
        assert p.poll() is None, "the report ended before the signal"
        p.send_signal(signal.SIGTERM)
        rest_out, rest_err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    err = [x for x in rest_err.splitlines() if x.strip() and not x.startswith("STAGE ")]
    assert "Traceback" not in rest_err, rest_err
    assert p.returncode == 130, (p.returncode, rest_err)
    assert err[-1] == f"yawtune: interrupted; the report was not written ({out} is the earlier one, untouched)", err
    # every process it forked (the emulation's, the peers', the variants', the page writers)
    # has ended: the session it was started in is empty
    deadline = time.monotonic() + 3
    while _session_processes(p.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _session_processes(p.pid) == []
    assert list(tmp.iterdir()) == []  # no yawtune-pages-* part PDFs
    assert sorted(x.name for x in out.parent.iterdir()) == ["evaluation.pdf"]  # no partial PDF, no figures/
    assert _sha(out) == before
