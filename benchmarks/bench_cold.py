"""The first run against the second: numba's compile time per command (docs/performance.md).

    python benchmarks/bench_cold.py [--rounds 3] [--only replay,optimise,report]

Three commands, each a fresh process of ``python -m yawtune`` run in a temporary directory:
``replay logs/static_magnet.csv``; ``optimise logs/static_magnet.csv --trials 20`` (a fresh
SQLite storage in the temporary directory); ``report --quick``. A round runs each command
cold (``NUMBA_CACHE_DIR`` a new, empty directory, so every kernel is compiled or loaded
from the ahead-of-time module) and then warm (the same directory again, now filled), so
that both runs of a pair see the same load on the shared machine. Printed per run: wall
seconds and the load average before it; per command the median and range (min…max) of
cold and of warm, and of the rounds' own ratios cold / warm (the line ``ratio cold / warm``).
Not a test: it prints numbers.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LOG = REPO / "logs" / "static_magnet.csv"

COMMANDS = {
    "replay": ["replay", str(LOG)],
    "optimise": ["optimise", str(LOG), "--trials", "20", "--storage", "study.db", "--out", "best.toml"],
    "report": ["report", "--quick", "--out", "r.pdf"],
}


def _once(args: list[str], cache: Path) -> float:
    env = dict(os.environ)
    env["NUMBA_CACHE_DIR"] = str(cache)
    # this checkout's package first: each run starts in its temporary directory
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), *filter(None, [env.get("PYTHONPATH")])])
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = subprocess.run([sys.executable, "-m", "yawtune", *args], capture_output=True, text=True, env=env,
                             check=False, cwd=tmp)
        wall = time.perf_counter() - t0
    if res.returncode != 0:
        sys.exit(f"yawtune {args[0]} failed: {res.stderr.strip().splitlines()[-3:]}")
    return wall


def _spread(xs: list[float], unit: str = " s") -> str:
    return f"{statistics.median(xs):.2f}{unit} ({min(xs):.2f}…{max(xs):.2f})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3, help="cold + warm pairs per command (median of these)")
    ap.add_argument("--only", default=",".join(COMMANDS), help="comma-separated subset of " + ", ".join(COMMANDS))
    a = ap.parse_args()
    names = [n.strip() for n in a.only.split(",") if n.strip()]
    unknown = [n for n in names if n not in COMMANDS]
    if unknown:
        sys.exit(f"--only: unknown command(s) {', '.join(unknown)}; choose from {', '.join(COMMANDS)}")
    times = {n: ([], []) for n in names}
    with tempfile.TemporaryDirectory(prefix="bench-cold-") as root:
        for k in range(a.rounds):
            for name in names:
                cache = Path(root) / f"{name}-{k}"
                load = os.getloadavg()[0]
                cold = _once(COMMANDS[name], cache)
                warm = _once(COMMANDS[name], cache)
                times[name][0].append(cold)
                times[name][1].append(warm)
                print(f"  round {k + 1} {name:8s} load {load:.2f}: cold {cold:.2f} s, warm {warm:.2f} s, "
                      f"ratio {cold / warm:.2f}", flush=True)
    for name, (cold, warm) in times.items():
        ratios = [c / w for c, w in zip(cold, warm, strict=True)]
        print(f"{name}: yawtune {' '.join(COMMANDS[name])}")
        print(f"  cold {_spread(cold)}, warm {_spread(warm)}; n={len(cold)}")
        print(f"  ratio cold / warm: {_spread(ratios, 'x')}")


if __name__ == "__main__":
    main()
