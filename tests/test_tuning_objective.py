"""One number on every path: the optimiser's two evaluators equal the canonical
scores of ``replay`` bit for bit, on every kind of log.

The matrix: log kind × objective × second objective × variants off/on. Each log kind is
built here from one short emulated flight (turns and a magnet, so every score and ``lag``
have something to measure) and written as a real file of that kind:

- ``emulated``       the emulator's own CSV export (truth, onboard roll/pitch: the thesis path)
- ``foreign``        an English I8QuatPlay export with other units (ms, rad/s, µT), no sidecar
- ``clean``          no truth: the magnetic reference in clean windows
- ``checkpoints``    no truth: headings known at checkpoints
- ``no_roll_pitch``  no roll/pitch columns (the 6D path), an Euler-yaw truth
- ``no_roll_pitch_orientation``  the 6D path with a full Euler truth (north-aligned)
- ``broad_like``     a BROAD-shaped HDF5 made from the same flight (optical quaternion truth)
- ``manifest``       a manifest entry with its own calibration file
- ``broad``          the real BROAD trial 02 (skipped without ``../shared``)
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from yawtune.errors import YawtuneError
from yawtune.filters.batch import OBJECTIVES, SECOND_OBJECTIVES, BatchEvaluator
from yawtune.filters.params import PRESETS, VARIANT_ON
from yawtune.tuning import file_logs
from yawtune.tuning.logs import manifest_logs
from yawtune.tuning.objective import Evaluator, resolve_objective, score_sets

REPO = Path(__file__).resolve().parents[1]
BROAD = REPO.parent / "shared" / "data" / "broad"
BROAD_02 = BROAD / "02_undisturbed_slow_rotation_B.hdf5"

CONTINUOUS = ("emulated", "foreign", "clean", "no_roll_pitch", "no_roll_pitch_orientation", "broad_like",
              "manifest", "broad")
KINDS = CONTINUOUS[:3] + ("checkpoints",) + CONTINUOUS[3:]
NORTH_ALIGNED = {"no_roll_pitch_orientation", "broad_like", "broad"}


def _flight():
    from yawtune.tuning.suite import emulated_log

    return emulated_log("rotations_magnet", 3, 40.0)


def _without(log, *columns):
    from yawtune.log import Log

    return Log(log.data.drop(columns=[c for c in columns if c in log.data]), source=log.source,
               meta={k: v for k, v in log.meta.items() if k != "firmware_params"})


def _write_broad_like(log, path: Path) -> None:
    """``log`` as a BROAD trial: sensor frame z up, SI units, the truth as opt_quat sensor → ENU."""
    import h5py

    from yawtune.attitude import quat_from_euler
    from yawtune.geometry import G_STD, Q_ENU_TO_NED, Q_ZUP_TO_ZDOWN, quat_conj, quat_mul

    flip = np.array([1.0, -1.0, -1.0])
    q_body_ned = quat_from_euler(*(log.array(c) for c in ("truth_yaw", "truth_pitch", "truth_roll")))
    q_opt = quat_mul(quat_mul(quat_conj(Q_ENU_TO_NED), q_body_ned), quat_conj(Q_ZUP_TO_ZDOWN))
    with h5py.File(path, "w") as h:
        h["imu_gyr"] = np.radians(log.gyro()) * flip
        h["imu_acc"] = log.vector(("acc_x", "acc_y", "acc_z")) * G_STD * flip
        h["imu_mag"] = log.mag() * 100.0 * flip
        h["opt_quat"] = q_opt
        h["movement"] = log.t > 2.0
        h.attrs["sampling_rate"] = float(log.rate)


def _foreign_export(log, path: Path) -> None:
    """An English export with a millisecond clock, rad/s and µT (read by their header units)."""
    cols = {"Zeit [ms]": log.t * 1000.0}
    for ax in "xyz":
        cols[f"gyro_{ax} [rad/s]"] = np.radians(log.array(f"gyro_{ax}"))
    for ax in "xyz":
        cols[f"mag_{ax} (uT)"] = log.array(f"mag_{ax}") * 100.0
    for c in ("acc_x", "acc_y", "acc_z", "roll", "pitch", "truth_yaw"):
        cols[f"{c} [{'g' if c.startswith('acc') else 'deg'}]"] = log.array(c)
    header = ",".join(cols)
    rows = np.column_stack(list(cols.values()))
    path.write_text(header + "\n" + "\n".join(",".join(repr(float(v)) for v in r) for r in rows) + "\n")


@pytest.fixture(scope="module")
def kinds(tmp_path_factory):
    """{kind: [TuningLog]} — each kind built from a real file of that kind."""
    from yawtune.io import load_log
    from yawtune.io.i8quatplay import write_i8quatplay

    d = tmp_path_factory.mktemp("kinds")
    flight = _flight()
    truth = flight.array("truth_yaw")
    out = {}
    write_i8quatplay(flight, d / "emulated.csv")
    out["emulated"] = file_logs([d / "emulated.csv"], "train")
    _foreign_export(flight, d / "foreign.csv")
    out["foreign"] = file_logs([d / "foreign.csv"], "train")
    bare = _without(flight, "truth_yaw", "truth_pitch", "truth_roll", "truth_disturbed")
    write_i8quatplay(bare, d / "no_truth.csv", sidecar=False)
    out["clean"] = file_logs([d / "no_truth.csv"], "train", clean=[(0.0, 12.0), (25.0, 40.0)])
    i20, i35 = np.searchsorted(flight.t, [20.0, 35.0])
    marks = [(float(flight.t[i20]), float(truth[i20] - truth[0])), (float(flight.t[i35]), float(truth[i35] - truth[0]))]
    out["checkpoints"] = file_logs([d / "no_truth.csv"], "train", checkpoints=marks)
    write_i8quatplay(_without(flight, "roll", "pitch", "truth_pitch", "truth_roll"), d / "six_d.csv", sidecar=False)
    out["no_roll_pitch"] = file_logs([d / "six_d.csv"], "train")
    write_i8quatplay(_without(flight, "roll", "pitch"), d / "six_d_full.csv", sidecar=False)
    out["no_roll_pitch_orientation"] = file_logs([d / "six_d_full.csv"], "train")
    _write_broad_like(flight, d / "01_undisturbed_like.hdf5")
    out["broad_like"] = file_logs([d / "01_undisturbed_like.hdf5"], "train")
    from yawtune.calibration import Calibration

    Calibration(hard_iron=np.array([0.01, -0.02, 0.005])).write(d / "cal.toml")
    (d / "m.toml").write_text('[[log]]\npath = "emulated.csv"\ncalibration = "cal.toml"\n')
    from yawtune.manifest import read_manifest

    out["manifest"] = manifest_logs(read_manifest(d / "m.toml").train, "train", source="m.toml")
    assert load_log(d / "emulated.csv").has("truth_yaw")
    if BROAD_02.exists():
        out["broad"] = file_logs([BROAD_02], "train")
    return out


def _logs(kinds, kind):
    if kind not in kinds:
        pytest.skip(f"no BROAD data at {BROAD} (a clone without ../shared)")
    return kinds[kind]


def test_each_kind_gets_its_reference(kinds):
    """The reference kind and frame each log kind is scored against (docs/realdata.md)."""
    expect = {"emulated": ("truth", "euler", False), "foreign": ("truth", "euler", False),
              "clean": ("mag", "euler", False), "checkpoints": ("checkpoint", "euler", False),
              "no_roll_pitch": ("truth", "6d", False), "no_roll_pitch_orientation": ("truth", "6d", True),
              "broad_like": ("truth", "6d", True), "manifest": ("truth", "euler", False),
              "broad": ("truth", "6d", True)}
    for kind, logs in kinds.items():
        ref = logs[0].reference
        assert (ref.kind, ref.frame, ref.wrap_abs) == expect[kind], kind
        # a CSV written without the emulator's sidecar does not declare its truth north-aligned
        assert ref.find_offset == (kind in ("foreign", "no_roll_pitch", "no_roll_pitch_orientation")), kind
        assert resolve_objective("auto", logs)[0] == ("rmse_abs" if kind in NORTH_ALIGNED else "rmse")


def _param_sets(objective: str):
    base = PRESETS["tab4"].replace(heading="absolute" if objective == "rmse_abs" else "relative")
    variants = base.replace(**VARIANT_ON, name="variants")
    return [base, variants]


@pytest.mark.parametrize("second", (None, *SECOND_OBJECTIVES))
@pytest.mark.parametrize("objective", OBJECTIVES)
@pytest.mark.parametrize("kind", KINDS)
def test_evaluators_equal_the_canonical_scores(kinds, kind, objective, second):
    logs = _logs(kinds, kind)
    at_checkpoints = kind == "checkpoints"
    if at_checkpoints and (objective == "rmse_abs" or second == "lag"):
        with pytest.raises(YawtuneError, match="checkpoints only"):
            Evaluator(logs, "thesis", objective, second)
        with pytest.raises(YawtuneError, match="checkpoints only"):
            BatchEvaluator.from_logs(logs, "thesis", objective, second)
        return
    evaluator = Evaluator(logs, "thesis", objective, second)
    batch = BatchEvaluator.from_logs(logs, "thesis", objective, second, threads=1)
    sets = _param_sets(objective)
    batched = batch.values(sets)
    canonical = score_sets(sets, logs, "thesis", objective, second)
    for j, p in enumerate(sets):
        one = evaluator.values(p)
        assert tuple(batched[j]) == one, (kind, p.name)
        value = canonical[j]["by_split"]["train"]
        assert math.isfinite(value) and one[0] == value, (kind, p.name, one[0], value)
        if second is not None:
            assert one[1] == canonical[j]["second_by_split"]["train"]
    # the variants change the filter: the matrix compares two different runs, not one twice
    assert batched[0, 0] != batched[1, 0]


def test_the_parallel_kernel_gives_the_same_bits(kinds):
    logs = [tl for kind in CONTINUOUS if kind in kinds for tl in kinds[kind]]
    sets = _param_sets("rmse") * 3
    serial = BatchEvaluator.from_logs(logs, "thesis", "rmse", "not_ready", threads=1).values(sets)
    parallel = BatchEvaluator.from_logs(logs, "thesis", "rmse", "not_ready").values(sets)
    assert np.array_equal(serial, parallel)


@pytest.mark.parametrize("kind", ("no_roll_pitch_orientation", "broad_like", "broad"))
def test_rmse_abs_is_the_benchmarks_heading_rmse(kinds, kind):
    """On a full-orientation truth the canonical rmse_abs is the earth-frame heading error of
    q_est ⊗ q_true⁻¹ (the BROAD metric) of the composed orientation, every sample wrapped."""
    from yawtune.benchmark import orientation_errors, rmse
    from yawtune.filters import run_filter
    from yawtune.replay import score_run

    (tl,) = _logs(kinds, kind)
    p = PRESETS["tab6"].replace(heading="absolute")
    out = run_filter("thesis", tl.prepared, p)
    scores = score_run(tl.prepared, "thesis", p, out, tl.reference)

    def benchmark_rmse(q_est, offset):
        """The BROAD metric; a truth not declared north-aligned with its frame's offset removed."""
        if tl.reference.find_offset:
            from yawtune.geometry import heading_of_rotation, quat_about_z, quat_conj, quat_mul

            q_err = quat_mul(q_est, quat_conj(tl.reference.orientation))
            signed = heading_of_rotation(q_err)[tl.reference.mask]
            circular = np.degrees(np.arctan2(np.sum(np.sin(np.radians(signed))), np.sum(np.cos(np.radians(signed)))))
            assert offset == pytest.approx(circular, abs=1e-9)
            q_est = quat_mul(quat_about_z(np.full(len(q_est), -offset)), q_est)
        heading, _, _ = orientation_errors(q_est, tl.reference.orientation)
        return rmse(heading, tl.reference.mask)  # the warm-up too: every set on the same samples

    want = benchmark_rmse(tl.prepared.orientation(out["heading_6d"]), scores.get("heading_offset"))
    assert scores["rmse_abs"] == pytest.approx(want, rel=1e-10, abs=1e-10)
    # a peer with its own orientation goes through the same error of its quaternion
    vqf = run_filter("vqf", tl.prepared, p)
    from yawtune.filters.peers import orientation_of

    s_vqf = score_run(tl.prepared, "vqf", None, vqf, tl.reference)
    assert s_vqf["rmse_abs"] == pytest.approx(benchmark_rmse(orientation_of(vqf), s_vqf.get("heading_offset")),
                                              rel=1e-10)


