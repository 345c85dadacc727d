"""The PDF evaluation report (SPEC §11, issue 8): ``build_report(out, …)``.

Pages, in order: title; summary table; one page per reproduced thesis figure (Abb. 8,
12/13, 15/16, 17/18 analogues, 30–35, 37–42, 44, 45/46); the two errata; the variants
beyond the thesis (SPEC §10, tuned and held out); the optimisation; the BROAD section
(only with ``broad``); a page per user log.

Every number comes from emulated scenarios (seeds ``seed … seed+n−1``) replayed with
the one filter implementation; a summary cell is the mean ± standard deviation of
|drift| against the emulator's truth over those n seeds (SPEC §7: ``drift``, error at
the end of the log minus the error at the first ready sample). The PDF is written to a
temporary file next to ``out`` and renamed, so an interrupted run leaves an earlier
report intact. Every figure is also written as PNG to ``reports/figures/``.
"""

from __future__ import annotations

import datetime as _dt
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import YawtuneError
from ..fileio import atomic_path, png_set
from ..filters import FILTERS
from ..filters.params import FilterParams
from . import figures as F

PRESETS = ("tab3", "tab4", "tab5", "tab6")
BASELINES = ("gyro", "concept1", "reject", "dcm")
#: scenarios of the summary table, in catalogue order
SUMMARY_SCENARIOS = ("gyro_drift", "motor_noise", "dcm_static", "dcm_magnet", "noise_mean_filter", "static",
                     "static_strong_drift", "static_magnet", "rotations", "rotations_magnet",
                     "quad_unfiltered_control", "quad_static", "quad_tools", "quad_external_turns",
                     "quad_calibration", "flight_static", "flight")
FIGURE_TITLES = list(F.TITLES.values())
ERRATA_TITLE = "Errata — Glg. 14 (hard-iron offset) and Glg. 16/17 (tilt compensation), measured"
VARIANTS_TITLE = "Variants beyond the thesis — tuned variants against the thesis presets, held out"
# one page: the history (with the Pareto front beside it when there is one), the importances
# and the train / held-out table under them
OPT_TITLE = "Optimisation — history, importances, train / held-out table"
SUMMARY_TITLE = "Summary — |drift| against truth per scenario and filter"
TITLE = "yawtune evaluation report"


BROAD_TITLE = "BROAD — heading RMSE on real IMU data with optical truth (the benchmark's metric)"


def page_titles(*, logs=(), broad: bool = False) -> list[str]:
    """The page titles in order (what the tests check the PDF against); the BROAD page only
    when a BROAD directory was given."""
    out = [TITLE, SUMMARY_TITLE, *FIGURE_TITLES, ERRATA_TITLE, VARIANTS_TITLE, OPT_TITLE]
    out += [BROAD_TITLE] if broad else []
    out += [f"Log — {Path(p).name}" for p in logs]
    return out


@dataclass
class ReportResult:
    """What :func:`build_report` wrote: the PDF, its PNGs, page titles, seconds spent."""

    pdf: Path
    figures: list[Path] = field(default_factory=list)
    pages: list[str] = field(default_factory=list)
    seeds: tuple[int, ...] = ()
    elapsed_s: float = 0.0
    notes: list[str] = field(default_factory=list)
    #: wall seconds per stage, in the order run: optimisation, summary table, figures, errata,
    #: variants, (BROAD), (user logs), writing
    stage_seconds: dict[str, float] = field(default_factory=dict)


# ---- optimisation (with _variants_page, the only places that use yawtune.tuning) ----------
def study_history(study: str, storage: str | None) -> list[tuple[int, float]]:
    """(trial number, first objective) of every finished trial of a stored study."""
    import optuna

    from ..tuning.storage import close_storage, open_storage, storage_errors

    with storage_errors(storage, "read"):
        st = open_storage(storage, create=False)
        try:
            s = optuna.load_study(study_name=study, storage=st)
            return [(t.number, t.values[0]) for t in s.get_trials(deepcopy=False) if t.values]
        finally:
            close_storage(st)


def run_optimisation(*, study: str | None, params: str | Path | None, seed: int, quick: bool,
                     heldout_seeds: tuple[int, ...], storage: str | None = None) -> dict:
    """The optimised parameter set and what the report shows of its study.

    study given → read that study (in ``storage``, default reports/yawtune.db); params given → that TOML (no
    history); neither → a short study here (TPE, seeded) on training seeds 101(,102) of
    every scenario, held out: the report's seeds. Returns {"params": FilterParams,
    "source": str, "history": [(trial, value)], "pareto": [(v1, v2)] or None,
    "importances": dict | str, "table": [rows of tuning's summary] or []}."""
    from .. import tuning
    from ..tuning.objective import OBJECTIVE_UNITS

    if params is not None:
        p = FilterParams.from_toml(params).replace(name="optimised")
        return {"params": p, "source": f"parameters from {params}", "history": [], "pareto": None, "train_seeds": (),
                "importances": "no study (parameters given as a file)", "table": []}
    if study is not None:
        shown = tuning.show_study(study, storage)  # a typed StudyDetail
        if shown.best is None:
            raise YawtuneError("the study has no finished trial", param="study", value=study)
        # the study's own set: its best values on top of its fixed settings (what optimise wrote)
        p = tuning.best_params(study, storage).replace(name="optimised")
        hist = study_history(study, storage)
        pareto = [tuple(t.values[:2]) for t in shown.pareto_front] if shown.pareto_front else None
        objective = shown.config.get("objective") or "objective"
        best = (f"best trial #{shown.best.trial}, train {objective} {shown.best.values[0]:.6g}"
                + (f" {OBJECTIVE_UNITS[objective]}" if objective in OBJECTIVE_UNITS else ""))
        return {"params": p, "source": f"study {study!r} in {shown.storage} ({best})", "history": hist,
                "train_seeds": (), "objective": objective, "train_value": shown.best.values[0],
                "pareto": pareto, "importances": shown.importances, "table": []}
    trials = 8 if quick else 60
    train_seeds = (101,) if quick else (101, 102)
    suite = tuning.THESIS_SUITE.with_changes(train_seeds=train_seeds, heldout_seeds=heldout_seeds,
                                             duration=30.0 if quick else 120.0)
    train, held = tuning.suite_logs(suite)
    with tempfile.TemporaryDirectory() as tmp:
        storage = f"sqlite:///{Path(tmp) / 'report.db'}"
        summary = tuning.optimise(train, held, trials=trials, storage=storage, study_name="report", seed=seed,
                                  out=None, suite=suite)
        if summary["interrupted"]:  # the study stops cleanly on Ctrl-C; the report stops with it
            raise KeyboardInterrupt
        hist = study_history("report", storage)
    p = FilterParams.from_dict(summary["best"]["params"]).replace(name="optimised")
    return {"params": p, "history": hist, "pareto": None, "importances": summary.get("importances", ""),
            "train_seeds": train_seeds,
            "table": summary["table"],
            "source": (f"a short study run by this report: {trials} trials (TPE, seed {seed}), objective rmse vs "
                       f"truth, trained on seeds {', '.join(map(str, train_seeds))} of every scenario "
                       f"({suite.duration:g} s each), held out: the report's seeds")}


