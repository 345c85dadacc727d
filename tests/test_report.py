"""The PDF report: page titles in order, figures plotting the expected series,
atomic writing (an interrupted run leaves the earlier PDF intact), the CLI."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

from yawtune.emulator import emulate
from yawtune.errors import YawtuneError
from yawtune.filters import run_filter
from yawtune.filters.params import FilterParams
from yawtune.replay import PreparedLog
from yawtune.report import build as B
from yawtune.report import evaluation as E
from yawtune.report import figures as F
from yawtune.report import pages as P
from yawtune.report.figures import tables as FT
from yawtune.report.pages import broad as PB
from yawtune.report.pages import cells as PC
from yawtune.report.pages import summary as PS
from yawtune.scoring import moving_mean

pypdf = pytest.importorskip("pypdf")


@pytest.fixture(scope="module")
def quick_pdf(tmp_path_factory):
    """``yawtune report --quick`` through the CLI (with --params, which skips the study and
    keeps this fast; the study path is tested in test_short_optimisation)."""
    from typer.testing import CliRunner

    from yawtune import cli

    out = tmp_path_factory.mktemp("rep") / "evaluation.pdf"
    params = out.parent / "p.toml"
    params.write_text(FilterParams.preset("tab6").to_toml(), encoding="utf-8")
    res = CliRunner().invoke(cli.app, ["report", "--quick", "--out", str(out), "--params", str(params),
                                       "--logs", "logs/static_magnet.csv", "--verbose"])
    assert res.exit_code == 0, res.output
    assert f"wrote {out} (23 pages, 23 PNGs" in " ".join(res.stdout.split())
    figures = sorted((out.parent / "figures").glob("*.png"))
    return out, figures, res.stderr


def test_variants_page_after_the_errata_before_the_optimisation():
    titles = P.page_titles()
    k = titles.index(P.VARIANTS_TITLE)
    assert titles[k - 1] == P.ERRATA_TITLE and titles[k + 1] == P.OPT_TITLE
    assert P.VARIANTS_TITLE.startswith("Variants beyond the thesis")


def _page_texts(pdf):
    reader = pypdf.PdfReader(str(pdf))
    return [" ".join((page.extract_text() or "").split()) for page in reader.pages], reader


def test_quick_pdf_page_titles_in_order(quick_pdf):
    out, figures, _ = quick_pdf
    texts, reader = _page_texts(out)
    expected = P.page_titles(logs=["logs/static_magnet.csv"])
    # one page per title, in order (the text order inside a page is the drawing order,
    # so each page's text must contain its own title and no later one's)
    assert len(texts) == len(expected)
    for k, title in enumerate(expected):
        assert " ".join(title.split()) in texts[k], (k, title, texts[k][:200])
    assert [t.split(" — ")[0] for t in expected if t.startswith("Abb.")] == [
        "Abb. 8", "Abb. 12/13", "Abb. 15/16", "Abb. 17/18", "Abb. 30", "Abb. 31", "Abb. 32", "Abb. 33", "Abb. 34",
        "Abb. 35", "Abb. 37", "Abb. 38", "Abb. 39", "Abb. 40", "Abb. 41/42", "Abb. 44", "Abb. 45/46"]
    meta = reader.metadata
    assert meta.title == "yawtune evaluation report"
    from yawtune import __version__

    assert __version__ in meta.creator and meta.producer == "PDFium"  # PDFium put the two processes' pages together
    assert len(figures) == len(expected) and all(p.stat().st_size > 1000 for p in figures)
    assert figures[2].name == "02_abb_8.png" and figures[-1].name == "22_log.png"
    # the title page says where the optimised set and the BROAD section come from
    first = reader.pages[0].extract_text()
    assert "parameters from" in first and "BROAD section: not included" in first


def test_summary_row_has_a_number_for_every_filter(quick_pdf):
    out, _, _ = quick_pdf
    text = pypdf.PdfReader(str(out)).pages[1].extract_text()
    assert "static_magnet" in text and "dcm" in text and "optimised" in text and "n = 2" in text


def test_verbose_prints_each_stage_once_with_its_seconds(quick_pdf):
    """--verbose: one line per stage on stderr, in the order run; together they are the run's time
    within the start-up (the CLI's own line says how long build_report took)."""
    _, figures, err = quick_pdf
    import re

    stages = re.findall(r"^([a-zA-Z ]+): (\d+\.\d) s \(CPU \d+\.\d s\)$", err, flags=re.M)
    assert [name for name, _ in stages] == ["emulating", "optimisation", "errata", "figures", "optimisation page",
                                            "user logs", "summary table", "variants", "writing"]
    assert all(float(sec) >= 0.0 for _, sec in stages) and float(dict(stages)["writing"]) > 0.0
    assert len(figures) == 23
    assert not list(figures[0].parent.glob("*.tmp"))


def test_one_run_per_parameter_values():
    """The evaluation cache is keyed by the values a filter runs with: the scenario's preset
    and the same preset asked for by name are one run, another preset is another."""
    ev = E.Evaluation((1,), FilterParams.preset("tab4"))
    ev._logs[("static", 1, None, "scenario")] = PreparedLog(emulate("static", seed=1, duration=20.0))
    preset = ev.params("static", None).name
    by_default, by_name = ev.run("static", 1, "thesis"), ev.run("static", 1, "thesis", preset)
    assert isinstance(by_default, E.FilterRun) and by_name is by_default
    other = ev.run("static", 1, "thesis", "tab3" if preset != "tab3" else "tab4")
    assert other is not by_default and len(ev._runs) == 2
    assert ev.run("static", 1, "gyro", "tab3") is ev.run("static", 1, "gyro")  # gyro takes no parameters
    np.testing.assert_array_equal(by_default.outputs["yaw"],
                                  run_filter("thesis", ev.prepared("static", 1), FilterParams.preset(preset))["yaw"])


def test_scores_from_the_forked_process_are_the_scores_made_here():
    """The peers' summary cells scored in a forked process (``start_scoring``) are the
    scores this process makes of the same runs; a page that asks a run scored there for its
    outputs gets them (run here)."""
    from yawtune.emulator.many import EmulationSpec

    ev, here = E.Evaluation((1, 2), None), E.Evaluation((1, 2), None)
    specs = [EmulationSpec(sc, s, 15.0) for sc in ("static_magnet", "rotations") for s in (1, 2)]
    ev.emulate_all(specs)
    here._logs = dict(ev._logs)
    jobs = [(sp.scenario, sp.seed, name) for sp in specs for name in ("vqf", "madgwick", "gyro")]
    with ev.start_scoring([(sc, s, n, 15.0) for sc, s, n in jobs]) as call:
        assert call.proc is not None  # really another process, on this 2-core machine
        ev.take_scores(call)
    for sc, s, name in jobs:
        theirs = ev.run(sc, s, name, duration=15.0, outputs=False)
        assert theirs is not None and theirs.outputs is None
        ours = here.run(sc, s, name, duration=15.0)
        assert theirs.scores == ours.scores, (sc, s, name)
        assert theirs.scores["drift"] is not None
    full = ev.run("rotations", 2, "vqf", duration=15.0)
    np.testing.assert_array_equal(full.outputs["yaw"], here.run("rotations", 2, "vqf", duration=15.0).outputs["yaw"])


def test_a_forked_call_gives_its_value_or_one_line():
    from yawtune.report.forked import ForkedCall

    with ForkedCall("adding", sum, [1, 2, 3]) as call:
        assert call.result() == 6
    with ForkedCall("reading it", int, "x7") as call, pytest.raises(YawtuneError, match=r"^reading it: ValueError"):
        call.result()
    with ForkedCall("dying", os._exit, 3) as call, pytest.raises(YawtuneError, match=r"dying: .*ended \(status 3"):
        call.result()
    call = ForkedCall("sleeping", time.sleep, 30)
    call.stop()  # an interrupt here: the child is ended, not waited for
    assert call.proc.exitcode is not None


def test_the_report_module_starts_its_emulation_without_matplotlib_optuna_or_pandas():
    """build_report's module and the page plan load neither matplotlib nor optuna nor pandas:
    they are imported beside the emulation's workers (its meanwhile), not before them."""
    import subprocess
    import sys

    code = ("import sys, yawtune.report.build as b, yawtune.report.pages as p\n"
            "print(len(p.page_titles()), [m for m in ('matplotlib', 'optuna', 'pandas') if m in sys.modules])\n"
            "b._import_for_the_forks()\n"
            "print([m for m in ('matplotlib.backends.backend_pdf', 'optuna', 'pypdfium2') if m not in sys.modules])\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split("\n")[:2] == ["22 []", "[]"]


def test_a_finished_page_keeps_its_tight_layout_and_is_drawn_once_when_saved(tmp_path, monkeypatch):
    """F.finish lays the page out (tight_layout) and leaves no layout engine behind, with
    which savefig drew every page twice; the axes stand where tight_layout put them."""
    import matplotlib.figure
    import matplotlib.pyplot as plt

    def page():
        fig, axes = F.new_figure("Abb. 0 — a test page", rows=2)
        axes[0].plot([0.0, 300.0], [0.0, -1.5], label="yaw")
        axes[1].set_ylabel("Modi")
        return fig, axes

    fig, axes = page()
    F.finish(fig, "a caption " * 40)
    plain, plain_axes = page()
    F.add_caption(plain, "a caption " * 40)
    plain.tight_layout(rect=(0, 0.16, 1, 0.95))
    assert fig.get_layout_engine() is None and plain.get_layout_engine() is not None
    for a, b in zip(axes, plain_axes, strict=True):
        np.testing.assert_array_equal(a.get_position().get_points(), b.get_position().get_points())
    draws = []
    real = matplotlib.figure.Figure.draw
    monkeypatch.setattr(matplotlib.figure.Figure, "draw", lambda self, r: (draws.append(self), real(self, r))[1])
    fig.savefig(tmp_path / "once.pdf")
    plain.savefig(tmp_path / "twice.pdf")
    assert draws.count(fig) == 1 and draws.count(plain) == 2
    plt.close(fig)
    plt.close(plain)


def test_each_png_is_its_pdf_page(tmp_path):
    """rasterise_pages: page k (a black bar at its own height) becomes paths[k], at the dpi
    asked (each of the report's page writers rasterises its own part so)."""
    import matplotlib.pyplot as plt
    from matplotlib.backends.backend_pdf import PdfPages
    from PIL import Image

    from yawtune.report.pdf import rasterise_pages

    pdf = tmp_path / "bars.pdf"
    with PdfPages(pdf) as pages:
        for k in range(5):
            fig = plt.figure(figsize=(3.0, 2.0))
            fig.add_artist(plt.Rectangle((0.0, 0.1 + 0.15 * k), 1.0, 0.1, color="black"))
            pages.savefig(fig)
            plt.close(fig)
    paths = [tmp_path / f"{k:02d}.png" for k in range(5)]
    rasterise_pages(pdf, paths, dpi=50)
    for k, p in enumerate(paths):
        img = np.asarray(Image.open(p).convert("L"), dtype=float)
        assert img.shape == (100, 150)  # 2 × 3 in at 50 dpi
        dark_rows = np.flatnonzero(img.mean(axis=1) < 64)
        # the bar spans 10 % of the height from 10 + 15·k % up (image rows count down)
        centre = 100 * (1.0 - (0.15 + 0.15 * k))
        assert dark_rows.size >= 8 and abs(dark_rows.mean() - centre) < 2, (k, dark_rows)


def _titled(title: str):
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(3.0, 2.0))
    fig.suptitle(title)
    return fig


def test_report_pages_put_a_forked_part_in_its_place(tmp_path):
    """Pages 1–2 built and written by a forked process, 0 and 3 by this one (and its own
    helper): the PDF has them in page order, each PNG is named by its page."""
    from yawtune.report.pdf import ReportPages

    titles = ["A — first", "B — built there", "C — built there", "D — last"]
    out, figs = tmp_path / "r.pdf", tmp_path / "figures"
    with (ReportPages(out, figs, titles) as pages,
          pages.start_part(1, lambda: [_titled(titles[1]), _titled(titles[2])], "the middle pages") as part):
        pngs, got = pages.finish({0: _titled(titles[0]), 3: _titled(titles[3])}, [part])
    texts = [p.extract_text() for p in pypdf.PdfReader(out).pages]
    assert [t.split()[0] for t in texts] == ["A", "B", "C", "D"]
    assert got == titles and [p.name for p in pngs] == ["00_a.png", "01_b.png", "02_c.png", "03_d.png"]
    assert sorted(p.name for p in figs.iterdir()) == [p.name for p in pngs]


def test_report_pages_refuse_a_page_out_of_place_and_leave_nothing(tmp_path):
    from yawtune.report.pdf import ReportPages

    out, figs = tmp_path / "r.pdf", tmp_path / "figures"
    with (pytest.raises(YawtuneError, match=r"^the middle pages: ValueError: page 1 is 'C', the report expects 'B'"),
          ReportPages(out, figs, ["A", "B", "C"]) as pages,
          pages.start_part(1, lambda: [_titled("C"), _titled("B")], "the middle pages") as part):
        pages.finish({0: _titled("A")}, [part])
    assert not out.exists() and not figs.exists() and list(tmp_path.iterdir()) == []


def test_leading_counts_what_stepping_counts():
    for n in range(0, 12):
        items = list(range(11))
        calls = []

        def holds(x, n=n, calls=calls):
            calls.append(x)
            return x < n

        assert FT._leading(items, holds) == min(n, 11)
        assert len(calls) <= 4  # bisection: ceil(log2(12)) checks, not one per item


def test_interrupted_report_leaves_the_earlier_pdf(tmp_path, monkeypatch):
    out = tmp_path / "evaluation.pdf"
    out.write_bytes(b"%PDF-1.4 the earlier good report")
    before = out.read_bytes()
    calls = {"n": 0}

    def boom(*a, **k):
        calls["n"] += 1
        raise KeyboardInterrupt

    monkeypatch.setattr(F, "optimisation_figure", boom)
    params = tmp_path / "p.toml"
    params.write_text(FilterParams.preset("tab4").to_toml(), encoding="utf-8")
    with pytest.raises(KeyboardInterrupt):
        B.build_report(out, params=params, quick=True)
    assert calls["n"] == 1
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")) == []


def test_interrupted_while_writing_pages(tmp_path, monkeypatch):
    """Killed in the middle of writing the PDF pages: the temporary file is removed and
    the earlier report is untouched. Up to there, every stage told a fraction no lower
    than the one before."""
    from matplotlib.backends import backend_pdf

    out = tmp_path / "evaluation.pdf"
    out.write_bytes(b"%PDF-1.4 good")
    real = backend_pdf.PdfPages.savefig
    count = {"n": 0}
    parent = os.getpid()

    def savefig(self, *a, **k):  # the forked page writers inherit it: only this process's third page stops
        count["n"] += 1
        if count["n"] == 3 and os.getpid() == parent:
            raise KeyboardInterrupt
        return real(self, *a, **k)

    monkeypatch.setattr(backend_pdf.PdfPages, "savefig", savefig)
    told = []
    params = tmp_path / "p.toml"
    params.write_text(FilterParams.preset("tab4").to_toml(), encoding="utf-8")
    with pytest.raises(KeyboardInterrupt):
        B.build_report(out, params=params, quick=True, progress=lambda st, f: told.append((st, f)))
    fractions = [f for _, f in told]
    assert fractions == sorted(fractions) and 0.85 < fractions[-1] < 1.0
    assert list(dict.fromkeys(st for st, _ in told)) == ["emulating", "optimisation", "errata", "figures",
                                                         "optimisation page", "summary table", "variants", "writing"]
    assert out.read_bytes() == b"%PDF-1.4 good"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".evaluation")]


