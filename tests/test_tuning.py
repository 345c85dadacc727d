"""The optimiser (design §9): a short study beats tab4, resume after SIGKILL, worker
processes on one journal file, a real PostgreSQL server, bad input.

The logs are small generated ones (two minutes at 100 Hz, ground truth, turns, a
magnet pass, gyro drift, a magnetometer as noisy as with the motors running), so the
studies here take seconds."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

from yawtune import tuning
from yawtune.filters.params import FilterParams
from yawtune.io.i8quatplay import write_i8quatplay
from yawtune.log import log_from_arrays
from yawtune.tilt import body_field

REPO = Path(__file__).resolve().parents[1]
FIELD_NED = np.array([0.202, 0.0, 0.442])  # G, Würzburg (20.2 µT horizontal, 44.2 µT down)


def synthetic_log(seed: int, duration: float = 120.0, rate: float = 100.0):
    """A level log with truth: 20 s at rest (gyro bias), three 90° turns, one magnet
    pass that bends the field, gyro noise 0.3 deg/s and a bias that creeps by
    0.0016 deg/s per s after the calibration, magnetometer noise 8 mG per axis (≈2.3°
    of heading: the motors running, unlike the bench tests tab4 was chosen for)."""
    rng = np.random.default_rng(seed)
    n = int(duration * rate)
    t = np.arange(n) / rate
    yaw_rate = np.zeros(n)
    for start in (30.0, 60.0, 95.0):
        i = int(start * rate)
        yaw_rate[i:i + int(4 * rate)] = 22.5 * rng.choice([-1.0, 1.0])
    truth = np.cumsum(yaw_rate) / rate
    m = body_field(truth, np.zeros(n), np.zeros(n), FIELD_NED)
    disturbed = np.zeros(n)
    a, b = int((45 + 5 * rng.random()) * rate), int((55 + 5 * rng.random()) * rate)
    bump = np.sin(np.linspace(0, np.pi, b - a))
    m[a:b, 1] += 0.2 * bump
    m[a:b, 0] += 0.06 * bump
    disturbed[a:b] = 1
    m += rng.normal(0, 0.008, m.shape)
    gz = yaw_rate + rng.normal(0, 0.3, n)
    gz[2000:] += 0.02 + 0.0016 * (t[2000:] - 20.0)
    return log_from_arrays(f"synthetic#{seed}", t=t, gyro_z=gz, mag_x=m[:, 0], mag_y=m[:, 1], mag_z=m[:, 2],
                           truth_yaw=truth, truth_disturbed=disturbed)


@pytest.fixture(scope="module")
def log_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("tuning_logs")
    paths = []
    for seed in range(3):
        p = d / f"synthetic{seed}.csv"
        write_i8quatplay(synthetic_log(seed), p)
        paths.append(p)
    return paths


def yawtune(*args, check=False, timeout=180, **kw) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-m", "yawtune", *map(str, args)], capture_output=True, text=True,
                       env=env, timeout=timeout, **kw)
    if check:
        assert r.returncode == 0, r.stderr
    return r


def finished(storage: str, study: str) -> dict[int, tuple]:
    """{trial number: (params, values)} of the study's finished trials."""
    import optuna

    st = tuning.open_storage(storage, create=False)
    try:
        s = optuna.load_study(study_name=study, storage=st)
        return {t.number: (t.params, tuple(t.values)) for t in s.get_trials(deepcopy=False)
                if t.state == optuna.trial.TrialState.COMPLETE}
    finally:
        tuning.close_storage(st)


def test_a_30_trial_study_beats_tab4_on_the_training_logs(tmp_path):
    train = [tuning.tuning_log(synthetic_log(s), f"synthetic#{s}", tuning.SPLIT_TRAIN) for s in (0, 1)]
    held = [tuning.tuning_log(synthetic_log(7), "synthetic#7", tuning.SPLIT_HELDOUT)]
    out = tmp_path / "best.toml"
    s = tuning.optimise(train, held, trials=30, storage=f"journal:{tmp_path / 'study.log'}", study_name="short",
                        seed=3, out=out)
    rows = {r["name"]: r for r in s["table"]}
    best, tab4 = rows["optimised"], rows["tab4"]
    assert s["trials"]["finished"] == 30 and s["trials"]["this_run"] == 30
    # the hand-tuned set on these logs (3.59 before its warm-up was scored too: docs/scoring.md)
    assert tab4["train"] == pytest.approx(3.65, abs=0.05)
    assert best["train"] < 0.8 * tab4["train"], (best["train"], tab4["train"])
    # what the study minimised (compiled fast path) is the library's score_run rmse of the same set
    assert s["best"]["values"][0] == pytest.approx(best["train"], rel=1e-9)
    assert best["heldout"] is not None and best["gap"] == pytest.approx(best["heldout"] - best["train"])
    assert set(s["importances"]) == {"th_gyro", "th_norm", "th_diff", "mean_size"}
    # the TOML is what replay --params reads, and it holds the recommended set: the best set, or
    # the best preset where the best set does not beat it on the held-out log
    verdict = s.heldout_verdict
    assert s.recommendation.set == ("optimised" if verdict.tuned_wins else verdict.best_preset)
    written = rows[s.recommendation.set]
    p = FilterParams.from_toml(out)
    assert (p.th_gyro, p.th_norm, p.th_diff, p.mean_size) == tuple(written["params"][k] for k in
                                                                  ("th_gyro", "th_norm", "th_diff", "mean_size"))
    assert tuning.Evaluator(train, "thesis", "rmse").values(p)[0] == pytest.approx(written["train"], rel=1e-9)