# ---- evaluation -----------------------------------------------------------------------------
def _peer_filters() -> list[str]:
    return [n for n in FILTERS if n not in BASELINES and n != "thesis"]


def _columns(opt: FilterParams | None, train_seeds=()) -> list[tuple[str, str, str | None]]:
    """[(column label, filter, parameter set)] of the summary table; the optimised set
    twice when its training seeds are known (train / held-out)."""
    cols = [(b, b, None) for b in BASELINES]
    cols += [(f"thesis {p}", "thesis", p) for p in PRESETS]
    if opt is not None:
        if train_seeds:
            cols.append(("optimised train", "thesis", "optimised train"))
        cols.append(("optimised held-out" if train_seeds else "optimised", "thesis", "optimised"))
    cols += [(p, p, None) for p in _peer_filters()]
    return cols


@dataclass(frozen=True)
class RunKey:
    """What one replay depends on: the emulated log (scenario, seed, duration in s or None for
    the scenario's own) and the filter with the parameter values it runs with (None for a
    filter without parameters). Parameter sets compare by value, not by name, so the scenario's
    preset and the same preset asked for by name are one run."""

    scenario: str
    seed: int
    filter: str
    params: FilterParams | None
    duration: float | None = None


@dataclass(frozen=True)
class FilterRun:
    """One filter replayed on one emulated log: its outputs ({name: (n,) array}, yaw in deg)
    and its scores against the emulator's truth (SPEC §7, ``drift`` in deg)."""

    outputs: dict
    scores: dict


class Evaluation:
    """The report's one evaluation cache: emulated logs per (scenario, seed, duration) and
    filter runs per :class:`RunKey`, each computed once for all pages."""

    def __init__(self, seeds: tuple[int, ...], optimised: FilterParams | None, train_seeds=()) -> None:
        self.seeds = seeds
        self.train_seeds = tuple(train_seeds)
        self.optimised = optimised
        self._logs: dict = {}
        self._runs: dict[RunKey, FilterRun | None] = {}

    def prepared(self, scenario: str, seed: int, duration: float | None = None):
        from ..emulator import emulate
        from ..replay import PreparedLog

        key = (scenario, seed, duration)
        if key not in self._logs:
            self._logs[key] = PreparedLog(emulate(scenario, seed=seed, duration=duration))
        return self._logs[key]

    def params(self, scenario: str, which: str | None) -> FilterParams:
        from ..emulator import get_scenario

        if which in ("optimised", "optimised train"):
            return self.optimised
        return FilterParams.preset(which or get_scenario(scenario).preset)

    def run(self, scenario: str, seed: int, name: str, which: str | None = None, duration=None) -> FilterRun | None:
        """Outputs and scores of one filter/parameter set, or None where the filter cannot run."""
        from ..filters import run_filter
        from ..replay import score_run

        p = self.params(scenario, which)
        key = RunKey(scenario, seed, name, p if FILTERS[name].uses_params else None, duration)
        if key not in self._runs:
            pr = self.prepared(scenario, seed, duration)
            try:
                out = run_filter(name, pr, p)
            except (YawtuneError, ImportError, ValueError):
                self._runs[key] = None
                return None
            ref = pr.reference("truth")
            scores = score_run(pr, name, key.params, out, ref)
            self._runs[key] = FilterRun(out, scores)
        return self._runs[key]

    def drifts(self, scenario: str, name: str, which: str | None = None) -> np.ndarray:
        """|drift| vs truth (deg) per report seed — per training seed for 'optimised train'."""
        vals = []
        for s in (self.train_seeds if which == "optimised train" else self.seeds):
            r = self.run(scenario, s, name, which)
            if r is None or r.scores.get("drift") is None:
                return np.array([])
            vals.append(abs(r.scores["drift"]))
        return np.array(vals)


def _ms(v: np.ndarray) -> str:
    """mean±sd (sample sd) of ``v`` (n,) for a table cell, both to the mean's precision: no
    decimals from 10 on, one from 1, two below ("92±17", "1.4±0.2", "0.13±0.01")."""
    if v.size == 0:
        return "n/a"
    m = float(v.mean())
    d = 0 if abs(m) >= 9.95 else (1 if abs(m) >= 0.995 else 2)
    return f"{m:.{d}f}±{v.std(ddof=1):.{d}f}" if v.size > 1 else f"{m:.{d}f}"


def _stat(v: np.ndarray) -> str:
    """mean ± sd (n) for captions."""
    if v.size == 0:
        return "n/a"
    return f"{v.mean():.2f} ± {v.std(ddof=1) if v.size > 1 else 0.0:.2f}° (n = {v.size})"


