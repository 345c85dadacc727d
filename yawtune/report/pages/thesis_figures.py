"""One page per reproduced thesis figure (``figures.abb*``), with our numbers over the report's
seeds beside the thesis's in each caption."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from .. import figures as F
from ..evaluation import Evaluation
from .cells import caption_stat, thesis_number

def events_of(pr, *labels):
    ev = pr.log.meta.get("scenario", {}).get("events", [])
    return [(e["label"], e["t0"], e["t1"]) for e in ev if not labels or any(lab in e["label"] for lab in labels)]


def heading_data(ev: Evaluation, scenario: str, seed: int, *, mag_absolute=False, caption_extra=""):
    """(t, series, mag, modi, caption) of a heading page: the unfiltered yaw ('gyro'), the
    thesis filter with the scenario's preset and the truth, each relative to the start;
    the magnetic angle (absolute for a right axis, else from where the mean filter is full);
    the firmware's Modi; a caption with our |drift| beside the thesis's number."""
    from ...emulator import get_scenario
    from ...emulator.firmware import filter_mode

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
           f"filter {caption_stat(dt)}, unfiltered {caption_stat(dg)}. Thesis reports: {thesis_number(sc)}. "
           f"{caption_extra}")
    return pr.t, series, mag, modi, cap


def figure_pages(ev: Evaluation, seed: int, only: Iterable[int] | None = None):
    """One page per reproduced thesis figure (``figures.abb*``), with our numbers over the
    report's seeds beside the thesis's in each caption; ``only``: the pages of these
    numbers (0 = Abb. 8, in the order of ``figures.TITLES``), the others not computed."""
    from ...calibration import Calibration
    from ...emulator import get_scenario
    from ...replay import PreparedLog
    from ...scoring import moving_mean

    def rel_truth(pr):
        return F.relative(pr.log.array("truth_yaw"))

    def abb8():
        pr = ev.prepared("gyro_drift", seed)
        dg = ev.drifts("gyro_drift", "gyro")
        return F.abb8(pr.t, ev.run("gyro_drift", seed, "gyro").outputs["yaw"], (
            f"Emulated test board at rest, 300 s (seed {seed} shown). Unfiltered drift after 300 s: ours "
            f"{caption_stat(dg)}; thesis: over 5° (≈1°/min)."))

    def abb12_13():
        pr = ev.prepared("motor_noise", seed)
        t = pr.t
        incs = []
        for s in ev.seeds:
            m = ev.prepared("motor_noise", s).mag
            off, on = t < 39.0, t > 42.0
            incs.append(100.0 * (np.mean(np.std(m[on], axis=0) / np.std(m[off], axis=0)) - 1.0))
        incs = np.array(incs)
        return F.abb12_13(t, pr.mag, 40.0, (
            f"Quadrocopter clamped on the bench; the red line marks the motors switched on at 40 s. Bottom: moving "
            f"2 s standard deviation of each axis in % of its motors-off value, with fitted polynomial curves "
            f"(degree 3). Noise increase (mean of the axes): ours {incs.mean():.1f} ± "
            f"{incs.std(ddof=1) if incs.size > 1 else 0:.1f} % (n = {incs.size}); thesis 20–30 %."))

    def abb15_16():
        rest, dist = ev.prepared("dcm_static", seed), ev.prepared("dcm_magnet", seed)
        fl = np.array([np.std(ev.run("dcm_static", s, "dcm").outputs["yaw"]) for s in ev.seeds])
        dd = ev.drifts("dcm_static", "dcm")
        mx = np.array([ev.run("dcm_magnet", s, "dcm").scores["max_abs"] for s in ev.seeds])
        return F.abb15_16(
            (rest.t, ev.run("dcm_static", seed, "dcm").outputs["yaw"], rel_truth(rest)),
            (dist.t, ev.run("dcm_magnet", seed, "dcm").outputs["yaw"], rel_truth(dist), events_of(dist)),
            f"Top (Abb. 15): dcm on the test board at rest, 300 s: fluctuation (sd) ours {fl.mean():.2f}° "
            f"(n = {fl.size}), |drift| {caption_stat(dd)}; thesis ≈0.5° fluctuation, no noticeable drift. "
            f"Bottom (Abb. 16): "
            f"magnet at ≈10 cm (red), steel screwdriver (orange); dcm has no disturbance rejection and follows the "
            f"field: max |error| vs truth {caption_stat(mx)}; thesis: 'considerable deviation' (no number).")

    def abb17_18():  # analogues
        rot, mag_rest = ev.prepared("rotations", seed), ev.prepared("static_magnet", seed)
        y17 = ev.run("rotations", seed, "reject").outputs["yaw"]
        y18 = ev.run("static_magnet", seed, "reject").outputs["yaw"]
        m17 = np.array([ev.run("rotations", s, "reject").scores["max_abs"] for s in ev.seeds])
        m18 = np.array([ev.run("static_magnet", s, "reject").scores["max_abs"] for s in ev.seeds])
        return F.abb17_18(
            (rot.t, y17 - y17[0], rel_truth(rot)), (mag_rest.t, y18 - y18[0], rel_truth(mag_rest)),
            f"Analogues, not reproductions: Abb. 17/18 are measurements of Otto 2012 (quaternion filter that "
            f"ignores the magnetometer while it detects a disturbance). Shown: yawtune's 'reject' (the thesis test, "
            f"a failed test only ignores the magnetometer, no offset) on the emulated scenarios 'rotations' (top) "
            f"and 'static_magnet' (bottom). Max |error| vs truth: ours {caption_stat(m17)} (Otto: 0.31°) and "
            f"{caption_stat(m18)} (Otto: over 150°).")

    def abb30():
        pr = ev.prepared("noise_mean_filter", seed)
        raw = pr.steps("corrected").mag_heading
        rms = {n: float(np.std(moving_mean(np.unwrap(raw, period=360.0), n)[n:])) for n in (1, 50, 100)}
        return F.abb30(pr.t, raw, (
            f"Emulated test board at rest (seed {seed}); the raw tilt-compensated magnetic heading through mean "
            f"filters of 1, 50 and 100 samples. Noise (sd): {rms[1]:.2f}°, {rms[50]:.2f}°, {rms[100]:.2f}°. Thesis: "
            f"without the filter the noise is far above the gyro drift, 50 still shows outliers, 100 chosen (no "
            f"number)."))

    def heading(scenario: str, draw, **kw):
        """The page of a figure that is the scenario's heading plot (figures.heading_figure)."""
        def build():
            t, series, mag, _modi, cap = heading_data(ev, scenario, seed, **kw)
            return draw(t, series, mag, cap)
        return build

    def abb37():
        # the gap magnetic − filtered from before the scripted field change to the end
        gaps = []
        for s in ev.seeds:
            o = ev.run("quad_unfiltered_control", s, "thesis").outputs
            g = o["mag_angle"] - o["yaw"]
            gaps.append(abs((g[-1] - g[15000]) if len(g) > 15000 else g[-1] - g[0]))
        gaps = np.array(gaps)
        t, series, mag, modi, cap = heading_data(ev, "quad_unfiltered_control", seed, caption_extra=(
            f"Scripted (assumption): a magnet put down on the bench near 180 s turns the field by 15.5–18.5°; the test "
            f"trips once and the offset keeps the change. Gap |magnetic − filtered| at the end (from 150 s): ours "
            f"{gaps.mean():.1f} ± {gaps.std(ddof=1) if gaps.size > 1 else 0:.1f}° (n = {gaps.size}); thesis 10–15°."))
        return F.abb37(t, series, mag, modi, cap)

    def abb39():
        t, series, mag, modi, cap = heading_data(ev, "quad_tools", seed, mag_absolute=True, caption_extra=(
            "Pliers 16–18 s, magnet 21–23 s and 50–52 s shaded; magnetic angle on the right axis."))
        events = [(lab, a, b) for lab, a, b in events_of(ev.prepared("quad_tools", seed)) if "motors" not in lab]
        return F.abb39(t, series, mag, modi, events, cap)

    def abb41_42():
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
        return F.abb41_42(pr.t, gy, old_h, cur_h, (
            f"Quadrocopter turned by hand, motors off; magnetic angle (raw, tilt compensated) with the calibration of "
            f"§5.2 made on the test board (top) and the current one made on the vehicle (bottom). Max deviation "
            f"from the unfiltered yaw: ours {np.mean(dev_old):.1f}° (old) and {np.mean(dev_cur):.1f}° (current), "
            f"n = {len(dev_old)}; thesis over 50° and ≈20°."))

    def abb45_46():
        # the error at 245 s, and the same runs controlled by the unfiltered yaw
        errs, errs_cf, fails, fails_cf = flight_counterfactual(ev)
        sc = get_scenario("flight")
        t, series, mag, modi, cap = heading_data(ev, "flight", seed, caption_extra=(
            f"|Error| of the filtered heading at 245 s: ours {caption_stat(errs)}; thesis 2.5° (unfiltered "
            f"2.0°). What the emulator reproduces: control by the filtered yaw is worse than by the unfiltered yaw, "
            f"and why — the yaw controller reacts to the filter's jumps, the vehicle turns, more tests fail and the "
            f"offset stores the error: the same runs (physics, seeds) controlled by the unfiltered yaw give "
            f"{caption_stat(errs_cf)} ({np.mean(fails_cf):.0f} failed tests in flight against "
            f"{np.mean(fails):.0f}). Not reproduced: the size of the thesis's error, the unfiltered drift growing "
            f"after landing, a sign error in the firmware."))
        return F.abb45_46(t, series, mag, modi, [(sc.thesis["landing_s"], "landing"), (245.0, "aligned")], cap)

    # in the order of figures.TITLES
    builders = [
        abb8, abb12_13, abb15_16, abb17_18, abb30,
        heading("static", F.abb31),
        heading("static_strong_drift", F.abb32, caption_extra=(
            "The board creeps 1.5–2.5° (either way) during the bias measurement, so the sign of the drift varies.")),
        heading("static_magnet", F.abb33, mag_absolute=True,
                caption_extra="Magnetic angle on the right axis, as in the thesis."),
        heading("rotations", F.abb34),
        heading("rotations_magnet", F.abb35),
        abb37,
        heading("quad_static", F.abb38),
        abb39,
        heading("quad_external_turns", F.abb40),
        abb41_42,
        heading("flight_static", F.abb44),
        abb45_46,
    ]
    chosen = range(len(builders)) if only is None else set(only)
    return [build() for k, build in enumerate(builders) if k in chosen]