def test_bad_options_are_one_line_errors(tmp_path):
    with pytest.raises(YawtuneError, match="^out = .*give a .pdf file name"):
        B.build_report(tmp_path / "x.txt", quick=True)
    with pytest.raises(YawtuneError, match="^logs = .*no such file"):
        B.build_report(tmp_path / "x.pdf", quick=True, logs=[tmp_path / "missing.csv"])
    with pytest.raises(YawtuneError, match="either"):
        B.build_report(tmp_path / "x.pdf", quick=True, study="s", params="p.toml")


# ---- figure functions: the plotted data are the expected series ---------------------------
def _line(ax, label):
    for ln in ax.get_lines():
        if ln.get_label() == label:
            return ln
    raise AssertionError(f"no line {label!r}: {[ln.get_label() for ln in ax.get_lines()]}")


def test_heading_figure_plots_the_series_mag_on_the_right_and_the_modi_strip():
    pr = PreparedLog(emulate("quad_tools", seed=1, duration=30.0))
    p = FilterParams.preset("tab5")
    th = run_filter("thesis", pr, p)
    gy = run_filter("gyro", pr, p)
    modi = np.where(th["passed"], 2.0, np.where(th["failed"] > 0, 1.0, 0.0))
    fig = F.heading_figure("Abb. 39 — x", pr.t, {"gyro": gy["yaw"], "thesis": th["yaw"]}, mag=th["mag_angle"],
                           mag_right=True, modi=modi, events=[("pliers", 16.0, 18.0)], caption="c")
    ax, ax_modi, ax_right = fig.axes[0], fig.axes[1], fig.axes[2]
    np.testing.assert_array_equal(_line(ax, "gyro").get_ydata(), gy["yaw"])
    np.testing.assert_array_equal(_line(ax, "thesis").get_ydata(), th["yaw"])
    assert _line(ax, "thesis").get_color() == F.COLORS["thesis"]
    np.testing.assert_array_equal(_line(ax_right, "magnetic angle Ψ_mag (right axis)").get_ydata(), th["mag_angle"])
    assert "Ψ_mag" in ax_right.get_ylabel() and "[deg]" in ax_right.get_ylabel()
    np.testing.assert_array_equal(_line(ax_modi, "Modi").get_ydata(), modi)
    assert ax.get_ylabel() == "yaw angle [deg]" and ax_modi.get_xlabel() == "time t [s]"