def _thesis_number(sc) -> str:
    t = sc.thesis
    keys = [("unfiltered_drift_deg_300s", "unfilt. {}°"), ("filtered_drift_deg_300s", "filt. {}°"),
            ("filtered_error_deg", "filt. {}° @245 s"), ("dcm_fluctuation_deg", "±{}° DCM"),
            ("mag_minus_filtered_after_deg", "gap {}°"), ("vehicle_turn_deg_300s", "turn {}°"),
            ("max_deviation_current_deg", "mag dev. {}°"), ("noise_increase_percent", "+{} % noise"),
            ("mean_filter_delay_s", "lag {} s")]
    parts = []
    for k, fmt in keys:
        if k in t:
            v = t[k]
            parts.append(fmt.format("–".join(map(str, v)) if isinstance(v, list) else v))
    return ", ".join(parts[:2]) if parts else "no number"


# ---- the pages ----------------------------------------------------------------------------
def _events(pr, *labels):
    ev = pr.log.meta.get("scenario", {}).get("events", [])
    return [(e["label"], e["t0"], e["t1"]) for e in ev if not labels or any(lab in e["label"] for lab in labels)]


def _heading_data(ev: Evaluation, scenario: str, seed: int, *, mag_absolute=False, caption_extra=""):
    """(t, series, mag, modi, caption) of a heading page: the unfiltered yaw ('gyro'), the
    thesis filter with the scenario's preset and the truth, each relative to the start;
    the magnetic angle (absolute for a right axis, else from where the mean filter is full);
    the firmware's Modi; a caption with our |drift| beside the thesis's number."""
    from ..emulator import get_scenario
    from ..emulator.firmware import filter_mode

    pr = ev.prepared(scenario, seed)
    th = ev.run(scenario, seed, "thesis").outputs
    gy = ev.run(scenario, seed, "gyro").outputs
    series = {"gyro": F.relative(gy["yaw"]), "thesis": th["yaw"] - th["yaw"][0],
              "truth": F.relative(pr.log.array("truth_yaw"))}
    i0 = int(np.argmax(th["ready"])) if th["ready"].any() else 0
    mag = th["mag_angle"] if mag_absolute else th["mag_angle"] - th["mag_angle"][i0]
    # the firmware's Modi (as logged in filter_mode): 2 latest test passed, 1 failed, 0 not ready
    modi = filter_mode(th["passed"], th["failed"])
    sc = get_scenario(scenario)
    dt, dg = ev.drifts(scenario, "thesis"), ev.drifts(scenario, "gyro")
    cap = (f"Emulated scenario {scenario!r} (seed {seed} shown, {sc.duration:g} s, firmware preset {sc.preset}); "
           f"'thesis' = Konzept II replayed with {sc.preset}, 'gyro' = unfiltered yaw, 'truth' = the emulator's true "
           f"yaw (all relative to the start). |drift| vs truth over seeds {ev.seeds[0]}…{ev.seeds[-1]}: thesis "
           f"filter {_stat(dt)}, unfiltered {_stat(dg)}. Thesis reports: {_thesis_number(sc)}. {caption_extra}")
    return pr.t, series, mag, modi, cap


