"""Regenerate the emulated logs shipped in ``logs/`` (one per scenario, short durations).

    python -m yawtune.emulator.regenerate [DIR]     # default: logs/ of the repository

is the same as ``yawtune emulate --all logs --seed 1`` (seed 1, German dialect, each
scenario's short duration). ``tests/test_emulator_logs.py`` regenerates them into a
temporary directory and fails if the shipped files differ by a byte.
"""

from __future__ import annotations

import sys
from pathlib import Path

from .engine import write_all

LOGS_SEED = 1
LOGS_DIALECT = "de"
REPO_LOGS = Path(__file__).resolve().parents[2] / "logs"


def regenerate(directory: str | Path = REPO_LOGS) -> list[Path]:
    """Write every scenario's short log (CSV + JSON sidecar) into ``directory``."""
    return write_all(directory, seed=LOGS_SEED, dialect=LOGS_DIALECT, short=True)


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if argv and (argv[0].startswith("-") or len(argv) > 1):  # `--help` is not a directory to fill
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        sys.exit(0 if argv[0] in ("-h", "--help") else 2)
    directory = Path(argv[0]) if argv else REPO_LOGS
    paths = regenerate(directory)
    from ..io.i8quatplay import sidecar_path

    size = sum(p.stat().st_size + sidecar_path(p).stat().st_size for p in paths)
    print(f"wrote {len(paths)} logs to {directory} ({size / 1e6:.1f} MB)")


if __name__ == "__main__":
    main()
