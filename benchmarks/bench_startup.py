"""Start-up: what a person waits for before a command does its work.

    python benchmarks/bench_startup.py [--runs 9]

Each figure is the wall time of a fresh process, started the way a shell starts it (the
installed ``yawtune`` script beside this interpreter), output to /dev/null:

- ``import typer``: ``python -c "import typer"``, the floor of any typer program;
- ``import typer, pydantic``: the floor of a typer program that parses an option. Typer
  (0.29) validates every option value, even the flags of a TAB, with a pydantic
  ``TypeAdapter``, so completion and every command pay for pydantic; ``--help`` does not;
- ``yawtune --help``, ``yawtune params``, ``yawtune scenarios``;
- completion: one TAB, the program run with ``_YAWTUNE_COMPLETE=complete_bash`` (what the
  script ``yawtune --install-completion bash`` installs does on every TAB);
- a warm replay of a shipped log (``logs/static_magnet.csv``, 26 500 samples; the numba
  cache is filled by a warm-up run first).

The commands run round-robin, ``--runs`` rounds, so a change of machine load hits them
alike; each figure is the median with the spread (min…max). The ratio line divides the
medians; a ratio per round is given too (its min…max).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LOG = REPO / "logs" / "static_magnet.csv"


def _yawtune() -> list[str]:
    script = Path(sys.executable).parent / "yawtune"
    return [str(script)] if script.is_file() else [sys.executable, "-m", "yawtune"]


def _cases() -> dict[str, tuple[list[str], dict[str, str]]]:
    y = _yawtune()
    tab = {"_YAWTUNE_COMPLETE": "complete_bash", "COMP_WORDS": "yawtune rep", "COMP_CWORD": "1"}
    return {
        "import typer": ([sys.executable, "-c", "import typer"], {}),
        "import typer, pydantic": ([sys.executable, "-c", "import typer, pydantic; pydantic.TypeAdapter(bool)"], {}),
        "yawtune --help": ([*y, "--help"], {}),
        "completion (one TAB)": (y, tab),
        "yawtune params": ([*y, "params"], {}),
        "yawtune scenarios": ([*y, "scenarios"], {}),
        f"replay {LOG.relative_to(REPO)} (warm)": ([*y, "replay", str(LOG)], {}),
    }


def _run(argv: list[str], env: dict[str, str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, cwd=REPO, env={**os.environ, "COLUMNS": "80", **env}, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=9, help="rounds (at least 7)")
    args = ap.parse_args()
    cases = _cases()
    for argv, env in cases.values():  # warm-up: the numba cache, the OS's file cache
        _run(argv, env)
    times: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(max(7, args.runs)):
        for name, (argv, env) in cases.items():
            times[name].append(_run(argv, env))
    print(f"{len(times['import typer'])} rounds, load average {os.getloadavg()[0]:.2f} "
          f"(start-up time, median (min…max))")
    for name, ts in times.items():
        print(f"  {name:34s} {statistics.median(ts) * 1e3:7.0f} ms ({min(ts) * 1e3:.0f}…{max(ts) * 1e3:.0f})")
    for name, label, floor, target in (
            ("yawtune --help", "yawtune --help", "import typer", " target ≤ 3x;"),
            ("completion (one TAB)", "completion", "import typer", ""),
            ("completion (one TAB)", "completion", "import typer, pydantic", "")):
        per_round = [a / b for a, b in zip(times[name], times[floor], strict=True)]
        ratio = statistics.median(times[name]) / statistics.median(times[floor])
        print(f"ratio {label} / {floor}: {ratio:.1f}x ({target} per round "
              f"{min(per_round):.1f}…{max(per_round):.1f}x)")


if __name__ == "__main__":
    main()