def _figure_pages(ev: Evaluation, seed: int):
    """One page per reproduced thesis figure (``figures.abb*``), with our numbers over the
    report's seeds beside the thesis's in each caption."""
    from ..calibration import Calibration
    from ..emulator import get_scenario
    from ..replay import PreparedLog
    from ..scoring import moving_mean

    pages = []

    def rel_truth(pr):
        return F.relative(pr.log.array("truth_yaw"))

    # Abb. 8
    pr = ev.prepared("gyro_drift", seed)
    dg = ev.drifts("gyro_drift", "gyro")
    pages.append(F.abb8(pr.t, ev.run("gyro_drift", seed, "gyro").outputs["yaw"], (
        f"Emulated test board at rest, 300 s (seed {seed} shown). Unfiltered drift after 300 s: ours {_stat(dg)}; "
        f"thesis: over 5° (≈1°/min).")))
    # Abb. 12/13
    pr = ev.prepared("motor_noise", seed)
    t = pr.t
    incs = []
    for s in ev.seeds:
        m = ev.prepared("motor_noise", s).mag
        off, on = t < 39.0, t > 42.0
        incs.append(100.0 * (np.mean(np.std(m[on], axis=0) / np.std(m[off], axis=0)) - 1.0))
    incs = np.array(incs)
    pages.append(F.abb12_13(t, pr.mag, 40.0, (
        f"Quadrocopter clamped on the bench; the red line marks the motors switched on at 40 s. Bottom: moving "
        f"2 s standard deviation of each axis in % of its motors-off value, with fitted polynomial curves (degree 3). "
        f"Noise increase (mean of the axes): ours {incs.mean():.1f} ± {incs.std(ddof=1) if incs.size > 1 else 0:.1f} % "
        f"(n = {incs.size}); thesis 20–30 %.")))
    # Abb. 15/16
    rest, dist = ev.prepared("dcm_static", seed), ev.prepared("dcm_magnet", seed)
    fl = np.array([np.std(ev.run("dcm_static", s, "dcm").outputs["yaw"]) for s in ev.seeds])
    dd = ev.drifts("dcm_static", "dcm")
    mx = np.array([ev.run("dcm_magnet", s, "dcm").scores["max_abs"] for s in ev.seeds])
    pages.append(F.abb15_16(
        (rest.t, ev.run("dcm_static", seed, "dcm").outputs["yaw"], rel_truth(rest)),
        (dist.t, ev.run("dcm_magnet", seed, "dcm").outputs["yaw"], rel_truth(dist), _events(dist)),
        f"Top (Abb. 15): dcm on the test board at rest, 300 s: fluctuation (sd) ours {fl.mean():.2f}° "
        f"(n = {fl.size}), |drift| {_stat(dd)}; thesis ≈0.5° fluctuation, no noticeable drift. Bottom (Abb. 16): "
        f"magnet at ≈10 cm (red), steel screwdriver (orange); dcm has no disturbance rejection and follows the "
        f"field: max |error| vs truth {_stat(mx)}; thesis: 'considerable deviation' (no number)."))
    # Abb. 17/18 analogues
    rot, mag_rest = ev.prepared("rotations", seed), ev.prepared("static_magnet", seed)
    y17 = ev.run("rotations", seed, "reject").outputs["yaw"]
    y18 = ev.run("static_magnet", seed, "reject").outputs["yaw"]
    m17 = np.array([ev.run("rotations", s, "reject").scores["max_abs"] for s in ev.seeds])
    m18 = np.array([ev.run("static_magnet", s, "reject").scores["max_abs"] for s in ev.seeds])
    pages.append(F.abb17_18(
        (rot.t, y17 - y17[0], rel_truth(rot)), (mag_rest.t, y18 - y18[0], rel_truth(mag_rest)),
        f"Analogues, not reproductions: Abb. 17/18 are measurements of Otto 2012 (quaternion filter that ignores the "
        f"magnetometer while it detects a disturbance). Shown: yawtune's 'reject' (the thesis test, a failed test "
        f"only ignores the magnetometer, no offset) on the emulated scenarios 'rotations' (top) and 'static_magnet' "
        f"(bottom). Max |error| vs truth: ours {_stat(m17)} (Otto: 0.31°) and {_stat(m18)} (Otto: over 150°)."))
    # Abb. 30
    pr = ev.prepared("noise_mean_filter", seed)
    raw = pr.steps("corrected").mag_heading
    rms = {n: float(np.std(moving_mean(np.unwrap(raw, period=360.0), n)[n:])) for n in (1, 50, 100)}
    pages.append(F.abb30(pr.t, raw, (
        f"Emulated test board at rest (seed {seed}); the raw tilt-compensated magnetic heading through mean filters "
        f"of 1, 50 and 100 samples. Noise (sd): {rms[1]:.2f}°, {rms[50]:.2f}°, {rms[100]:.2f}°. Thesis: without the "
        f"filter the noise is far above the gyro drift, 50 still shows outliers, 100 chosen (no number).")))
    # Abb. 31–35
    t, series, mag, _modi, cap = _heading_data(ev, "static", seed)
    pages.append(F.abb31(t, series, mag, cap))
    t, series, mag, _modi, cap = _heading_data(ev, "static_strong_drift", seed, caption_extra=(
        "The board creeps 1.5–2.5° (either way) during the bias measurement, so the sign of the drift varies."))
    pages.append(F.abb32(t, series, mag, cap))
    t, series, mag, _modi, cap = _heading_data(ev, "static_magnet", seed, mag_absolute=True,
                                               caption_extra="Magnetic angle on the right axis, as in the thesis.")
    pages.append(F.abb33(t, series, mag, cap))
    t, series, mag, _modi, cap = _heading_data(ev, "rotations", seed)
    pages.append(F.abb34(t, series, mag, cap))
    t, series, mag, _modi, cap = _heading_data(ev, "rotations_magnet", seed)
    pages.append(F.abb35(t, series, mag, cap))
    # Abb. 37: the gap magnetic − filtered from before the scripted field change to the end
    gaps = []
    for s in ev.seeds:
        o = ev.run("quad_unfiltered_control", s, "thesis").outputs
        g = o["mag_angle"] - o["yaw"]
        gaps.append(abs((g[-1] - g[15000]) if len(g) > 15000 else g[-1] - g[0]))
    gaps = np.array(gaps)
    t, series, mag, modi, cap = _heading_data(ev, "quad_unfiltered_control", seed, caption_extra=(
        f"Scripted (assumption): a magnet put down on the bench near 180 s turns the field by 15.5–18.5°; the test "
        f"trips once and the offset keeps the change. Gap |magnetic − filtered| at the end (from 150 s): ours "
        f"{gaps.mean():.1f} ± {gaps.std(ddof=1) if gaps.size > 1 else 0:.1f}° (n = {gaps.size}); thesis 10–15°."))
    pages.append(F.abb37(t, series, mag, modi, cap))
    t, series, mag, _modi, cap = _heading_data(ev, "quad_static", seed)
    pages.append(F.abb38(t, series, mag, cap))
    t, series, mag, modi, cap = _heading_data(ev, "quad_tools", seed, mag_absolute=True, caption_extra=(
        "Pliers 16–18 s, magnet 21–23 s and 50–52 s shaded; magnetic angle on the right axis."))
    events = [(lab, a, b) for lab, a, b in _events(ev.prepared("quad_tools", seed)) if "motors" not in lab]
    pages.append(F.abb39(t, series, mag, modi, events, cap))
    t, series, mag, _modi, cap = _heading_data(ev, "quad_external_turns", seed)
    pages.append(F.abb40(t, series, mag, cap))
    # Abb. 41/42
    pr = ev.prepared("quad_calibration", seed)
    cur = PreparedLog(pr.log, Calibration.from_dict(pr.log.meta["calibrations"]["current"]))
    gy = ev.run("quad_calibration", seed, "gyro").outputs["yaw"]
    old_h, cur_h = pr.steps("corrected").mag_heading, cur.steps("corrected").mag_heading
    dev_old, dev_cur = [], []
    for s in ev.seeds:
        p2 = ev.prepared("quad_calibration", s)
        c2 = PreparedLog(p2.log, Calibration.from_dict(p2.log.meta["calibrations"]["current"]))
        g2 = ev.run("quad_calibration", s, "gyro").outputs["yaw"]
        dev_old.append(np.max(np.abs(F.relative(p2.steps("corrected").mag_heading) - F.relative(g2))))
        dev_cur.append(np.max(np.abs(F.relative(c2.steps("corrected").mag_heading) - F.relative(g2))))
    pages.append(F.abb41_42(pr.t, gy, old_h, cur_h, (
        f"Quadrocopter turned by hand, motors off; magnetic angle (raw, tilt compensated) with the calibration of "
        f"§5.2 made on the test board (top) and the current one made on the vehicle (bottom). Max deviation from the "
        f"unfiltered yaw: ours {np.mean(dev_old):.1f}° (old) and {np.mean(dev_cur):.1f}° (current), n = "
        f"{len(dev_old)}; thesis over 50° and ≈20°.")))
    t, series, mag, _modi, cap = _heading_data(ev, "flight_static", seed)
    pages.append(F.abb44(t, series, mag, cap))
    # Abb. 45/46: the error at 245 s, and the same runs controlled by the unfiltered yaw
    errs, errs_cf, fails, fails_cf = _flight_counterfactual(ev)
    sc = get_scenario("flight")
    t, series, mag, modi, cap = _heading_data(ev, "flight", seed, caption_extra=(
        f"|Error| of the filtered heading at 245 s: ours {_stat(errs)}; thesis 2.5° (unfiltered 2.0°). What the "
        f"emulator reproduces: control by the filtered yaw is worse than by the unfiltered yaw, and why — the yaw "
        f"controller reacts to the filter's jumps, the vehicle turns, more tests fail and the offset stores the "
        f"error: the same runs (physics, seeds) controlled by the unfiltered yaw give {_stat(errs_cf)} "
        f"({np.mean(fails_cf):.0f} failed tests in flight against {np.mean(fails):.0f}). Not reproduced: the "
        f"size of the thesis's error, the unfiltered drift growing after landing, a sign error in the firmware."))
    pages.append(F.abb45_46(t, series, mag, modi, [(sc.thesis["landing_s"], "landing"), (245.0, "aligned")], cap))
    return pages


