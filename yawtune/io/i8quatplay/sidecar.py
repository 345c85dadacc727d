"""The JSON sidecar ``<name>.yawtune.json`` beside a CSV (formerly ``<name>.json``, still
read): calibration, firmware parameters, scenario data."""

from __future__ import annotations

import json
from pathlib import Path


from ...errors import YawtuneError
from ...fileio import old_sidecar_path, sidecar_path


# -- sidecar -----------------------------------------------------------------------------
def read_sidecar(path: str | Path) -> dict:
    """Calibration, firmware parameters and scenario data from ``<name>.yawtune.json``,
    else from the old ``<name>.json`` when that one is a yawtune sidecar (any other file
    of that name is the user's, and not read)."""
    p = sidecar_path(path)
    if not p.exists():
        old = old_sidecar_path(path)
        return _sidecar_data(old) if old != Path(path) and old.is_file() and is_own_sidecar(old) else {}
    return _sidecar_data(p)


def _sidecar_data(p: Path) -> dict:
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise YawtuneError(f"{p}: the sidecar is not valid JSON ({exc}); fix or remove it") from None
    except OSError as exc:
        raise YawtuneError(f"{p}: cannot read the sidecar ({exc.strerror or exc})") from None
    if not isinstance(data, dict) or data.get("format") != "yawtune-sidecar":
        return {}
    return {k: v for k, v in data.items() if k != "format"}


#: suffixes of binary formats (Parquet, HDF5 as BROAD's, spreadsheets, NumPy, PX4's ULog): a
#: CSV written under one is a file that neither yawtune (which reads a .h5 as BROAD) nor
#: the format's own tools read as the user expects
BINARY_SUFFIXES = (".parquet", ".pq", ".feather", ".arrow", ".hdf5", ".h5", ".xlsx", ".xls", ".npz", ".npy",
                   ".mat", ".ulg")


def check_log_output(path: str | Path, *, param: str | None = None) -> Path:
    """Refuse, before the work, a CSV name with the suffix of a binary format, one whose
    sidecar would be the same file (a link) or that cannot be written (see :func:`yawtune.fileio.check_writable`)."""
    from ...fileio import check_not_input, check_writable

    path = Path(path)
    if path.suffix.lower() in BINARY_SUFFIXES:  # the file would be CSV text under a binary format's name
        message = (f"a {path.suffix} file name promises another format; the log is written as an I8QuatPlay CSV "
                   "(text): give a .csv file name")
        raise (YawtuneError(message, param=param, value=path) if param else YawtuneError(f"{path}: {message}"))
    sp = sidecar_path(path)
    try:
        check_not_input(sp, [path])
    except YawtuneError:
        message = f"the CSV and its sidecar {sp} would be one file; give another name"
        raise (YawtuneError(message, param=param, value=path) if param else
               YawtuneError(f"{path}: {message}")) from None
    check_writable(path, param=param)
    check_writable(sp, param=None)  # the sidecar, a FIFO or a device node too, is never replaced
    return path




def is_own_sidecar(p: Path) -> bool:
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and data.get("format") == "yawtune-sidecar"