def test_the_6d_euler_truth_scores_the_composed_euler_yaw(kinds):
    """Without a full truth the 6D path compares Euler yaws: the kernel-frame error equals the
    Euler yaw of the composed orientation minus truth_yaw, sample for sample."""
    from yawtune.filters import run_filter
    from yawtune.scoring import run_heading

    (tl,) = kinds["no_roll_pitch"]
    out = run_filter("thesis", tl.prepared, PRESETS["tab4"])
    e_kernel = run_heading(out, tl.reference) - tl.reference.values
    e_euler = out["yaw"] - tl.prepared.log.array("truth_yaw")
    d = (e_kernel - e_euler + 180.0) % 360.0 - 180.0
    assert np.max(np.abs(d)) < 1e-9


def test_rmse_abs_on_relative_headings_is_refused(kinds):
    from yawtune.tuning import parse_space

    logs = kinds["broad_like"]
    objective, space = resolve_objective("auto", logs, parse_space())
    assert objective == "rmse_abs" and dict(space.fixed)["heading"] == "absolute"
    with pytest.raises(YawtuneError, match="drop heading=relative"):
        resolve_objective("rmse_abs", logs, parse_space(["heading=relative"]))
    assert resolve_objective("rmse", logs, parse_space())[1] == parse_space()


