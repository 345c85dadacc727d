"""Sensor calibration: gyro bias, magnetometer hard iron (min/max) and soft iron.

**Erratum (thesis Glg. 14):** the thesis prints ``Bias = (Max − Min)/2``, which is the
half-range of an axis (a scale), not its offset. The hard-iron offset is
``(Max + Min)/2``; yawtune uses that form.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import YawtuneError, read_toml
from .records import Record

BIAS_SAMPLES = 2000  # firmware: gyro bias from 2000 samples at rest (§2.5.2)

# Still segments: where the gyro bias can be measured. A window of STILL_SECONDS is still
# when every gyro axis spreads (std) less than STILL_GYRO_STD and, where the field is
# known, every field axis less than STILL_MAG_STD (a turn at a constant rate has a quiet
# gyro but a turning field). Measured on the emulated logs/ (MinIMU-9 noise model): at
# rest the gyro spreads 0.24–0.28 °/s per 2 s window, 0.6–1.0 °/s with the motors on,
# 2.7–27 °/s while rotated by hand; the field 0.003–0.005 G at rest, 0.007–0.09 G turning.
STILL_SECONDS = 2.0
STILL_GYRO_STD = 1.0   # deg/s
STILL_MAG_STD = 0.01   # G
STILL_EDGE_SECONDS = 0.25  # trimmed off both ends of a segment: a turn starts inside a still window


@dataclass(frozen=True)
class StillSegments:
    """Where a log is still (see ``STILL_*``).

    mask      (n,) bool, the still samples (segment edges trimmed)
    segments  [(first, last)] sample ranges of the still segments (≥ STILL_SECONDS each)
    rate      Hz, for messages
    """

    mask: np.ndarray
    segments: list[tuple[int, int]]
    rate: float

    @property
    def seconds(self) -> float:
        return float(self.mask.sum()) / self.rate if self.rate > 0 else 0.0

    def describe(self) -> str:
        return f"{len(self.segments)} still segment(s), {self.seconds:.1f} s"


def _rolling_std(x: np.ndarray, w: int) -> np.ndarray:
    """(n − w + 1, k) std over each window of ``w`` rows of ``x`` (n, k)."""
    x = x - x.mean(axis=0)  # cancellation in the sums of squares stays small
    z = np.zeros((1, x.shape[1]))
    c = np.cumsum(np.r_[z, x], axis=0)
    c2 = np.cumsum(np.r_[z, x * x], axis=0)
    mean = (c[w:] - c[:-w]) / w
    return np.sqrt(np.maximum((c2[w:] - c2[:-w]) / w - mean * mean, 0.0))


def still_segments(gyro: np.ndarray, rate: float, mag: np.ndarray | None = None) -> StillSegments:
    """The still segments of ``gyro`` (n, 3) deg/s sampled at ``rate`` Hz, checked with the
    field ``mag`` (n, 3) G too when given. A log shorter than STILL_SECONDS has none."""
    gyro = np.asarray(gyro, dtype=np.float64).reshape(-1, 3)
    n = len(gyro)
    mask = np.zeros(n, dtype=bool)
    if not (rate > 0 and np.isfinite(rate)):
        return StillSegments(mask, [], float("nan"))
    w = max(2, int(np.ceil(STILL_SECONDS * rate)))
    if n < w:
        return StillSegments(mask, [], rate)
    ok = _rolling_std(gyro, w).max(axis=1) < STILL_GYRO_STD
    if mag is not None:
        ok &= _rolling_std(np.asarray(mag, dtype=np.float64).reshape(-1, 3), w).max(axis=1) < STILL_MAG_STD
    # every sample of a still window is still: a running count of the windows covering it
    cover = np.cumsum(np.r_[ok.astype(np.int64), np.zeros(w - 1, dtype=np.int64)])
    cover[w:] -= np.cumsum(ok.astype(np.int64))[: n - w]
    covered = cover[:n] > 0
    edges = np.diff(np.r_[0, covered.astype(np.int8), 0])
    trim = int(STILL_EDGE_SECONDS * rate)
    segments = []
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1, strict=True):
        lo, hi = a + (trim if a > 0 else 0), b - (trim if b < n - 1 else 0)  # the log's own ends are no turn
        if hi >= lo:
            mask[lo:hi + 1] = True
            segments.append((int(lo), int(hi)))
    return StillSegments(mask, segments, rate)


def start_is_still(gyro: np.ndarray, rate: float, mag: np.ndarray | None = None,
                   samples: int = BIAS_SAMPLES) -> bool | None:
    """Whether the first ``samples`` rows, where the firmware takes its gyro bias, are
    still; None when they span less than STILL_SECONDS (too short to tell)."""
    gyro = np.asarray(gyro, dtype=np.float64).reshape(-1, 3)[:samples]
    if not (rate > 0 and np.isfinite(rate)) or len(gyro) < STILL_SECONDS * rate:
        return None
    st = still_segments(gyro, rate, None if mag is None else np.asarray(mag).reshape(-1, 3)[:samples])
    return bool(st.mask.all())


def still_bias(gyro: np.ndarray, rate: float, mag: np.ndarray | None = None,
               *, source: str = "log") -> tuple[np.ndarray, StillSegments]:
    """The gyro bias (3,) deg/s as the mean over the still segments of ``gyro`` (n, 3)
    deg/s; refused when the log has none (the bias must then be given)."""
    st = still_segments(gyro, rate, mag)
    if not st.segments:
        raise YawtuneError(
            f"{source}: no still segment (gyro spread below {STILL_GYRO_STD:g} deg/s per axis"
            + (f" and field spread below {STILL_MAG_STD:g} G" if mag is not None else "")
            + f" for at least {STILL_SECONDS:g} s) to measure the gyro bias in; keep the sensor still for "
            "a few seconds in the log, or give the bias with {gyro_bias} X,Y,Z (deg/s)", also=("gyro_bias",))
    return np.asarray(gyro, dtype=np.float64).reshape(-1, 3)[st.mask].mean(axis=0), st


@dataclass(frozen=True)
class Calibration:
    """Sensor corrections applied before the filter.

    gyro_bias  (3,) deg/s or None — None: mean of the first BIAS_SAMPLES samples of the log
    hard_iron  (3,) G             — subtracted from the raw field
    soft_iron  (3, 3)             — applied after the hard-iron subtraction, m = S·(raw − h)
    """

    gyro_bias: np.ndarray | None = None
    hard_iron: np.ndarray = field(default_factory=lambda: np.zeros(3))
    soft_iron: np.ndarray = field(default_factory=lambda: np.eye(3))

    def __post_init__(self) -> None:
        if self.gyro_bias is not None:
            object.__setattr__(self, "gyro_bias", _vec3(self.gyro_bias, "gyro_bias"))
        object.__setattr__(self, "hard_iron", _vec3(self.hard_iron, "hard_iron"))
        s = np.asarray(self.soft_iron, dtype=np.float64)
        if s.shape != (3, 3) or not np.all(np.isfinite(s)):
            raise YawtuneError("calibration soft_iron must be a finite 3×3 matrix")
        object.__setattr__(self, "soft_iron", s)

    def resolved_gyro_bias(self, gyro: np.ndarray) -> np.ndarray:
        """The bias to use for ``gyro`` (n, 3) deg/s: the given one, else the start mean."""
        if self.gyro_bias is not None:
            return self.gyro_bias
        return gyro_bias(gyro)

    def to_dict(self) -> dict:
        d = {"hard_iron": self.hard_iron.tolist(), "soft_iron": self.soft_iron.tolist()}
        if self.gyro_bias is not None:
            d["gyro_bias"] = self.gyro_bias.tolist()
        return d

    @classmethod
    def from_dict(cls, d: dict, *, source: str = "calibration") -> Calibration:
        unknown = set(d) - {"gyro_bias", "hard_iron", "soft_iron", "method"}
        if unknown:
            raise YawtuneError(f"{source}: unknown calibration entry {sorted(unknown)[0]!r}")
        try:
            return cls(
                gyro_bias=d.get("gyro_bias"),
                hard_iron=d.get("hard_iron", np.zeros(3)),
                soft_iron=d.get("soft_iron", np.eye(3)),
            )
        except (TypeError, ValueError) as exc:
            raise YawtuneError(f"{source}: bad calibration values ({exc})") from None

    def to_toml(self) -> str:
        def vec(v):
            return "[" + ", ".join(repr(float(x)) for x in v) + "]"

        lines = ["[calibration]", f"hard_iron = {vec(self.hard_iron)}  # G",
                 "soft_iron = [" + ", ".join(vec(r) for r in self.soft_iron) + "]"]
        if self.gyro_bias is not None:
            lines.append(f"gyro_bias = {vec(self.gyro_bias)}  # deg/s")
        return "\n".join(lines) + "\n"

    def write(self, path: str | Path, *, comment: str | None = None, param: str = "path") -> Path:
        """Write the calibration as the TOML ``replay --calibration`` reads (atomically),
        headed by ``# comment`` when given."""
        from .fileio import write_atomic

        return write_atomic(path, (f"# {comment}\n" if comment else "") + self.to_toml(), param=param)

    @classmethod
    def from_toml(cls, path: str | Path) -> Calibration:
        path = Path(path)
        data = read_toml(path, "calibration")
        table = data.get("calibration", data)
        if not isinstance(table, dict):
            raise YawtuneError(f"{path}: expected a [calibration] table")
        return cls.from_dict(table, source=str(path))