def _flight_counterfactual(ev: Evaluation):
    """|error| (deg) of the thesis filter at 245 s and its failed tests in flight (10–230 s),
    per seed, with the scenario's filtered yaw control and with the unfiltered yaw held
    instead (:func:`yawtune.emulator.emulate` ``control_yaw='unfiltered'``)."""
    from ..emulator import emulate
    from ..filters import run_filter
    from ..replay import PreparedLog

    out = {"scenario": ([], []), "unfiltered": ([], [])}
    p = ev.params("flight", None)
    for s in ev.seeds:
        for control in out:
            if control == "scenario":  # the run the flight page and the summary table already made
                pr, o = ev.prepared("flight", s), ev.run("flight", s, "thesis").outputs
            else:
                pr = PreparedLog(emulate("flight", seed=s, control_yaw=control))
                o = run_filter("thesis", pr, p)
            k = int(np.searchsorted(pr.t, 245.0)) - 1
            tr = pr.log.array("truth_yaw")
            out[control][0].append(abs((o["yaw"][k] - o["yaw"][0]) - (tr[k] - tr[0])))
            ends = np.arange(p.period - 1, len(pr.t), p.period)
            air = (pr.t[ends] > 10.0) & (pr.t[ends] < 230.0)
            out[control][1].append(int(np.sum(o["failed"][ends][air] > 0)))
    return (np.array(out["scenario"][0]), np.array(out["unfiltered"][0]), np.array(out["scenario"][1]),
            np.array(out["unfiltered"][1]))


def _errata_page(ev: Evaluation, seed: int):
    """The two errata, measured: rmse against truth of the magnetic heading Ψ_mag (100-sample
    mean) and of the thesis filter, with the corrected and the printed formula."""
    from ..calibration import Calibration, half_range_minmax, hard_iron_minmax
    from ..filters import run_filter
    from ..replay import PreparedLog
    from ..scoring import moving_mean, score_heading

    def scores(pr, params, scen, s):
        ref = pr.reference("truth")
        mag = moving_mean(np.unwrap(pr.steps(params.tilt).mag_heading, period=360.0), 100)
        # the scenario's own log with its preset is the summary table's run: taken from the cache
        cached = pr is ev.prepared(scen, s) and params == ev.params(scen, None)
        o = ev.run(scen, s, "thesis").outputs if cached else run_filter("thesis", pr, params)
        return (score_heading(pr.t, mag, None, ref)["rmse"], score_heading(pr.t, o["yaw"], o["ready"], ref)["rmse"])

    groups = {}
    cases = [("Glg. 14", scen) for scen in ("rotations", "quad_calibration")]
    cases += [("Glg. 16/17", scen) for scen in ("quad_external_turns", "flight")]
    for eq, scen in cases:
        vals = {"corrected": [], "as printed": []}
        for s in ev.seeds:
            pr = ev.prepared(scen, s)
            p = ev.params(scen, None)
            if eq == "Glg. 14":
                # the hard-iron offset from the log's own turns: (max+min)/2 against the printed (max−min)/2
                for lab, h in (("corrected", hard_iron_minmax(pr.mag)), ("as printed", half_range_minmax(pr.mag))):
                    vals[lab].append(scores(PreparedLog(pr.log, Calibration(gyro_bias=pr.bias, hard_iron=h)), p,
                                            scen, s))
            else:
                for lab, tilt in (("corrected", "corrected"), ("as printed", "thesis")):
                    vals[lab].append(scores(pr, p.replace(tilt=tilt), scen, s))
        for j, what in enumerate(("Ψ_mag", "filter")):
            groups[f"{eq}\n{scen}\n{what}"] = {k: float(np.mean([v[j] for v in vs])) for k, vs in vals.items()}
    return F.bar_figure(ERRATA_TITLE, groups, "rmse vs truth [deg]", (
        f"Mean over n = {len(ev.seeds)} seeds; per case the magnetic heading Ψ_mag (100-sample mean) and the thesis "
        f"filter (scenario preset). Glg. 14 prints the hard-iron bias as (Max−Min)/2 (the half-range); the offset is "
        f"(Max+Min)/2 — both from each log's own min/max. Glg. 16/17 print the tilt compensation with roll and "
        f"pitch exchanged; the corrected formula is SPEC §6. Turned by hand (rotations, quad_calibration) for "
        f"Glg. 14; tilted on the ball joint (quad_external_turns) and free flight for Glg. 16/17. yawtune uses the "
        f"corrected forms by default (--tilt thesis selects the printed one)."))


VARIANTS_HOLDOUT = ("flight", "quad_tools")