def test_mean_filter_figure_three_sizes():
    pr = PreparedLog(emulate("noise_mean_filter", seed=1, duration=10.0))
    raw = pr.steps("corrected").mag_heading
    fig = F.mean_filter_figure(pr.t, raw, (1, 50, 100), "c")
    ax = fig.axes[0]
    assert [ln.get_label() for ln in ax.get_lines()] == ["MW-F 1", "MW-F 50", "MW-F 100"]
    y100 = moving_mean(np.unwrap(raw, period=360.0), 100)
    np.testing.assert_allclose(_line(ax, "MW-F 100").get_ydata(), y100 - y100[100:].mean())
    # the 100-sample filter is quieter than the raw heading by about √100
    assert np.std(_line(ax, "MW-F 1").get_ydata()) > 5 * np.std(_line(ax, "MW-F 100").get_ydata()[100:])


def test_motor_noise_figure_marker_and_fitted_curves():
    pr = PreparedLog(emulate("motor_noise", seed=1, duration=60.0))
    fig = F.motor_noise_figure(pr.t, pr.mag, 40.0, "c", window=2.0, degree=3)
    top, bottom = fig.axes[0], fig.axes[1]
    np.testing.assert_allclose(_line(top, "mag_x").get_ydata(),
                               (pr.mag[:, 0] - pr.mag[pr.t < 40.0, 0].mean()) * 1000.0)
    assert list(_line(top, "motors on").get_xdata()) == [40.0, 40.0]
    fit = _line(bottom, "fit (degree 3) x").get_ydata()
    noise = _line(bottom, "noise mag_x").get_ydata()
    tc = _line(bottom, "noise mag_x").get_xdata()
    assert abs(np.mean(noise[tc < 38])) < 5.0  # % change before the motors: ≈0 by construction
    assert np.mean(noise[tc > 45]) > 10.0      # the motors raise the noise
    assert np.sqrt(np.mean((fit - noise) ** 2)) < np.std(noise)


