"""Long logs: time and memory of a 1 M-row replay against ``pandas.read_csv`` of the file.

    python benchmarks/bench_import.py [--runs 7] [--rows 1000000] [--dir DIR]

Data: an emulated export of ``--rows`` rows at 100 Hz (1 M rows = 2.8 h; the thesis's
``static_magnet`` scenario, 21 columns, emulated for 3 × 3600 s with seeds 1–3 and
joined), written once per dialect by the project's writer: ``de`` (``;`` and a decimal
comma) and ``en`` (``,`` and a point), each about 145 MB, with its sidecar. The files are
kept in ``--dir`` (default: the system's temporary directory) for the next run.

Each figure comes from a fresh Python process: it imports what it needs, warms up on a
shipped log (numba loads the kernels from its cache; pandas' parser is warmed the same
way), resets its peak RSS (``/proc/self/clear_refs``), then times

- replay: ``replay(load_log(FILE), keep_outputs=False)``, the default four filters and
  their scores, what ``yawtune replay FILE`` does after start-up;
- read_csv: ``pandas.read_csv(FILE, sep=…, decimal=…)`` alone, nothing else.

Peak RSS growth is VmHWM after the work minus VmRSS before it, per row. The processes
run round-robin (replay, read_csv, per dialect), ``--runs`` rounds; each figure is the
median with its spread (min…max). The ratio line divides the medians of each dialect and
gives the larger of the two.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "logs" / "static_magnet.csv"

# runs in the child process: prints one JSON line {seconds, hwm_growth, rows}
_CHILD = r"""
import json, sys, time
kind, path, dialect = sys.argv[1:4]
sys.path.insert(0, sys.argv[4])

def status(key):
    with open("/proc/self/status") as fh:
        return next(int(line.split()[1]) * 1024 for line in fh if line.startswith(key + ":"))

if kind == "replay":
    from yawtune import load_log, replay
    replay(load_log(sys.argv[5]), keep_outputs=False)
    work = lambda: len(replay(load_log(path), keep_outputs=False).log)
else:
    import pandas as pd
    sep, dec = (";", ",") if dialect == "de" else (",", ".")
    pd.read_csv(sys.argv[5], sep=";", decimal=",")  # the shipped logs are German exports
    work = lambda: len(pd.read_csv(path, sep=sep, decimal=dec))
import gc
gc.collect()
with open("/proc/self/clear_refs", "w") as fh:
    fh.write("5")  # VmHWM := VmRSS
before = status("VmRSS")
t0 = time.perf_counter()
rows = work()
seconds = time.perf_counter() - t0
print(json.dumps({"seconds": seconds, "hwm_growth": status("VmHWM") - before, "rows": rows}))
"""


def make_exports(directory: Path, rows: int) -> dict[str, Path]:
    """The two exports (made once, then kept): {dialect: path}."""
    paths = {d: directory / f"yawtune_bench_{rows}_{d}.csv" for d in ("de", "en")}
    if all(p.is_file() for p in paths.values()):
        return paths
    sys.path.insert(0, str(REPO))
    import numpy as np
    import pandas as pd

    from yawtune.emulator import emulate
    from yawtune.io.i8quatplay import write_i8quatplay
    from yawtune.log import Log

    parts, seed = [], 1
    while sum(len(p) for p in parts) < rows:
        parts.append(emulate("static_magnet", seed=seed, duration=3600.0))
        seed += 1
    frame = pd.concat([p.data for p in parts], ignore_index=True).iloc[:rows].copy()
    frame["t"] = np.arange(rows) / 100.0  # one continuous 100 Hz time line
    log = Log(frame, source="bench_import", meta=parts[0].meta)
    for dialect, path in paths.items():
        write_i8quatplay(log, path, dialect)
    return paths


def _child(kind: str, path: Path, dialect: str) -> dict:
    proc = subprocess.run([sys.executable, "-c", _CHILD, kind, str(path), dialect, str(REPO), str(SHIPPED)],
                          capture_output=True, text=True, cwd=REPO)
    if proc.returncode:
        raise SystemExit(f"the {kind} process failed:\n{proc.stderr}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _fmt(values: list[float], scale: float, unit: str, digits: int = 2) -> str:
    med = statistics.median(values)
    return f"{med * scale:.{digits}f} {unit} ({min(values) * scale:.{digits}f}…{max(values) * scale:.{digits}f})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7, help="rounds (at least 7)")
    ap.add_argument("--rows", type=int, default=1_000_000)
    ap.add_argument("--dir", type=Path, default=Path(tempfile.gettempdir()))
    args = ap.parse_args()
    paths = make_exports(args.dir, args.rows)
    results: dict[tuple[str, str], list[dict]] = {(k, d): [] for d in paths for k in ("replay", "read_csv")}
    for _ in range(max(7, args.runs)):
        for (kind, dialect), runs in results.items():
            runs.append(_child(kind, paths[dialect], dialect))
    n = args.rows
    print(f"{n} rows, {len(results['replay', 'de'])} rounds of fresh processes, load average "
          f"{os.getloadavg()[0]:.2f}; median (min…max)")
    ratios, per_row = [], []
    for dialect, path in paths.items():
        rep, csv = results["replay", dialect], results["read_csv", dialect]
        assert all(r["rows"] == n for r in rep + csv), "a process read another number of rows"
        size = path.stat().st_size / 1e6
        print(f"  {dialect} ({size:.0f} MB): replay {_fmt([r['seconds'] for r in rep], 1, 's')}, "
              f"read_csv {_fmt([r['seconds'] for r in csv], 1, 's')}")
        print(f"       peak RSS growth: replay {_fmt([r['hwm_growth'] / n for r in rep], 1, 'B/row', 0)}, "
              f"read_csv {_fmt([r['hwm_growth'] / n for r in csv], 1, 'B/row', 0)}")
        ratio = statistics.median(r["seconds"] for r in rep) / statistics.median(r["seconds"] for r in csv)
        per_round = [a["seconds"] / b["seconds"] for a, b in zip(rep, csv, strict=True)]
        print(f"       replay / read_csv {ratio:.2f}x (per round {min(per_round):.2f}…{max(per_round):.2f}x)")
        ratios.append(ratio)
        per_row.append(statistics.median(r["hwm_growth"] / n for r in rep))
    print(f"ratio replay 1M rows / read_csv: {max(ratios):.1f}x (the larger dialect; target ≤ 2x)")
    print(f"peak RSS per row: {max(per_row):.0f} B (replay's growth, the larger dialect; target ≤ 300 B)")


if __name__ == "__main__":
    main()