def _variants_page(seeds: tuple[int, ...], seed: int, quick: bool):
    """The variants of SPEC §10 (yawtune.tuning.variants): each row tuned on the training
    seeds of the suite without the held-out scenarios, scored on the report's seeds (held-out
    seeds) and on the held-out scenarios (all seeds)."""
    import textwrap

    from .. import tuning
    from ..tuning.suite import SPLIT_HELDOUT_SCENARIOS, SPLIT_HELDOUT_SEEDS
    from ..tuning.variants import compare_emulated

    trials = 8 if quick else 40
    train_seeds = (101,) if quick else (101, 102)
    duration = 30.0 if quick else 120.0
    suite = tuning.THESIS_SUITE.with_changes(train_seeds=train_seeds, heldout_seeds=seeds,
                                             holdout=list(VARIANTS_HOLDOUT), duration=duration)
    train, held = tuning.suite_logs(suite)
    rows = compare_emulated(train, held, trials=trials, seed=seed)
    cols = ["train", SPLIT_HELDOUT_SEEDS, SPLIT_HELDOUT_SCENARIOS]
    # headers and the list of switches over two lines or more: narrower columns, a larger font
    header = ["configuration", "switched on\n(tuned)", *[f"{c}\nrmse [deg]" for c in cols]]
    table, bold = [], []
    for r in rows:
        on = "\n".join(textwrap.wrap(", ".join(r.params[0].variants_on), 32)) if r.config.tuned else "–"
        table.append([r.config.label, on or "none", *[f"{r.scores[c].mean:.2f} ± {r.scores[c].std:.2f} "
                                                       f"(n={r.scores[c].n})" for c in cols]])
        bold.append(set())
    for j, c in enumerate(cols):
        vals = [r.scores[c].mean for r in rows]
        bold[int(np.nanargmin(vals))].add(j + 2)
    best_preset = min(r.scores[SPLIT_HELDOUT_SCENARIOS].mean for r in rows if not r.config.tuned)
    allv = rows[-1].scores[SPLIT_HELDOUT_SCENARIOS].mean
    return F.table_page(VARIANTS_TITLE, header, table, bold, (
        f"Heading rmse against truth per log [deg], mean ± std over the logs (n). Tuned rows: a TPE study of "
        f"{trials} trials each (seed {seed}, thesis presets enqueued first) on seeds "
        f"{', '.join(map(str, train_seeds))} of every scenario but {', '.join(VARIANTS_HOLDOUT)} ({duration:g} s "
        f"each); '+ NAME' searches that variant's switch (categorical) and its own parameters with the thresholds, "
        f"'+ all variants' every switch. Held-out seeds: the report's seeds {seeds[0]}–{seeds[-1]} of the training "
        f"scenarios; held-out scenarios: {', '.join(VARIANTS_HOLDOUT)} on all those seeds. On the held-out "
        f"scenarios all variants together score {allv:.2f}° against {best_preset:.2f}° for the better thesis "
        f"preset ({allv / best_preset:.2f}×). Full evaluation (200 trials, BROAD): benchmarks/bench_variants.py."),
        fontsize=7.5)


def _summary_page(ev: Evaluation, progress=None):
    from ..emulator import get_scenario

    cols = _columns(ev.optimised, ev.train_seeds)
    header = ["scenario\n(Abb.)", "thesis\nreports", *[_SHORT_HEADERS.get(c[0], c[0]).replace(" ", "\n")
                                                     for c in cols]]
    rows, bold = [], []
    for scen in SUMMARY_SCENARIOS:
        sc = get_scenario(scen)
        cells, means = [], []
        for _label, name, which in cols:
            v = ev.drifts(scen, name, which)
            cells.append(_ms(v))
            # the training column is on other seeds: not a fair contender for "best"
            means.append(v.mean() if v.size and which != "optimised train" else np.inf)
        best = int(np.argmin(means))
        # long scenario names and two thesis numbers go on two lines, so the columns stay narrow
        name = scen if len(scen) <= 16 else scen.replace("_", "_\n", 1)
        rows.append([f"{name} ({sc.figure.replace('Abb. ', '')})", _thesis_number(sc).replace(", ", ",\n"),
                     *cells])
        bold.append({best + 2})
        if progress:
            progress()
    peers = _peer_filters()
    short = [f"'{_SHORT_HEADERS[c[0]]}' = {c[0]}" for c in cols if c[0] in _SHORT_HEADERS]
    cap = (f"Cells: |drift| against the emulator's truth [deg] (SPEC §7: error at the end minus the error at the "
           f"first ready sample), mean±sd over n = {len(ev.seeds)} seeds ({ev.seeds[0]}–{ev.seeds[-1]}), every "
           f"filter scored the same way; best (lowest mean over these seeds) per row in bold on green. Columns: "
           f"{', '.join(short)} (the thesis filter with that parameter set). Baselines use the "
           f"scenario's thesis preset; 'optimised held-out' = the optimised set on these seeds, which the study "
           f"never saw; "
           f"'optimised train' = the same set on the study's training seeds "
           f"({', '.join(map(str, ev.train_seeds)) or 'not known for a given study or file'}). "
           f"Peer filters registered: {', '.join(peers) if peers else 'none on this branch'}. "
           f"The thesis column quotes what the thesis reports (often a different quantity).")
    return F.table_page(SUMMARY_TITLE, header, rows, bold, cap, fontsize=9)


# the summary's column headers, shortened so that 16 columns fit; the caption spells them out
_SHORT_HEADERS = {"thesis tab3": "tab3", "thesis tab4": "tab4", "thesis tab5": "tab5",
                  "thesis tab6": "tab6", "optimised train": "opt. train", "optimised held-out": "opt. held-out",
                  "optimised": "opt."}


def _optimisation_page(opt: dict, ev: Evaluation):
    """The study's history, importances (and Pareto front) over the table of the optimised
    set and the presets, train / held-out."""
    objective = opt.get("objective", "rmse")
    header = ["parameter set", "th_gyro", "th_norm", "th_diff", "mean_size", f"train {objective} [deg]",
              f"held-out {objective} [deg]"]
    rows, bold = [], []
    for r in opt["table"]:
        p = r["params"]
        rows.append([r["name"], f"{p['th_gyro']:.3g}", f"{p['th_norm']:.3g}", f"{p['th_diff']:.3g}",
                     str(p["mean_size"]), "n/a" if r["train"] is None else f"{r['train']:.3f}",
                     "n/a" if r["heldout"] is None else f"{r['heldout']:.3f}"])
        bold.append(set())
    if rows:
        for c in (5, 6):
            vals = [float(x[c]) if x[c] != "n/a" else np.inf for x in rows]
            bold[int(np.argmin(vals))].add(c)
    else:
        p = opt["params"]
        train = opt.get("train_value")  # a given study: its own value on its own training logs
        rows = [["optimised", f"{p.th_gyro:.3g}", f"{p.th_norm:.3g}", f"{p.th_diff:.3g}", str(p.mean_size),
                 "n/a" if train is None else f"{train:.3f}", "n/a"]]
        bold = [set()]
    where = ("train: the study's training logs; held-out: not known for a given study or file"
             if not opt["table"] else f"train: seeds the study was tuned on; held-out: the report's seeds "
             f"{ev.seeds[0]}–{ev.seeds[-1]}, never seen")
    return F.optimisation_figure(opt["history"], opt["importances"], opt["pareto"], (
        f"Source: {opt['source']}. History: objective of every finished trial and the best so far. Table: "
        f"{objective} against truth [deg], mean over the logs of each split ({where}); the best per column in "
        f"bold."), table=(header, rows, bold), title=OPT_TITLE)