def test_gyro_drift_and_calibration_figures():
    pr = PreparedLog(emulate("gyro_drift", seed=1, duration=20.0))
    gy = run_filter("gyro", pr, FilterParams.preset("tab4"))["yaw"]
    fig = F.gyro_drift_figure(pr.t, gy, "c")
    np.testing.assert_allclose(_line(fig.axes[0], "gyro").get_ydata(), gy - gy[0])
    old = np.linspace(0, 90, len(pr.t))
    fig = F.calibration_figure(pr.t, gy, old, old * 0.5, "c")
    np.testing.assert_allclose(_line(fig.axes[0], "magnetic angle, calibration of §5.2").get_ydata(), old)
    np.testing.assert_allclose(_line(fig.axes[1], "magnetic angle, current calibration").get_ydata(), old * 0.5)


def test_one_colour_per_filter():
    labels = ["gyro", "concept1", "reject", "dcm", "thesis[tab3]", "thesis[tab5]", "thesis[tab6]", "optimised"]
    colours = [F.color_of(lab) for lab in labels]
    assert len(set(colours)) == len(colours)
    assert F.color_of("thesis[tab5]") == F.COLORS["tab5"] and F.color_of("vqf") == F.COLORS["vqf"]
    assert F.color_of("reject[firmware]") == F.COLORS["reject"] != F.color_of("thesis[firmware]")


