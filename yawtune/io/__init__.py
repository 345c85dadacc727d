"""Importers and exporters: I8QuatPlay CSV, BROAD HDF5, replay output."""

from __future__ import annotations

from pathlib import Path

from ..log import Log


def load_log(path: str | Path, *, mapping=None, rate: float | None = None, fix_gaps: bool = False) -> Log:
    """Read any supported log file into a :class:`~yawtune.log.Log`.

    ``.hdf5``/``.h5`` are read as BROAD benchmark trials; everything else as an
    I8QuatPlay CSV export (see :func:`yawtune.io.i8quatplay.read_i8quatplay`).
    """
    p = Path(path)
    if p.suffix.lower() in (".hdf5", ".h5"):
        from ..errors import YawtuneError
        from .broad import read_broad

        # an HDF5 trial carries its own names, units and rate: an option meant for a CSV
        # would otherwise be ignored without a word
        for given, option in ((mapping, "--mapping"), (rate, "--rate"), (fix_gaps, "--fix-gaps")):
            if given:
                raise YawtuneError(f"{p}: {option} is for CSV exports; a BROAD .hdf5 file needs none")

        return read_broad(p)
    from .i8quatplay import read_i8quatplay

    return read_i8quatplay(p, mapping=mapping, rate=rate, fix_gaps=fix_gaps)