def _title_page(seeds, opt: dict, broad_note: str, quick: bool, logs):
    now = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    p = opt["params"]
    lines = [
        f"yawtune {__version__} — {now}{' — QUICK run (fewer seeds, shorter study)' if quick else ''}",
        "",
        "Thesis: M. Bethge (2014), Optimierung einer magnetischen Orientierungskompensation durch "
        "Magnetfeldfehlererkennung (AQopter18).",
        f"Seeds: {', '.join(map(str, seeds))} (every emulated number is the mean ± sd over these, n = {len(seeds)}).",
        "Parameter sets (th_gyro deg/period, th_norm G/period, th_diff deg/period, mean_size samples):",
    ]
    for name in PRESETS:
        q = FilterParams.preset(name)
        lines.append(f"   {name}: {q.th_gyro:g}, {q.th_norm:g}, {q.th_diff:g}, {q.mean_size}")
    lines.append(f"   optimised: {p.th_gyro:.4g}, {p.th_norm:.4g}, {p.th_diff:.4g}, {p.mean_size}")
    lines += [
        f"   optimised set from: {opt['source']}.",
        "",
        "Where each number comes from:",
        "   emulated scenarios (yawtune's hardware emulator, SPEC §8) replayed with yawtune's filters; scores against",
        "   the emulator's truth (SPEC §7); the thesis's numbers are quoted from its text (§2.4–§5.4).",
        "   Filters: gyro, concept1, reject, dcm (Pololu MinIMU-9 AHRS), thesis (Konzept II) "
        f"with Tab. 3–6; peers: {', '.join(_peer_filters()) or 'none registered'}.",
        "   Abb. 17/18 are analogues (Otto 2012's measurements re-enacted with 'reject'), not reproductions.",
        f"BROAD section: {broad_note}",
        f"User logs: {', '.join(str(x) for x in logs) if logs else 'none given (--logs LOG … adds a page each)'}.",
    ]
    return F.text_page(TITLE, lines)


def _broad_page(directory, opt: dict, progress=None):
    """The BROAD trials scored with the benchmark's own metric (yawtune.benchmark): one
    row per filter, the thesis filter with tab4, tab6 and the report's optimised set,
    one column per trial and the group means; the best per column in bold."""
    from ..benchmark import benchmark_broad

    res = benchmark_broad(directory, params=opt["params"], progress=progress)
    trials = list(dict.fromkeys(t.trial for t in res.trials))
    groups = res.group_names
    rows_names = list(dict.fromkeys(t.filter for t in res.trials))
    by = {(t.trial, t.filter): t for t in res.trials}
    gby = {(g.group, g.filter): g for g in res.groups}
    # a group's short name in the header ("undisturbed", "magnetic"); the caption names it in full
    header = ["filter"] + [tr.split("_", 1)[0] for tr in trials] + [f"mean\n{g.split()[0]}" for g in groups]
    rows = [[name] + [f"{by[tr, name].heading_rmse:.2f}" for tr in trials]
            + [f"{gby[g, name].heading_rmse:.2f}" for g in groups] for name in rows_names]
    bold = [set() for _ in rows]
    for c in range(1, len(header)):
        vals = [float(r[c]) if r[c] != "nan" else np.inf for r in rows]
        bold[int(np.argmin(vals))].add(c)
    legend = "; ".join(f"{tr.split('_', 1)[0]} = {tr} ({by[tr, rows_names[0]].group})" for tr in trials)
    cap = (f"Heading RMSE [deg] per trial of {directory} and per group (mean of its trials). Metric of the "
           "benchmark: q_err = q_est ⊗ q_true⁻¹ in the earth frame, heading error 2·atan(|z/w|), movement samples "
           "only, NaN rows left out, no heading offset removed. The yaw-only filters (gyro, thesis) run on the 6D "
           "path (VQF 6D tilt, SPEC §6.1) and start from the absolute magnetic heading; dcm and the peers are "
           "scored with their own full orientation. dcm (the Pololu sketch: 50 Hz loop, first-order DCM update, "
           "Kp_ROLLPITCH 0.02, no disturbance rejection) loses its tilt in BROAD's fast turns, and its compass "
           "heading is tilt-compensated with that tilt. thesis[optimised] is the "
           f"report's optimised set ({opt['source']}), tuned on emulated logs, not on BROAD. Trials: {legend}.")
    return F.table_page(BROAD_TITLE, header, rows, bold, cap, fontsize=10)


def _log_page(path):
    from ..io import load_log
    from ..replay import replay

    log = load_log(path)
    names = [n for n in FILTERS if n in ("gyro", "concept1", "reject", "thesis", "dcm")]
    res = replay(log, filters=names)
    fig = F.replay_figure(res)
    fig.suptitle(f"Log — {Path(path).name}", fontsize=13, x=0.02, ha="left", fontweight="bold")
    lines = []
    for r in res.runs:
        s = r.scores
        lines.append(f"{r.label}: drift {s['drift']:.2f}°, rmse {s['rmse']:.2f}° ({res.reference.label})"
                     if s.get("drift") is not None else f"{r.label}: not scored")
    F._caption(fig, "; ".join(lines))
    fig.tight_layout(rect=(0, 0.08, 1, 0.95))
    return fig