@pytest.mark.parametrize("kind", KINDS)
def test_optimise_is_no_worse_than_any_preset_and_checks_itself(kinds, kind, tmp_path):
    """The enqueued presets make the best set at least as good as every preset on the
    training logs, and the study's best value is the canonical re-score of its set."""
    from yawtune import tuning

    logs = _logs(kinds, kind)
    out = tmp_path / "best.toml"
    s = tuning.optimise(logs, [], trials=10, storage=f"sqlite:///{tmp_path / 's.db'}", study_name="k", seed=1,
                        out=out)
    assert s.objective == ("rmse_abs" if kind in NORTH_ALIGNED else "rmse")
    best, *presets = s.table
    assert best.name == "optimised" and s.best.values[0] == best.train  # one number, bit for bit
    assert all(best.train <= r.train for r in presets), [(r.name, r.train) for r in s.table]
    written = tuning.best_params("k", f"sqlite:///{tmp_path / 's.db'}")
    assert out.exists() and (written.heading == "absolute") == (kind in NORTH_ALIGNED)


def test_a_study_that_disagrees_with_the_canonical_score_writes_nothing(kinds, tmp_path, monkeypatch):
    from yawtune import tuning
    from yawtune.errors import InternalError
    from yawtune.tuning import objective

    real = objective.score_sets

    def shifted(*args, **kwargs):  # the canonical re-score off by 1e-6 relative
        rows = real(*args, **kwargs)
        for r in rows:
            r["by_split"] = {k: v * (1 + 1e-6) for k, v in r["by_split"].items()}
        return rows

    monkeypatch.setattr(objective, "score_sets", shifted)  # what the result table calls
    out = tmp_path / "best.toml"
    with pytest.raises(InternalError, match=r"^study 'k': its best rmse .* is not the canonical re-score"):
        tuning.optimise(kinds["emulated"], [], trials=4, storage=f"sqlite:///{tmp_path / 's.db'}", study_name="k",
                        seed=1, out=out)
    assert not out.exists()