def flight_counterfactual(ev: Evaluation):
    """|error| (deg) of the thesis filter at 245 s and its failed tests in flight (10–230 s),
    per seed, with the scenario's filtered yaw control and with the unfiltered yaw held
    instead (:func:`yawtune.emulator.emulate` ``control_yaw='unfiltered'``)."""
    from ...filters import run_filter

    out = {"scenario": ([], []), "unfiltered": ([], [])}
    p = ev.params("flight", None)
    for s in ev.seeds:
        for control in out:
            if control == "scenario":  # the run the flight page made (the summary table uses it too)
                pr, o = ev.prepared("flight", s), ev.run("flight", s, "thesis").outputs
            else:
                pr = ev.prepared("flight", s, control_yaw=control)  # emulated with the others, up front
                o = run_filter("thesis", pr, p)
            k = int(np.searchsorted(pr.t, 245.0)) - 1
            tr = pr.log.array("truth_yaw")
            out[control][0].append(abs((o["yaw"][k] - o["yaw"][0]) - (tr[k] - tr[0])))
            ends = np.arange(p.period - 1, len(pr.t), p.period)
            air = (pr.t[ends] > 10.0) & (pr.t[ends] < 230.0)
            out[control][1].append(int(np.sum(o["failed"][ends][air] > 0)))
    return (np.array(out["scenario"][0]), np.array(out["unfiltered"][0]), np.array(out["scenario"][1]),
            np.array(out["unfiltered"][1]))