def build_report(out: str | Path = "reports/evaluation.pdf", *, study: str | None = None,
                 params: str | Path | None = None, logs=(), broad: str | Path | None = None, seed: int = 1,
                 quick: bool = False, progress=None, storage: str | None = None) -> ReportResult:
    """Write the evaluation PDF to ``out`` (atomically) and its figures as PNG to
    ``<out dir>/figures/``.

    study / params  the optimised set: a study name (in ``storage``, as ``optimise
                    --storage``: default reports/yawtune.db) or a TOML file;
                    neither: a short optimisation is run here (the title page says so)
    logs            user log files: a replay page each
    broad           BROAD data directory: adds the BROAD page (yawtune.benchmark); without
                    it the page is left out and the title page says why
    seed            first seed; the report uses seeds seed … seed+4 (quick: seed, seed+1)
    progress        callable(stage: str, fraction: float) or None
    """
    import time

    import matplotlib

    matplotlib.use("Agg")
    matplotlib.rcParams["figure.max_open_warning"] = 0  # the pages are kept open until the PDF is written
    matplotlib.rcParams["pdf.fonttype"] = 42  # TrueType: the page text can be extracted (titles, numbers)
    from matplotlib.backends.backend_pdf import PdfPages

    t0 = time.perf_counter()
    if study is not None and params is not None:
        raise YawtuneError("give either {study} or {params}, not both", param="study", also=("params",))
    from ..tuning.samplers import check_seed

    check_seed(seed)  # it seeds the report's own study too
    out = Path(out)
    if out.suffix.lower() != ".pdf":
        raise YawtuneError("give a .pdf file name", param="out", value=out)
    if out.is_dir():
        raise YawtuneError("is a directory; give a .pdf file name", param="out", value=out)
    logs = [Path(p) for p in logs]
    for p in logs:
        if not p.is_file():
            raise YawtuneError("no such file" if not p.exists() else "is not a regular file (the report reads each "
                               "log twice, which a pipe cannot give): save it to a file", param="logs", value=p)
    from ..fileio import check_outputs, check_writable

    check_outputs({"out": out}, [*logs, params])
    broad_note = "not included: no BROAD directory given (--broad DIR adds it)."
    if broad is not None:
        from ..benchmark import broad_trials

        trials = broad_trials(broad)  # a missing or empty directory is a one-line error before the work
        broad_note = f"{len(trials)} trials of {broad}, scored with the benchmark's metric (its own page)."
    _check_inputs(logs, trials if broad is not None else [])
    fig_dir = out.parent / "figures"
    check_writable(fig_dir / "00_title.png", param="out")  # the PNGs beside the PDF, before the work too
    n_seeds = 2 if quick else 5
    seeds = tuple(range(seed, seed + n_seeds))

    stage_seconds: dict[str, float] = {}
    current = [None, time.perf_counter()]

    def step(stage, frac):
        if stage != current[0]:  # a new stage: the one before it ends now
            now = time.perf_counter()
            if current[0] is not None:
                stage_seconds[current[0]] = stage_seconds.get(current[0], 0.0) + now - current[1]
            current[0], current[1] = stage, now
        if progress and stage is not None:
            progress(stage, frac)

    step("optimisation", 0.0)
    opt = run_optimisation(study=study, params=params, seed=seed, quick=quick, heldout_seeds=seeds, storage=storage)
    ev = Evaluation(seeds, opt["params"], opt.get("train_seeds", ()))
    step("summary table", 0.25)
    done = [0]

    def tick():
        done[0] += 1
        step("summary table", 0.25 + 0.35 * done[0] / len(SUMMARY_SCENARIOS))

    figs = [_title_page(seeds, opt, broad_note, quick, logs), _summary_page(ev, tick)]
    step("figures", 0.6)
    figs += _figure_pages(ev, seed)
    step("errata", 0.75)
    figs.append(_errata_page(ev, seed))
    step("variants", 0.8)
    figs.append(_variants_page(seeds, seed, quick))
    step("optimisation page", 0.8)
    figs.append(_optimisation_page(opt, ev))
    if broad is not None:
        step("BROAD", 0.78)
        figs.append(_broad_page(broad, opt, lambda k, n, _trial: step("BROAD", 0.78 + 0.07 * k / n)))
    for p in logs:
        step("user logs", 0.85)
        figs.append(_log_page(p))
    step("writing", 0.85)
    titles = []
    for f in figs:
        st = f._suptitle.get_text() if f._suptitle is not None else ""
        titles.append(st)
    pngs = []
    metadata = {"Title": "yawtune evaluation report", "Author": "yawtune", "Creator": f"yawtune {__version__}",
                "Producer": f"yawtune {__version__} (matplotlib)", "CreationDate": _dt.datetime.now(_dt.UTC)}
    # the PNGs are a set with the PDF: written into a temporary directory and moved in place
    # only after the PDF is, so an interrupted run leaves the earlier PDF with its own PNGs
    with (png_set(fig_dir) as staging, atomic_path(out, param="out") as tmp,
          PdfPages(tmp, metadata=metadata) as pdf):
        for k, f in enumerate(figs):
            pdf.savefig(f)
            slug = "".join(c if c.isalnum() else "_" for c in titles[k].split(" — ")[0]).lower()
            slug = "_".join(part for part in slug.split("_") if part)
            png = fig_dir / f"{k:02d}_{slug or 'page'}.png"
            f.savefig(staging / png.name, format="png", dpi=80)
            pngs.append(png)
            import matplotlib.pyplot as plt

            plt.close(f)
            step("writing", 0.85 + 0.15 * (k + 1) / len(figs))
    step(None, 1.0)
    return ReportResult(out, pngs, titles, seeds, time.perf_counter() - t0, [broad_note, opt["source"]],
                        stage_seconds)


def _check_inputs(logs: list[Path], trials: list[Path]) -> None:
    """Read every ``--logs`` file and ``--broad`` trial now: a bad one is refused before the
    emulation (it was found only at its page, after ~15 s of work)."""
    from ..benchmark import load_trial
    from ..io import load_log

    for p in logs:
        load_log(p)
    for p in trials:
        load_trial(p)