@pytest.mark.parametrize("pair", (("emulated", "foreign"), ("broad_like", "broad")))
def test_cross_validated_scores_are_the_scores_of_replay(kinds, pair, run, tmp_path):
    """optimise --cv's per-fold numbers (leave one log out: a fold is one log) are what
    ``replay --params`` shows for the fold's tuned set and for each preset on that log, and
    on a BROAD trial what ``benchmark broad --params`` shows."""
    import json

    from yawtune.filters.params import FilterParams
    from yawtune.tuning import parse_space
    from yawtune.tuning.cv import cross_validate
    from yawtune.tuning.results import preset_sets

    logs = [tl for kind in pair for tl in _logs(kinds, kind)]
    cv = cross_validate(logs, 2, trials=6, seed=2)
    objective = cv.objective
    assert objective == ("rmse_abs" if pair[0] == "broad_like" else "rmse")
    presets = {p.name: p for p in preset_sets(resolve_objective("auto", logs, parse_space())[1])}

    def replayed(log: str, p: FilterParams) -> float:
        path = tmp_path / f"{p.name}.toml"
        path.write_text(p.to_toml())
        code, out, err = run("replay", log, "-f", "thesis", "--params", path, "--json")
        assert code == 0, err
        return json.loads(out)["results"][0]["scores"][objective]

    for f in cv.chosen_configuration.folds:
        (log,) = f.heldout
        tuned = FilterParams.from_dict(f.params)
        assert f.tuned == replayed(log, tuned.replace(name="fold"))
        for name, value in zip([p.name for p in cv.presets], f.presets, strict=True):
            assert value == replayed(log, presets[name])
        if log.endswith(".hdf5") and Path(log).name == BROAD_02.name:
            d = tmp_path / "trial"
            d.mkdir()
            (d / Path(log).name).symlink_to(log)
            (tmp_path / "fold.toml").write_text(tuned.replace(name="fold").to_toml())
            code, out, err = run("benchmark", "broad", d, "--params", tmp_path / "fold.toml", "--json", "-f",
                                 "thesis")
            assert code == 0, err
            (row,) = [t for t in json.loads(out)["trials"] if t["filter"] == "thesis[fold]"]
            assert row["heading_rmse"] == pytest.approx(f.tuned, rel=1e-12)