def test_summary_columns_include_every_registered_filter(monkeypatch):
    from yawtune.filters import FILTERS, FilterInfo

    monkeypatch.setitem(FILTERS, "peerx", FilterInfo("peerx", "a peer", False))
    cols = [c[0] for c in PS.summary_columns(FilterParams.preset("tab4"))]
    peers = [n for n in FILTERS if n not in ("gyro", "concept1", "reject", "dcm", "thesis")]
    assert {"vqf", "fusion", "madgwick"} <= set(peers) and peers[-1] == "peerx"
    assert cols == ["gyro", "concept1", "reject", "dcm", "thesis tab3", "thesis tab4", "thesis tab5", "thesis tab6",
                    "optimised", *peers]
    cols = [c[0] for c in PS.summary_columns(FilterParams.preset("tab4"), (101,))]
    assert cols[8:] == ["optimised train", "optimised held-out", *peers]


def test_cli_refuses_study_and_params_together(run, tmp_path):
    code, out, err = run("report", "--quick", "--out", tmp_path / "r.pdf", "--study", "x", "--params", "p.toml")
    assert code == 2 and "either" in err and not (tmp_path / "r.pdf").exists()


def test_short_optimisation():
    """No study given: the report runs a short seeded study itself (quick: 8 trials on
    training seed 101), held out on the report's seeds."""
    opt = E.run_optimisation(study=None, params=None, seed=1, quick=True, heldout_seeds=(1,))
    assert len(opt.history) == 8 and opt.train_seeds == (101,)
    assert "short study run by this report: 8 trials" in opt.source
    names = [r["name"] for r in opt.table]
    assert names == ["optimised", "tab3", "tab4", "tab5", "tab6"]
    best = opt.table[0]
    # the optimised set is the best on its training logs among the sets tried (the presets
    # are the study's first trials)
    assert best["train"] <= min(r["train"] for r in opt.table[1:]) + 1e-9
    assert min(v for _, v in opt.history) == pytest.approx(best["train"], rel=1e-6)
    assert opt.params.name == "optimised" and isinstance(opt.importances, (dict, str))


def test_every_reproduced_figure_has_its_function_and_title():
    for number, title in F.TITLES.items():
        fn = getattr(F, "abb" + number.replace("/", "_"))
        assert callable(fn) and title.startswith(f"Abb. {number} — ")
    assert list(F.TITLES.values()) == P.FIGURE_TITLES


def test_abb15_16_dcm_rest_and_shaded_magnet_and_screwdriver():
    rest = PreparedLog(emulate("dcm_static", seed=1, duration=10.0))
    dist = PreparedLog(emulate("dcm_magnet", seed=1))
    p = FilterParams.preset("tab4")
    y_rest, y_dist = run_filter("dcm", rest, p)["yaw"], run_filter("dcm", dist, p)["yaw"]
    events = [(e["label"], e["t0"], e["t1"]) for e in dist.log.meta["scenario"]["events"]]
    fig = F.abb15_16((rest.t, y_rest, rest.t * 0), (dist.t, y_dist, dist.t * 0, events), "c")
    top, bottom = fig.axes[0], fig.axes[1]
    label = "dcm (Pololu MinIMU-9 AHRS)"
    np.testing.assert_array_equal(_line(top, label).get_ydata(), y_rest)
    np.testing.assert_array_equal(_line(bottom, label).get_ydata(), y_dist)
    assert _line(bottom, label).get_color() == F.COLORS["dcm"]
    spans = {p.get_label(): p for p in bottom.patches}
    assert set(spans) == {"magnet at ≈10 cm", "steel screwdriver"}
    # red magnet, orange screwdriver (the thesis's colours), over the scripted intervals
    x0 = spans["magnet at ≈10 cm"].get_x()
    assert x0 == pytest.approx(14.0) and x0 + spans["magnet at ≈10 cm"].get_width() == pytest.approx(36.0)
    assert spans["magnet at ≈10 cm"].get_facecolor()[0] > spans["magnet at ≈10 cm"].get_facecolor()[2]
    # the time axes are separate (300 s beside 90 s)
    assert top.get_xlim() != bottom.get_xlim()


def test_abb17_18_reject_on_rotations_and_at_rest():
    t = np.arange(100) / 100.0
    fig = F.abb17_18((t, t * 2, t * 2.1), (t, t * 0 + 1, t * 0), "c")
    np.testing.assert_array_equal(_line(fig.axes[0], "reject").get_ydata(), t * 2)
    np.testing.assert_array_equal(_line(fig.axes[0], "truth").get_ydata(), t * 2.1)
    np.testing.assert_array_equal(_line(fig.axes[1], "reject").get_ydata(), t * 0 + 1)
    assert _line(fig.axes[1], "reject").get_color() == F.COLORS["reject"]


def test_abb45_46_markers_and_modi():
    t = np.arange(300) * 1.0
    series = {"gyro": t * 0.01, "thesis": t * 0.02, "truth": t * 0}
    modi = (t > 10).astype(float) * 2
    fig = F.abb45_46(t, series, t * 0.03, modi, [(230.0, "landing"), (245.0, "aligned")], "c")
    ax = fig.axes[0]
    vlines = [ln.get_xdata()[0] for ln in ax.get_lines() if ln.get_linestyle() == ":"]
    assert vlines == [230.0, 245.0]
    np.testing.assert_array_equal(_line(fig.axes[1], "Modi").get_ydata(), modi)
    np.testing.assert_array_equal(_line(ax, "magnetic angle Ψ_mag").get_ydata(), t * 0.03)