def _vec3(v, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise YawtuneError(f"calibration {name} must be three finite numbers, got {v!r}")
    return a


def parse_bias(text: str | None) -> np.ndarray | None:
    """``"0.1,-0.2,0.05"`` → (3,) deg/s, for ``calibrate``'s given gyro bias (None: none)."""
    if text is None:
        return None
    try:
        values = [float(x) for x in text.replace(" ", "").split(",")]
    except ValueError:
        values = []
    if len(values) != 3 or not all(np.isfinite(values)) or max(abs(v) for v in values) > 2000.0:
        raise YawtuneError("give three numbers X,Y,Z in deg/s (within the gyro's ±2000 deg/s)",
                           param="gyro_bias", value=repr(text))
    return np.array(values)


def gyro_bias(gyro: np.ndarray, samples: int = BIAS_SAMPLES) -> np.ndarray:
    """Mean of the first ``samples`` rows of ``gyro`` (n, 3) deg/s (all rows if fewer)."""
    gyro = np.asarray(gyro, dtype=np.float64).reshape(-1, 3)
    if gyro.shape[0] == 0:
        return np.zeros(3)
    return gyro[:samples].mean(axis=0)


def hard_iron_minmax(mag: np.ndarray) -> np.ndarray:
    """Hard-iron offset (3,) G = (max + min)/2 per axis of a rotation log ``mag`` (n, 3) G."""
    mag = np.asarray(mag, dtype=np.float64).reshape(-1, 3)
    return (mag.max(axis=0) + mag.min(axis=0)) / 2.0


def half_range_minmax(mag: np.ndarray) -> np.ndarray:
    """(max − min)/2 per axis: what thesis Glg. 14 prints as the bias (it is a scale)."""
    mag = np.asarray(mag, dtype=np.float64).reshape(-1, 3)
    return (mag.max(axis=0) - mag.min(axis=0)) / 2.0


def fit_ellipsoid(mag: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Hard and soft iron from a rotation log ``mag`` (n, 3) G by a least-squares ellipsoid.

    Fits the quadric xᵀAx + bᵀx = 1, takes its centre as the hard-iron offset and the
    symmetric matrix W with Wᵀ W ∝ A (scaled so that the corrected field keeps the
    ellipsoid's mean radius) as the soft-iron correction. Returns (hard_iron (3,) G,
    soft_iron (3, 3), radius G). Beyond the thesis: its outlook (§6.2) asks for a better
    calibration than min/max.
    """
    m = np.asarray(mag, dtype=np.float64).reshape(-1, 3)
    if len(m) < 50:
        raise YawtuneError(f"an ellipsoid fit needs a rotation log; {len(m)} samples are too few")
    centre0 = m.mean(axis=0)
    scale = np.std(m - centre0) or 1.0
    x, y, z = ((m - centre0) / scale).T  # conditioning
    d = np.column_stack([x * x, y * y, z * z, 2 * x * y, 2 * x * z, 2 * y * z, 2 * x, 2 * y, 2 * z])
    v, *_ = np.linalg.lstsq(d, np.ones(len(m)), rcond=None)
    a = np.array([[v[0], v[3], v[4]], [v[3], v[1], v[5]], [v[4], v[5], v[2]]])
    b = v[6:9]
    try:
        centre = -np.linalg.solve(a, b)
    except np.linalg.LinAlgError:
        raise YawtuneError("the ellipsoid fit is singular: rotate the sensor through all orientations") from None
    k = 1.0 + centre @ a @ centre
    evals, evecs = np.linalg.eigh(a / k)
    if np.any(evals <= 0) or not np.all(np.isfinite(evals)):
        raise YawtuneError("the ellipsoid fit did not find an ellipsoid: rotate the sensor through all orientations")
    radii = 1.0 / np.sqrt(evals)
    r_mean = float(np.prod(radii) ** (1.0 / 3.0))
    soft = evecs @ np.diag(np.sqrt(evals) * r_mean) @ evecs.T
    centre = centre * scale + centre0
    # A fit is only as good as the orientations it saw: the corrected directions must
    # reach across the sphere along every principal axis, not lie on a cap or a circle.
    u = (m - centre) @ soft.T
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    _, axes = np.linalg.eigh(np.cov(u.T))
    proj = u @ axes
    reach = float(np.min(proj.max(axis=0) - proj.min(axis=0)))
    if not reach >= 1.0:
        raise YawtuneError(
            f"the log does not rotate through enough orientations for an ellipsoid fit (the field directions "
            f"span {reach:.2f} of 2 along their narrowest axis): rotate the sensor about all axes"
        )
    radius = r_mean * scale
    if not 0.1 <= radius <= 2.0:
        raise YawtuneError(
            f"the ellipsoid fit gives a field of {radius:.3f} G, not an Earth field (0.25–0.65 G): "
            "the log must rotate the sensor about all axes"
        )
    return centre, soft, radius


METHODS = ("ellipsoid", "minmax")


def check_method(method: str) -> str:
    """``method`` if it names a calibration of :class:`CalibrationResult` (ellipsoid or minmax)."""
    if method not in METHODS:
        raise YawtuneError("choose ellipsoid or minmax", param="method", value=repr(method))
    return method


@dataclass(frozen=True)
class CalibrationResult(Record):
    """Both calibrations of a rotation log.

    minmax            hard iron (Max + Min)/2 per axis and the gyro bias
    half_range        (3,) G, the thesis's printed Glg. 14 (Max − Min)/2 (erratum: a scale)
    spread_raw        G, std of |B| of the raw field; spread_minmax, spread_ellipsoid: of
                      the corrected field (the smaller, the better it explains the data)
    ellipsoid         hard and soft iron of the ellipsoid fit, None when the log does not
                      rotate enough (``ellipsoid_error`` says why); radius: its field, G
    source            what the log is called in messages
    """

    minmax: Calibration
    half_range: np.ndarray
    spread_raw: float
    spread_minmax: float
    ellipsoid: Calibration | None = None
    radius: float | None = None
    spread_ellipsoid: float | None = None
    ellipsoid_error: str | None = None
    source: str = "log"
    gyro_bias_from: str | None = None

    def choose(self, method: str) -> Calibration:
        """The calibration ``method`` names; refused when the ellipsoid fit failed."""
        check_method(method)
        if method == "minmax":
            return self.minmax
        if self.ellipsoid is None:
            raise YawtuneError(f"{self.source}: {self.ellipsoid_error}; use {{method}} minmax for a log without "
                               "full rotations", also=("method",))
        return self.ellipsoid

    def to_json(self, written: str | Path | None = None) -> dict:
        """The ``calibrate --json`` object; ``written``: the TOML file written, if any."""
        mm, ell = self.minmax, self.ellipsoid
        return {
            "log": self.source,
            "gyro_bias": None if mm.gyro_bias is None else mm.gyro_bias.tolist(),
            "gyro_bias_from": self.gyro_bias_from,
            "minmax": mm.to_dict(),
            "thesis_glg14_half_range": np.asarray(self.half_range).tolist(),
            "ellipsoid": ell.to_dict() if ell else None,
            "ellipsoid_error": self.ellipsoid_error,
            "spread": {"raw": self.spread_raw, "minmax": self.spread_minmax, "ellipsoid": self.spread_ellipsoid},
            "written": str(written) if written else None,
        }


def calibrate(mag: np.ndarray, gyro: np.ndarray | None = None, *, source: str = "log", rate: float | None = None,
              gyro_bias: np.ndarray | None = None) -> CalibrationResult:
    """Both calibrations of a rotation log: min/max (corrected Glg. 14) and ellipsoid.

    mag (n, 3) G, gyro (n, 3) deg/s (None: no gyro bias), rate Hz. The gyro bias is
    ``gyro_bias`` (3,) deg/s when given, else the mean over the log's still segments
    (:func:`still_bias`; refused when there are none) — not the firmware's first 2000
    samples, which a rotation log spends rotating. See :class:`CalibrationResult`.
    """
    m = np.asarray(mag, dtype=np.float64).reshape(-1, 3)
    bias, bias_from = None, None
    if gyro_bias is not None:
        bias, bias_from = _vec3(gyro_bias, "gyro_bias"), "given"
    elif gyro is not None:
        if rate is None:
            raise YawtuneError("the sample rate is needed to find the still segments", param="rate")
        bias, still = still_bias(gyro, rate, m, source=source)
        bias_from = still.describe()
    hard = hard_iron_minmax(m)
    base = {"minmax": Calibration(gyro_bias=bias, hard_iron=hard), "half_range": half_range_minmax(m),
            "spread_raw": float(np.std(np.linalg.norm(m, axis=1))),
            "spread_minmax": float(np.std(np.linalg.norm(m - hard, axis=1))), "source": source,
            "gyro_bias_from": bias_from}
    try:
        centre, soft, radius = fit_ellipsoid(m)
    except YawtuneError as exc:
        return CalibrationResult(**base, ellipsoid_error=str(exc))
    ell = Calibration(gyro_bias=bias, hard_iron=centre, soft_iron=soft)
    return CalibrationResult(**base, ellipsoid=ell, radius=radius,
                             spread_ellipsoid=float(np.std(np.linalg.norm((m - centre) @ soft.T, axis=1))))
