"""A log manifest: one TOML file listing many flights for tuning.

Each ``[[log]]`` table names one log and what is known about it::

    # flights.toml
    [[log]]
    path = "flights/2014-05-02_hall.csv"   # relative to the manifest's folder
    split = "train"                        # train | held-out (default train)
    clean = [[0, 120], [200, 300]]         # s, windows known to be undisturbed (or "0:120,200:300")
    checkpoints = [[245, 0]]               # [t s, heading change deg] (or ["245:0"])
    calibration = "cal/minimu.toml"        # a calibration TOML (`yawtune calibrate`)
    label = "hall"                         # optional, default: the file's stem

    [[log]]
    path = "broad/02_undisturbed_slow_rotation_B.hdf5"
    split = "held-out"

Every problem is one :class:`~yawtune.errors.YawtuneError` line that names the entry,
e.g. ``flights.toml: log 3 (b.csv): split 'test': choose train or held-out``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .calibration import Calibration
from .errors import YawtuneError, read_toml
from .fileio import same_bytes, same_file
from .records import finite_or_none

SPLITS = ("train", "held-out")
_KEYS = ("path", "split", "clean", "checkpoints", "calibration", "label")


@dataclass(frozen=True)
class ManifestEntry:
    """One log of a manifest.

    index        1-based position in the manifest (for messages)
    path         the log file (resolved against the manifest's folder)
    split        'train' or 'held-out'
    label        a name for tables (unique within the manifest)
    clean        [(start s, end s)] windows known to be undisturbed
    checkpoints  [(t s, heading change deg)], sorted by time
    calibration  the calibration file, or None (the log's own, else none)
    """

    index: int
    path: Path
    split: str
    label: str
    clean: list[tuple[float, float]] = field(default_factory=list)
    checkpoints: list[tuple[float, float]] = field(default_factory=list)
    calibration: Path | None = None

    def load(self):
        """The log (:class:`yawtune.log.Log`)."""
        from .io import load_log

        return load_log(self.path)

    def load_calibration(self) -> Calibration | None:
        return Calibration.from_toml(self.calibration) if self.calibration is not None else None


@dataclass(frozen=True)
class Manifest:
    path: Path
    entries: list[ManifestEntry]

    @property
    def train(self) -> list[ManifestEntry]:
        return [e for e in self.entries if e.split == "train"]

    @property
    def held_out(self) -> list[ManifestEntry]:
        return [e for e in self.entries if e.split == "held-out"]


def _number(v) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    return finite_or_none(float(v))


def _pairs(value, what: str, example: str) -> list[tuple[float, float]]:
    """[[a, b], …] or "a:b,c:d" → [(a, b)]; ``what`` names the key in messages."""
    if isinstance(value, str):
        from .scoring import parse_checkpoints, parse_windows

        try:
            return parse_windows(value) if what == "clean" else parse_checkpoints([value])
        except YawtuneError as exc:
            if "write" in exc.message:  # not a pair: say how the manifest writes one
                raise YawtuneError(f"{what} {value!r}: write it as {example}") from None
            reason = YawtuneError(exc.message, param=exc.param, also=exc.also).render(lambda name: name)
            raise YawtuneError(f"{what} {value!r}: {reason}") from None
    if not isinstance(value, list):
        raise YawtuneError(f"{what} must be a list of pairs, e.g. {example}")
    out = []
    for item in value:
        if isinstance(item, str):
            out.extend(_pairs(item, what, example))
            continue
        nums = [_number(x) for x in item] if isinstance(item, list) else []
        if len(nums) != 2 or None in nums:
            raise YawtuneError(f"{what} entry {item!r}: a pair of two finite numbers, e.g. {example}")
        out.append((nums[0], nums[1]))
    return out


def _checkpoints(pairs) -> list[tuple[float, float]]:
    """A log's checkpoints, checked as ``--checkpoint`` checks them (within ±3600°, one per time)."""
    from .scoring import check_checkpoints

    try:
        return check_checkpoints(pairs)
    except YawtuneError as exc:
        raise YawtuneError(exc.render(lambda name: name)) from None


def _entry(raw, index: int, base: Path) -> ManifestEntry:
    if not isinstance(raw, dict):
        raise YawtuneError("is not a table; write each log as a [[log]] table")
    path = raw.get("path")
    if not isinstance(path, str) or not path.strip():
        raise YawtuneError("needs path = \"FILE\" (the log file, relative to the manifest)")
    unknown = sorted(set(raw) - set(_KEYS))
    if unknown:
        raise YawtuneError(f"unknown key {unknown[0]!r}; the keys are {', '.join(_KEYS)}")
    file = (base / path).resolve() if not Path(path).is_absolute() else Path(path)
    if not file.is_file():
        raise YawtuneError(f"no such log file {file}" if not file.exists() else f"{file} is not a file")
    split = raw.get("split", "train")
    if split not in SPLITS:
        raise YawtuneError(f"split {split!r}: choose train or held-out")
    clean = _pairs(raw.get("clean", []), "clean", "[[0, 120], [200, 300]] or \"0:120,200:300\"")
    for a, b in clean:
        if not b > a:
            raise YawtuneError(f"clean window [{a:g}, {b:g}]: the end must be after the start")
    checkpoints = _checkpoints(_pairs(raw.get("checkpoints", []), "checkpoints", "[[245, 0]] or [\"245:0\"]"))
    cal = raw.get("calibration")
    cal_path = None
    if cal is not None:
        if not isinstance(cal, str) or not cal.strip():
            raise YawtuneError("calibration must be a file name (a calibration TOML)")
        cal_path = (base / cal).resolve() if not Path(cal).is_absolute() else Path(cal)
        Calibration.from_toml(cal_path)  # read now, so a bad file is named with its entry
    label = raw.get("label", file.stem)
    if not isinstance(label, str) or not label.strip():
        raise YawtuneError("label must be a non-empty string")
    return ManifestEntry(index, file, split, label, clean, checkpoints, cal_path)


def read_manifest(path: str | Path) -> Manifest:
    """Read and check a log manifest; the first problem is a one-line YawtuneError."""
    path = Path(path)
    data = read_toml(path, "manifest")
    unknown = sorted(set(data) - {"log"})
    if unknown:
        raise YawtuneError(f"{path}: unknown table {unknown[0]!r}; a manifest holds [[log]] tables only")
    raws = data.get("log", [])
    if not isinstance(raws, list) or not raws:
        raise YawtuneError(f"{path}: no logs; list each one as a [[log]] table with path = \"FILE\"")
    entries: list[ManifestEntry] = []
    for k, raw in enumerate(raws, start=1):
        name = raw.get("path") if isinstance(raw, dict) and isinstance(raw.get("path"), str) else None
        where = f"{path}: log {k}" + (f" ({name})" if name else "")
        try:
            e = _entry(raw, k, path.parent)
        except YawtuneError as exc:
            raise YawtuneError(f"{where}: {exc}") from None
        for other in entries:
            if same_file(other.path, e.path):  # a symlink or a hard link to it too
                raise YawtuneError(f"{where}: the same file as log {other.index}")
            if other.label == e.label:
                raise YawtuneError(f"{where}: label {e.label!r} is already log {other.index}'s; give a label = …")
            if same_bytes(other.path, e.path):  # a copy would count twice as well
                raise YawtuneError(f"{where}: a copy of log {other.index} ({other.path}): the same bytes; list "
                                   "each log once")
        entries.append(e)
    if not any(e.split == "train" for e in entries):
        raise YawtuneError(f"{path}: every log is held-out; mark at least one with split = \"train\"")
    return Manifest(path, entries)