def test_errata_bars_and_optimisation_figure_data():
    fig = F.bar_figure("Errata — x", {"Glg. 14": {"corrected": 1.0, "as printed": 5.0}}, "rmse [deg]", "c")
    heights = sorted(b.get_height() for b in fig.axes[0].patches)
    assert heights == [1.0, 5.0]
    fig = F.optimisation_figure([(0, 3.0), (1, 2.0), (2, 2.5)], {"th_diff": 0.7, "mean_size": 0.3}, None, "c")
    hist = fig.axes[0]
    np.testing.assert_array_equal(_line(hist, "trial").get_ydata(), [3.0, 2.0, 2.5])
    np.testing.assert_array_equal(_line(hist, "best so far").get_ydata(), [3.0, 2.0, 2.0])
    assert sorted(b.get_width() for b in fig.axes[1].patches) == [0.3, 0.7]


def _width(ax) -> float:
    return ax.get_position().width


def test_optimisation_page_gives_a_missing_pareto_front_to_the_history():
    """One objective: no empty Pareto panel, the history as wide as two panels; two
    objectives: history, Pareto front and importances side by side."""
    history, importances = [(0, 3.0), (1, 2.0)], {"th_diff": 0.7}
    one = F.optimisation_figure(history, importances, None, "c")
    assert [ax.get_title() for ax in one.axes] == ["history", "parameter importances"]
    assert _width(one.axes[0]) > 2.0 * _width(one.axes[1])
    two = F.optimisation_figure(history, importances, [(1.0, 0.5), (2.0, 0.2)], "c")
    assert [ax.get_title() for ax in two.axes] == ["history", "Pareto front", "parameter importances"]
    assert _width(two.axes[0]) == pytest.approx(_width(two.axes[1])) == pytest.approx(_width(two.axes[2]))
    np.testing.assert_array_equal(two.axes[1].get_lines()[0].get_xdata(), [1.0, 2.0])


def test_optimisation_page_holds_the_train_heldout_table_under_the_panels():
    header = ["parameter set", "th_gyro", "th_norm", "th_diff", "mean_size", "train rmse [deg]",
              "held-out rmse [deg]"]
    rows = [[name, "0.2", "0.3", "0.85", "100", f"{k:.3f}", f"{k + 0.1:.3f}"]
            for k, name in enumerate(["optimised", "tab3", "tab4", "tab5", "tab6"])]
    fig = F.optimisation_figure([(0, 3.0)], {"th_diff": 0.7}, None, "c", table=(header, rows, [set()] * 5))
    (table,) = [t for ax in fig.axes for t in ax.tables]
    assert table[1, 0].get_text().get_text() == "optimised" and table[5, 6].get_text().get_text() == "4.100"
    assert F.table_overflow(fig) == []
    fig.draw_without_rendering()
    table_top = table.get_window_extent().y1 / fig.bbox.height
    panels_bottom = min(ax.get_position().y0 for ax in fig.axes if ax.get_title())
    assert table_top < panels_bottom - 0.05  # under the panels and their axis labels
    assert table.get_window_extent().height / fig.bbox.height > 0.2  # a band of the page, not a strip


def test_a_table_page_fills_the_page_above_its_caption():
    """Twelve rows (the variants page) reach down to the caption in a larger font than asked
    for; many rows keep the font that fits."""
    header = ["configuration", "switched on (tuned)", "train rmse [deg]", "held-out rmse [deg]"]
    rows = [[f"tuned + variant {k}", "none", "0.66 ± 0.81 (n=13)", "0.83 ± 1.17 (n=26)"] for k in range(12)]
    fig = F.table_page("t", header, rows, [set()] * 12, "caption", fontsize=7.5)
    table = fig.axes[0].tables[0]
    fig.draw_without_rendering()
    bottom = table.get_window_extent().y0 / fig.bbox.height
    assert bottom < 0.16  # the table's axes end at 0.14, the caption is below
    assert table[1, 0].get_text().get_fontsize() > 7.5 and F.table_overflow(fig) == []


BROAD_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "broad"


def test_broad_page_scores_every_trial_with_the_benchmark_metric():
    if not BROAD_DIR.is_dir():
        pytest.skip(f"BROAD trials not found at {BROAD_DIR} (the shared data lies beside the repository)")
    opt = E.OptimisedSet(FilterParams.preset("tab5").replace(name="optimised"), "tab5 as a stand-in")
    fig = PB.broad_page(BROAD_DIR, opt, trials_per_fold=16)
    table = fig.axes[0].tables[0]
    cells = {(r, c): cell.get_text().get_text() for (r, c), cell in table.get_celld().items()}
    header = [cells[0, c] for c in range(len({c for (_, c) in cells}))]
    n_rows = len({r for (r, _) in cells})
    rows = {cells[r, 0]: [cells[r, c] for c in range(len(header))] for r in range(1, n_rows)}
    assert header[:5] == ["filter", "02", "07", "30", "32"]
    assert {"thesis[tab4]", "thesis[tab6]", "thesis[optimised]", "gyro", "vqf", "fusion", "madgwick"} <= set(rows)
    # the benchmark's anchors for VQF (vqf 2.1.2 defaults): 1.31 / 1.43 / 2.25 / 7.65 deg
    assert [float(x) for x in rows["vqf"][1:5]] == pytest.approx([1.31, 1.43, 2.25, 7.65], abs=0.011)
    # the field-gated blend, every trial held out of its own tuning, beats tab6 and VQF in both groups
    blend, tab6, vqf = ([float(x) for x in rows[name][5:7]] for name in (PB.BLEND_ROW, "thesis[tab6]", "vqf"))
    assert blend[0] < min(tab6[0], vqf[0] * 1.2) and blend[1] < min(tab6[1], vqf[1]), (blend, tab6, vqf)
    assert F.table_overflow(fig) == []
    assert P.page_titles(logs=["a.csv"], broad=True)[-2:] == [P.BROAD_TITLE, "Log — a.csv"]
    # a set given to the report may have been tuned on these trials: the caption claims no
    # emulated-only tuning for it, only for the report's own study (its training seeds known)
    def words(page) -> str:  # the caption is wrapped where its line is full: the words, one space apart
        return " ".join(" ".join(t.get_text() for t in page.texts).split())

    assert "tuned on emulated logs" not in words(fig)
    own = E.OptimisedSet(opt.params, "a short study run by this report", train_seeds=(101,))
    assert "tuned on emulated logs, not on BROAD" in words(PB.broad_page(BROAD_DIR, own, trials_per_fold=16))