def test_resume_after_sigkill_loses_and_duplicates_no_trial(tmp_path, log_files):
    storage = str(tmp_path / "yawtune.db")
    args = ["optimise", *log_files[:2], "--storage", storage, "--study", "resume", "--seed", "1",
            "--out", tmp_path / "best.toml", "--no-progress"]
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen([sys.executable, "-m", "yawtune", *map(str, args), "--trials", "5000"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    try:
        deadline = time.monotonic() + 120
        seen = {}
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.3)
            if Path(storage).exists():
                try:
                    seen = finished(storage, "resume")
                except Exception:  # noqa: BLE001 - the study may not exist yet
                    continue
                if len(seen) >= 25:
                    break
        assert proc.poll() is None, proc.stderr.read().decode()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    before = finished(storage, "resume")
    assert len(before) >= len(seen) >= 25
    for number, trial in seen.items():          # what was seen finished is still there, unchanged
        assert before[number] == trial
    target = len(before) + 15
    r = yawtune(*args, "--trials", target, "--json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    after = finished(storage, "resume")
    assert summary["trials"]["before"] == len(before)
    assert summary["trials"]["this_run"] == 15 and len(after) == target
    for number, trial in before.items():
        assert after[number] == trial
    params = [tuple(sorted(p.items())) for p, _ in after.values()]
    assert len(set(params)) == len(params)      # no trial was run twice


def test_two_worker_processes_on_one_journal_file_add_up(tmp_path, log_files):
    storage = str(tmp_path / "study.log")
    common = ["optimise", *log_files[:2], "--storage", storage, "--study", "shared", "--json",
              "--out", tmp_path / "best.toml"]
    yawtune(*common, "--trials", "1", check=True)   # the study exists before the workers race
    env = dict(os.environ, PYTHONPATH=str(REPO))
    # two independent commands on the one journal file, the first with two worker processes
    cmds = [[*common, "--trials", "400", "--workers", "2", "--seed", "1"], [*common, "--trials", "400", "--seed", "2"]]
    procs = [subprocess.Popen([sys.executable, "-m", "yawtune", *map(str, c)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=env) for c in cmds]
    outs = [p.communicate(timeout=300) for p in procs]
    for p, (_, err) in zip(procs, outs, strict=True):
        assert p.returncode == 0, err
    a, b = (json.loads(out) for out, _ in outs)
    total = finished(storage, "shared")
    assert a["trials"]["this_run"] > 0 and b["trials"]["this_run"] > 0
    assert 1 + a["trials"]["this_run"] + b["trials"]["this_run"] == len(total)
    assert 400 <= len(total) <= 400 + 2                    # running trials are finished, never dropped


# ---- PostgreSQL -----------------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def postgres_url():
    """YAWTUNE_TEST_POSTGRES_URL (set by .ci/run), else a throw-away server of Debian's
    postgresql package started here as user postgres; skipped only when neither exists."""
    url = os.environ.get("YAWTUNE_TEST_POSTGRES_URL")
    if url:
        yield url
        return
    bins = sorted(Path("/usr/lib/postgresql").glob("*/bin/initdb"))
    initdb = shutil.which("initdb") or (str(bins[-1]) if bins else None)
    if initdb is None:
        pytest.skip("no PostgreSQL server: YAWTUNE_TEST_POSTGRES_URL is unset and initdb is not installed "
                    "(apt-get install postgresql, or run .ci/run)")
    bindir = Path(initdb).resolve().parent
    import tempfile

    top = Path(tempfile.mkdtemp(prefix="yawtune-pg-"))  # not under pytest's root-only tmp tree
    data = top / "data"
    port = _free_port()
    run_as: list[str] = []
    if os.geteuid() == 0:  # initdb refuses to run as root
        import pwd

        try:
            pg = pwd.getpwnam("postgres")
        except KeyError:
            shutil.rmtree(top, ignore_errors=True)
            pytest.skip("no PostgreSQL server: running as root and there is no postgres user to run initdb as")
        os.chown(top, pg.pw_uid, pg.pw_gid)
        run_as = ["su", "postgres", "-c"]

    def run(cmd: str) -> subprocess.CompletedProcess:
        full = run_as + [cmd] if run_as else ["sh", "-c", cmd]
        return subprocess.run(full, capture_output=True, text=True, timeout=120)

    r = run(f"{bindir}/initdb -D {data} -A trust -U postgres")
    if r.returncode != 0:
        pytest.skip(f"no PostgreSQL server: initdb failed: {r.stderr.strip().splitlines()[-1:]}")
    r = run(f"{bindir}/pg_ctl -D {data} -o '-c listen_addresses=127.0.0.1 -p {port} -k {data}' "
            f"-l {data}/server.log -w start")
    if r.returncode != 0:
        pytest.skip(f"no PostgreSQL server: pg_ctl start failed: {r.stderr.strip()}")
    try:
        r = run(f"{bindir}/createdb -h 127.0.0.1 -p {port} -U postgres yawtune_test")
        if r.returncode != 0:
            pytest.skip(f"no PostgreSQL server: createdb failed: {r.stderr.strip()}")
        yield f"postgresql://postgres@127.0.0.1:{port}/yawtune_test"
    finally:
        run(f"{bindir}/pg_ctl -D {data} -m fast -w stop")
        shutil.rmtree(top, ignore_errors=True)


def test_a_study_on_a_real_postgresql_server(postgres_url, log_files, tmp_path):
    name = f"pg-{uuid.uuid4().hex[:8]}"
    args = ["optimise", *log_files[:2], "--storage", postgres_url, "--study", name, "--seed", "5", "--json",
            "--out", tmp_path / "best.toml"]
    first = yawtune(*args, "--trials", "12", "--workers", "2", check=True)
    s1 = json.loads(first.stdout)
    assert s1["storage"].startswith("postgresql://") and 12 <= s1["trials"]["finished"] <= 13
    second = yawtune(*args, "--trials", "20", check=True)        # resumed from the server
    s2 = json.loads(second.stdout)
    assert s2["trials"]["before"] == s1["trials"]["finished"] and s2["trials"]["finished"] == 20
    listed = json.loads(yawtune("study", "list", "--storage", postgres_url, "--json", check=True).stdout)
    assert any(st["study"] == name and st["trials"] == 20 for st in listed)
    shown = json.loads(yawtune("study", "show", name, "--storage", postgres_url, "--json", check=True).stdout)
    assert shown["counts"]["complete"] == 20 and shown["best"]["values"][0] == pytest.approx(s2["best"]["values"][0])
    import optuna

    st = tuning.open_storage(postgres_url)
    optuna.delete_study(study_name=name, storage=st)
    tuning.close_storage(st)


# ---- bad input ---------------------------------------------------------------------------------


def _digest(directory: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(directory.glob("yawtune.db*")):
        h.update(p.name.encode() + p.read_bytes())
    return h.hexdigest()


def test_bad_input_is_one_line_exit_2_and_leaves_the_study_untouched(tmp_path, log_files, run):
    """Each refusal through cli.main in this process (the process boundary itself is
    tests/test_cli.py's test_bad_input_at_the_process_boundary): five interpreter starts
    with their imports were most of this test's time."""
    store = tmp_path / "db"
    store.mkdir()
    storage = str(store / "yawtune.db")
    base = ["optimise", *log_files[:2], "--storage", storage, "--study", "kept", "--out", tmp_path / "b.toml",
            "--no-progress"]
    yawtune(*base, "--trials", "6", check=True)
    digest, trials = _digest(store), finished(storage, "kept")
    broken = tmp_path / "broken.csv"
    broken.write_text("t;gyro_z;mag_x\n0,0;1,0;abc\n0,01;1,0;0,2\n", encoding="utf-8")
    cases = {
        "unknown parameter": (base + ["--trials", "10", "--param", "th_foo=0.1:1"], "unknown parameter 'th_foo'"),
        "empty range": (base + ["--trials", "10", "--param", "th_gyro=1:0.5"], "empty range"),
        "storage cannot connect": (["optimise", *log_files[:2], "--storage",
                                    "postgresql://nobody@127.0.0.1:9/none", "--study", "kept", "--trials", "10"],
                                   "cannot connect to storage postgresql://nobody@127.0.0.1:9/none"),
        "log fails to import": (["optimise", log_files[0], broken, "--storage", storage, "--study", "kept",
                                 "--trials", "10"], "broken.csv"),
        "resume with another objective": (base + ["--trials", "10", "--objective", "max_abs"],
                                          "was made with another objective"),
    }
    for what, (args, expected) in cases.items():
        # (without --no-progress a slow machine prints the stage lines of preparing the logs too)
        code, _, err = run(*args, "--no-progress")
        lines = err.strip().splitlines()
        assert code == 2, (what, err)
        assert len(lines) == 1 and lines[0].startswith("yawtune: error: "), (what, err)
        assert expected in " ".join(lines[0].split()), (what, lines[0])
        assert "Traceback" not in err
        assert _digest(store) == digest, what
        assert finished(storage, "kept") == trials, what
