"""Progress of the long stages (yawtune.tuning.progress): a bar on a terminal, plain lines
every few seconds without one."""

from __future__ import annotations

import io
import re
import time

from rich.console import Console

from yawtune.tuning import progress
from yawtune.tuning.progress import Reporter, stage


def _console(terminal: bool) -> Console:
    return Console(file=io.StringIO(), force_terminal=terminal, width=80, color_system=None if not terminal else "auto")


def test_without_a_terminal_a_stage_writes_a_line_every_few_seconds_and_a_last_one():
    con = _console(False)
    with stage(Reporter(con, every=0.05, first=0.02), "emulating the suite", 6) as bar:
        for _ in range(6):
            time.sleep(0.03)
            bar.advance()
    lines = con.file.getvalue().splitlines()
    assert len(lines) >= 3, lines  # several while it runs, not only the last one
    assert all(line.startswith("emulating the suite: ") for line in lines)
    assert re.fullmatch(r"emulating the suite: [1-5]/6 \(\d+ %\), \d+\.\d s", lines[0]), lines[0]
    assert re.fullmatch(r"emulating the suite: 6/6 in \d+\.\d s", lines[-1]), lines[-1]
    counts = [int(re.search(r": (\d)/6", line).group(1)) for line in lines]
    assert counts == sorted(counts)


def test_a_quick_stage_stays_silent_and_none_reports_nothing():
    con = _console(False)
    with stage(Reporter(con, every=5, first=1), "preparing logs", 3) as bar:
        bar.advance(3)
    assert con.file.getvalue() == ""
    with stage(None, "anything", 2) as bar:  # the library's default: no reporter
        bar.advance(2)
    assert bar.completed == 2


def test_a_stage_of_unknown_length_says_how_long_it_took():
    con = _console(False)
    with stage(Reporter(con, first=0.0), "compiling the filter"):
        time.sleep(0.01)
    assert re.fullmatch(r"compiling the filter: done in \d+\.\d s\n", con.file.getvalue())


def test_on_a_terminal_a_stage_is_a_rich_bar_not_plain_lines():
    con = _console(True)
    with stage(Reporter(con, every=0, first=0), "optimise", 4, keep=True, describe=lambda: "best rmse 1 deg") as b:
        b.advance(4)
    text = con.file.getvalue()
    assert "optimise" in text and "4/4" in text and "best rmse 1 deg" in text
    assert "optimise: " not in text  # the plain-line form is for logs only


def test_optimise_reports_every_stage_on_stderr_without_a_terminal(run, monkeypatch, tmp_path):
    monkeypatch.setattr(progress, "FIRST", 0.0)
    monkeypatch.setattr(progress, "EVERY", 0.0)
    code, out, err = run("optimise", "--suite", "thesis", "--scenario", "static", "--scenario", "rotations",
                         "--duration", "20", "--trials", "12", "--storage", f"journal:{tmp_path / 's.log'}",
                         "--study", "p", "--out", tmp_path / "p.toml")
    assert code == 0, err
    lines = err.splitlines()
    for label in ("emulating the suite", "compiling the filter", "optimise", "scoring the best set and the presets"):
        assert any(line.startswith(label + ": ") for line in lines), (label, err)
    trials = [line for line in lines if line.startswith("optimise: ")]
    assert len(trials) >= 12 and trials[-1].startswith("optimise: 12/12 in ")
    assert "best rmse" in trials[-1]
    code, out, err = run("optimise", "--suite", "thesis", "--scenario", "static", "--duration", "20",
                         "--trials", "3", "--storage", f"journal:{tmp_path / 's.log'}", "--study", "q",
                         "--out", tmp_path / "q.toml", "--no-progress")
    assert code == 0 and err == "", err