def test_table_cells_fit_and_overflow_is_detected():
    """Every cell of a table page fits its cell at ≥ 7 pt; a cell that cannot fit is found."""
    header = ["filter", "a long header\nin two lines", *[f"c{k}" for k in range(14)]]
    rows = [[f"row {r}", "unfilt. 5.0°,\nfilt. 0.5°", *["92±17"] * 14] for r in range(18)]
    bold = [{2}] * len(rows)
    fig = F.table_page("t", header, rows, bold, "caption", fontsize=9)
    table = fig.axes[0].tables[0]
    assert F.table_overflow(fig) == []
    sizes = {cell.get_text().get_fontsize() for cell in table.get_celld().values()}
    assert len(sizes) == 1 and F.MIN_TABLE_FONT <= sizes.pop() <= 9
    assert table[1, 2].get_text().get_fontweight() == "bold" and table[1, 3].get_text().get_fontweight() != "bold"
    # a 40-character cell in a column given 2 % of the width cannot fit, even at the minimum font
    widths = [0.2, 0.2, 0.02] + [0.56 / 13] * 13
    rows[0][2] = "x" * 40
    fig = F.table_page("t", header, rows, bold, "caption", col_widths=widths, fontsize=9)
    bad = F.table_overflow(fig)
    assert (1, 2) in [(r, c) for r, c, _ in bad]
    assert fig.axes[0].tables[0][1, 2].get_text().get_fontsize() == F.MIN_TABLE_FONT


def test_summary_cells_mean_sd_to_the_means_precision():
    assert PC.cell_mean_sd(np.array([80.0, 104.52])) == "92±17"
    assert PC.cell_mean_sd(np.array([1.3, 1.5])) == "1.4±0.1"
    assert PC.cell_mean_sd(np.array([0.12, 0.14])) == "0.13±0.01"
    assert PC.cell_mean_sd(np.array([0.5])) == "0.50" and PC.cell_mean_sd(np.array([])) == "n/a"


def test_summary_page_fits_with_every_column(monkeypatch):
    """The summary table with all 15 columns and its widest numbers fits at ≥ 7 pt, the
    headers are the short ones the caption spells out, the best per row is marked."""
    monkeypatch.setattr(PS, "peer_filters", lambda: ["vqf", "fusion", "madgwick"])

    class Ev:
        seeds = (1, 2, 3)
        train_seeds = (101,)
        optimised = FilterParams.preset("tab5").replace(name="optimised")

        def drifts(self, scen, name, which):
            # worst case: three-digit means with two-digit spreads; the reject column the best
            return np.array([1.1, 1.3]) if name == "reject" else np.array([48.0, 506.0, 95.0])

    fig = PS.summary_page(Ev())
    table = fig.axes[0].tables[0]
    assert F.table_overflow(fig) == []
    assert table[1, 0].get_text().get_fontsize() >= F.MIN_TABLE_FONT
    header = [table[0, c].get_text().get_text() for c in range(15)]
    assert header[2:] == ["gyro", "concept1", "reject", "dcm", "tab3", "tab4", "tab5", "tab6", "opt.\ntrain",
                          "opt.\nheld-out", "vqf", "fusion", "madgwick"]
    assert table[1, 4].get_text().get_text() == "1.2±0.1" and table[1, 4].get_text().get_fontweight() == "bold"
    assert table[1, 2].get_text().get_text() == "216±252"  # mean 216.3, sd 251.96
    caption = " ".join(t.get_text() for t in fig.texts).replace("\n", " ")
    assert "'tab3' = thesis tab3" in caption and "'opt. held-out' = optimised held-out" in caption


def test_summary_cells_leave_the_peers_for_their_scores(monkeypatch):
    """summary_cells computes every column but the peers' (which come from the forked
    scoring); the page made with them shows what the page computing everything shows."""
    monkeypatch.setattr(PS, "peer_filters", lambda: ["vqf", "fusion"])
    asked = []

    class Ev:
        seeds = (1, 2)
        train_seeds = (101,)
        optimised = FilterParams.preset("tab5").replace(name="optimised")

        def drifts(self, scen, name, which):
            asked.append(name)
            return np.array([len(scen) * 0.1, len(name) * 0.2 + (which == "optimised")])

    ticks = []
    cells = PS.summary_cells(Ev(), lambda: ticks.append(1))
    assert len(ticks) == len(P.SUMMARY_SCENARIOS) and not {"vqf", "fusion"} & set(asked)
    assert len(cells) == len(P.SUMMARY_SCENARIOS) * 10  # 4 baselines, 4 presets, optimised train and held-out
    asked.clear()
    with_cells = PS.summary_page(Ev(), cells)
    assert set(asked) == {"vqf", "fusion"}
    alone = PS.summary_page(Ev())
    table, other = with_cells.axes[0].tables[0], alone.axes[0].tables[0]
    assert {k: c.get_text().get_text() for k, c in table.get_celld().items()} == \
        {k: c.get_text().get_text() for k, c in other.get_celld().items()}


def test_a_study_stopped_by_ctrl_c_stops_the_report(monkeypatch):
    """The report's own short study stops cleanly on Ctrl-C (after its running trial) and
    returns; the report must not go on with a half-run study as its optimised set."""
    from yawtune import tuning

    monkeypatch.setattr(tuning, "suite_logs", lambda suite: ([], []))
    from types import SimpleNamespace

    # what optimise returns when its study was stopped (an OptimiseResult, read by attribute)
    monkeypatch.setattr(tuning, "optimise", lambda *a, **k: SimpleNamespace(interrupted=True, best=None, table=[]))
    with pytest.raises(KeyboardInterrupt):
        E.run_optimisation(study=None, params=None, seed=1, quick=True, heldout_seeds=(1, 2))


def test_a_long_caption_stays_on_the_page_and_under_its_table():
    """A caption of many lines (the BROAD page names every trial) pushes the table up rather
    than running into it, and its lines end inside the page."""
    header = ["filter", "02", "07"]
    rows = [[f"filter {k}", "1.00", "2.00"] for k in range(8)]
    caption = " ".join(["02 = 02_undisturbed_slow_rotation_B (undisturbed); 32 = 32_disturbed_attached_magnet_1cm "
                        "(magnetic disturbance);"] * 12)
    fig = F.table_page("t", header, rows, [set()] * 8, caption, fontsize=9)
    fig.draw_without_rendering()
    table = fig.axes[0].tables[0].get_window_extent()
    (text,) = [t for t in fig.texts if t.get_text().startswith("02 = ")]
    text = text.get_window_extent()
    assert text.y1 < table.y0 and text.x1 <= fig.bbox.width


def test_progress_never_goes_backwards():
    """A stage that guesses a lower fraction than the last one told is held there (the
    BROAD stage once told 0.78 after the optimisation page's 0.80); each stage's seconds
    are kept in the order run."""
    told = []
    stages = B.ReportProgress(lambda stage, frac: told.append((stage, frac)))
    for stage, frac in [("optimisation", 0.0), ("summary table", 0.25), ("summary table", 0.6),
                        ("optimisation page", 0.8), ("BROAD", 0.78), ("BROAD", 0.83), ("writing", 0.85)]:
        stages.step(stage, frac)
    stages.step(None, 1.0)
    fractions = [f for _, f in told]
    assert fractions == sorted(fractions) and fractions[4] == 0.8
    assert told[-2:] == [("writing", 0.85), ("writing", 1.0)]  # the end is told: the bar ends at 100 %
    assert list(stages.seconds) == ["optimisation", "summary table", "optimisation page", "BROAD", "writing"]
    assert stages.fraction == 1.0 and all(s >= 0.0 for s in stages.seconds.values())



def test_optimisation_page_says_the_verdicts_and_the_recommendation():
    """What optimise judged on unseen logs stands in the optimisation page's caption."""
    from yawtune.report.evaluation import OptimisedSet
    from yawtune.report.pages.optimisation import optimisation_page

    held = "held-out rmse: tuned 2.44 ± 1.1 vs best preset tab5 3.31 ± 2.0 (n = 30 logs): use the tuned set"
    cv = "cross-validated rmse: tuned 4.1 ± 1.2 vs best preset tab6 5 ± 1.9 (n = 4 logs): use tab6, the tuned " \
         "set does not beat it"
    rec = "recommended: the thesis preset tab6, not the tuned set, which does not beat it on the cross-validated logs"
    opt = OptimisedSet(FilterParams.preset("tab4").replace(name="optimised"), "study 's'", [(0, 3.0), (1, 2.0)],
                       importances={"th_diff": 1.0}, train_value=2.0, verdicts=(held, cv), recommendation=rec)
    fig = optimisation_page(opt, None)
    caption = " ".join(t.get_text() for t in fig.texts).replace("\n", " ")
    for line in (held, cv, rec):
        assert (line[0].upper() + line[1:]) in caption, line
    assert F.table_overflow(fig) == []
    # a study judged on its training logs only says nothing it did not measure
    plain = optimisation_page(OptimisedSet(opt.params, "study 's'", [(0, 3.0)], train_value=3.0), None)
    assert "vs best preset" not in " ".join(t.get_text() for t in plain.texts)


def test_figure_pages_of_a_subset_are_those_pages_of_the_whole():
    """figure_pages(only=…) builds just those pages (the report splits them between two
    processes), each as the whole list has it: title and caption."""
    from yawtune.report.pages.thesis_figures import figure_pages

    ev = E.Evaluation((1,), None)
    whole = figure_pages(ev, 1)
    some = figure_pages(ev, 1, only=[0, 7, len(whole) - 1])
    assert [f.get_suptitle() for f in some] == [whole[k].get_suptitle() for k in (0, 7, len(whole) - 1)]
    for k, f in zip((0, 7, len(whole) - 1), some, strict=True):
        assert [t.get_text() for t in f.texts] == [t.get_text() for t in whole[k].texts]
    assert len(whole) == 17 and figure_pages(ev, 1, only=[]) == []
