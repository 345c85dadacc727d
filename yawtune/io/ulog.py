"""PX4 flight logs (ULog, ``.ulg``) read as logs, through pyulog.

Topics (docs/logs.md §4):

* gyro and accelerometer from ``sensor_combined`` (``gyro_rad`` rad/s → deg/s,
  ``accelerometer_m_s2`` m/s² → g); its rows are the log's rows, its ``timestamp`` (µs
  since boot) their time, in s from the first row;
* the field from ``sensor_combined.magnetometer_ga`` (PX4 until about 1.9) or from the
  separate ``vehicle_magnetometer`` topic (later firmware), gauss as yawtune's unit. Its
  samples are **held** onto the gyro's rows (the last sample measured at or before each
  row), not interpolated: the filter then sees at each step a field that was measured by
  then, as the firmware does with a slower magnetometer, and the field-change test of the
  thesis (§4.2.2) sees real steps between measurements, never a mix of a sample and a
  later one. A row whose held sample is older than :data:`MAX_HOLD_STEPS` median field
  steps lies in a dropout of the field: an error unless ``fix_gaps`` (the last field is
  then held across it, and the log says so);
* the reference from ``vehicle_attitude.q`` (body → NED, [w, x, y, z]), normalised-lerp
  interpolated onto the gyro's rows (between attitude samples at most
  :data:`MAX_HOLD_STEPS` median steps apart; else NaN, a reference gap that is not
  scored), into ``truth_qw`` … ``truth_qz`` and its Euler angles into ``truth_yaw`` …
  It is the onboard estimator's output, not ground truth: the log's meta says so
  (``reference_kind``), and it is not declared north-aligned (``truth_frame`` None): PX4's
  NED is true north (the EKF applies the declination), the magnetometer gives magnetic
  north.

Frames: PX4's body frame is FRD (x forward, y right, z down) and its earth frame NED, the
frames of yawtune (DIN 9300), so no axis is turned; a level vehicle at rest reads
acc_z ≈ −1 g, and the field's z is positive in the northern hemisphere.

No roll/pitch columns are written: the onboard attitude is the reference, so the filters
take their tilt from the 6D path (VQF, gyro + accelerometer), as for BROAD.

Instances: a topic logged in several instances (``multi_id``) is read from the one with
the most samples, the lowest ``multi_id`` among equals (PX4's primary is 0); ``instance``
N reads instance N of every topic that has several.
"""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import YawtuneError, reading
from ..geometry import G_STD as G
from ..geometry import euler_from_matrix, quat_to_matrix
from ..log import Log

GYRO_TOPIC = "sensor_combined"
MAG_TOPIC = "vehicle_magnetometer"
ATTITUDE_TOPIC = "vehicle_attitude"
TOPICS = (GYRO_TOPIC, MAG_TOPIC, ATTITUDE_TOPIC)

#: A held field sample older than this many median field steps, or two attitude samples
#: further apart, is a dropout (the logger lost data, or the sensor stopped).
MAX_HOLD_STEPS = 4.0
#: ``RELATIVE_TIMESTAMP_INVALID`` of PX4's sensor_combined: no magnetometer sample yet.
INVALID_RELATIVE = 0x7FFFFFFF

REFERENCE_KIND = "onboard estimator"
REFERENCE_LABEL = "onboard estimator (PX4 vehicle_attitude; a reference, not ground truth)"


class _Watched(io.BytesIO):
    """The file's bytes, remembering the last read that returned fewer bytes than asked:
    pyulog stops without a word where a cut file ends inside a message, so that read is how
    a truncated file is told from one that ends after a whole message (whose last read asks
    for a message header and gets nothing)."""

    def __init__(self, data: bytes) -> None:
        super().__init__(data)
        self.short: tuple[int, int, int] | None = None  # (asked, got, offset) of the last short read

    def read(self, size: int | None = -1) -> bytes:
        at = self.tell()
        data = super().read(size)
        if size is not None and size >= 0 and len(data) < size:
            self.short = (size, len(data), at)
        return data


def _parse(path: Path):
    from pyulog import ULog
    from pyulog.core import ULogException

    with reading(path, "log"), open(path, "rb") as fh:
        raw = fh.read()
    watched = _Watched(raw)
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # pyulog prints its warnings
            ulog = ULog(watched, list(TOPICS))
    except ULogException as exc:
        why = str(exc)
        if "too short" in why.lower():
            raise YawtuneError(f"{path}: not a ULog file: {len(raw)} bytes, shorter than a ULog header "
                               "(16 bytes); the file is empty or truncated") from None
        if "header" in why.lower():
            raise YawtuneError(f"{path}: not a ULog file (it does not start with the ULog magic bytes)") from None
        raise YawtuneError(f"{path}: cannot read the ULog file ({why})") from None
    except (ValueError, IndexError, KeyError, OverflowError, UnicodeDecodeError, TypeError) as exc:
        raise YawtuneError(f"{path}: cannot read the ULog file ({type(exc).__name__}: {exc}); it may be "
                           "damaged") from None
    if watched.short is not None and watched.short[:2] != (3, 0):
        _asked, _got, at = watched.short
        raise YawtuneError(f"{path}: the ULog file is truncated: it ends inside a message at byte {len(raw)} "
                           f"(the message starts near byte {at}); copy the log from the vehicle again")
    return ulog


def _instances(ulog, name: str) -> list:
    return sorted((d for d in ulog.data_list if d.name == name), key=lambda d: d.multi_id)


def _pick(path: Path, ulog, name: str, instance: int | None):
    """The instance of topic ``name`` to read (see the module's rule), or None without the topic."""
    found = _instances(ulog, name)
    if not found:
        return None
    if instance is None or len(found) == 1:
        return max(found, key=lambda d: (len(d.data["timestamp"]), -d.multi_id))
    for d in found:
        if d.multi_id == instance:
            return d
    ids = ", ".join(str(d.multi_id) for d in found)
    raise YawtuneError(f"{path}: {name} has no instance {instance} (it has {ids})", param="instance")


def _topic_list(ulog) -> str:
    names = sorted({d.name for d in ulog.data_list})
    return ", ".join(names) if names else "none"


def _vector(data: dict, field: str, k: int = 3) -> np.ndarray | None:
    keys = [f"{field}[{i}]" for i in range(k)]
    if not all(key in data for key in keys):
        return None
    return np.stack([np.asarray(data[key], dtype=np.float64) for key in keys], axis=1)


def _sample_times(data: dict) -> np.ndarray:
    """µs: when each sample was measured (``timestamp_sample`` where the topic has it,
    else its ``timestamp``)."""
    return np.asarray(data.get("timestamp_sample", data["timestamp"]), dtype=np.int64)


def _increasing(t: np.ndarray, *arrays: np.ndarray):
    """The samples in time order, a repeated time stamp kept once (the last)."""
    order = np.argsort(t, kind="stable")
    t = t[order]
    keep = np.r_[t[1:] != t[:-1], True] if t.size else np.zeros(0, bool)
    return (t[keep], *(a[order][keep] for a in arrays))


def _median_step(t: np.ndarray) -> float:
    return float(np.median(np.diff(t))) if t.size > 1 else float("inf")


def _field_samples(path: Path, ulog, sc, instance):
    """(times µs, (m, 3) G, source description) of the magnetometer."""
    mag = _vector(sc.data, "magnetometer_ga")
    if mag is not None:
        t = np.asarray(sc.data["timestamp"], dtype=np.int64)
        rel = sc.data.get("magnetometer_timestamp_relative")
        if rel is not None:
            rel = np.asarray(rel, dtype=np.int64)
            ok = rel != INVALID_RELATIVE
            t, mag = t[ok] + rel[ok], mag[ok]
        t, mag = _increasing(t, mag)
        return t, mag, f"{GYRO_TOPIC}.magnetometer_ga"
    vm = _pick(path, ulog, MAG_TOPIC, instance)
    if vm is None or _vector(vm.data, "magnetometer_ga") is None:
        raise YawtuneError(f"{path}: no magnetometer: neither {GYRO_TOPIC}.magnetometer_ga nor a {MAG_TOPIC} "
                           f"topic (topics: {_topic_list(ulog)}); replay needs the field")
    t, mag = _increasing(_sample_times(vm.data), _vector(vm.data, "magnetometer_ga"))
    return t, mag, f"{MAG_TOPIC} instance {vm.multi_id}"


def _attitude_at(t_rows: np.ndarray, t_att: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(n, 4) the attitude interpolated at ``t_rows`` (normalised lerp, the shorter way
    round); NaN outside the attitude's span and between samples more than
    :data:`MAX_HOLD_STEPS` median steps apart."""
    out = np.full((len(t_rows), 4), np.nan)
    if len(t_att) == 0:
        return out
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    if len(t_att) == 1:
        out[t_rows == t_att[0]] = q[0]
        return out
    j = np.searchsorted(t_att, t_rows, side="right") - 1
    inside = (j >= 0) & (t_rows <= t_att[-1])
    j = np.clip(j, 0, len(t_att) - 2)
    span = (t_att[j + 1] - t_att[j]).astype(np.float64)
    inside &= span <= MAX_HOLD_STEPS * _median_step(t_att)
    a, b = q[j], q[j + 1]
    b = np.where((np.sum(a * b, axis=1) < 0)[:, None], -b, b)  # q and −q are one rotation
    w = ((t_rows - t_att[j]) / span)[:, None]
    mixed = (1.0 - w) * a + w * b
    mixed /= np.linalg.norm(mixed, axis=1, keepdims=True)
    out[inside] = mixed[inside]
    return out


def read_ulog(path: str | Path, *, instance: int | None = None, fix_gaps: bool = False) -> Log:
    """Read a PX4 ULog file into a :class:`~yawtune.log.Log` (see the module's text for
    the topics, units, frames and the instance rule). ``instance``: read instance N of
    every topic logged in several. ``fix_gaps``: hold the last field across the field's
    dropouts (else they are an error)."""
    path = Path(path)
    if instance is not None and (isinstance(instance, bool) or not isinstance(instance, int) or instance < 0):
        raise YawtuneError("give a topic instance (multi_id) as a whole number ≥ 0", param="instance",
                           value=repr(instance))
    ulog = _parse(path)
    sc = _pick(path, ulog, GYRO_TOPIC, instance)
    if sc is None or _vector(sc.data, "gyro_rad") is None:
        raise YawtuneError(f"{path}: no gyro: the ULog has no {GYRO_TOPIC} topic with gyro_rad (topics: "
                           f"{_topic_list(ulog)})")
    if instance is not None and not any(len(_instances(ulog, n)) > 1 for n in TOPICS):
        read = ", ".join(n for n in TOPICS if _instances(ulog, n))
        raise YawtuneError(f"{path}: every topic read from the log ({read}) has one instance: there is no instance "
                           f"{instance} to choose", param="instance")
    acc = _vector(sc.data, "accelerometer_m_s2")
    if acc is None:
        raise YawtuneError(f"{path}: {GYRO_TOPIC} has no accelerometer_m_s2; the 6D path needs the accelerometer")
    t_us, gyro, acc = _increasing(np.asarray(sc.data["timestamp"], dtype=np.int64), _vector(sc.data, "gyro_rad"), acc)
    t_mag, mag, mag_source = _field_samples(path, ulog, sc, instance)
    if not len(t_mag):
        raise YawtuneError(f"{path}: {mag_source} has no valid sample; replay needs the field")
    # the log starts at the first gyro row by which the field has been measured
    first = int(np.searchsorted(t_us, t_mag[0], side="left"))
    if first >= len(t_us):
        raise YawtuneError(f"{path}: the field ({mag_source}) starts after the last gyro sample")
    warnings: list[str] = []
    if first:
        warnings.append(f"the first {first} gyro sample(s) ({(t_us[first] - t_us[0]) / 1e6:.3f} s) come before the "
                        f"first field sample and are left out")
    t_us, gyro, acc = t_us[first:], gyro[first:], acc[first:]
    held = np.searchsorted(t_mag, t_us, side="right") - 1
    age = (t_us - t_mag[held]) / 1e6
    limit = MAX_HOLD_STEPS * _median_step(t_mag) / 1e6
    stale = age > limit
    if stale.any():
        starts = np.flatnonzero(stale & ~np.r_[False, stale[:-1]])
        last = held[starts]  # the field sample before each dropout, and the next one (or the log's end)
        ends = np.where(last + 1 < len(t_mag), t_mag[np.minimum(last + 1, len(t_mag) - 1)], t_us[-1])
        lengths = (ends - t_mag[last]) / 1e6
        what = (f"the field ({mag_source}) has {len(starts)} dropout(s) of more than {MAX_HOLD_STEPS:g} median "
                f"steps ({limit:.3f} s), the first {lengths[0]:.3f} s long from t = "
                f"{(t_mag[last[0]] - t_us[0]) / 1e6:.3f} s, the longest {lengths.max():.3f} s")
        if not fix_gaps:
            raise YawtuneError(f"{path}: {what}; pass {{fix_gaps}} to hold the last field across them",
                               also=("fix_gaps",))
        warnings.append(f"{what}: the last field is held across them, as asked")
    mag_rows = mag[held]
    t0 = int(t_us[0])
    for what, values in ((f"{GYRO_TOPIC}.gyro_rad", gyro), (f"{GYRO_TOPIC}.accelerometer_m_s2", acc),
                         (mag_source, mag_rows)):
        bad = ~np.all(np.isfinite(values), axis=1)
        if bad.any():  # (the CSV reader's --fix-gaps hint would not apply: a ULog's samples are replayed as logged)
            raise YawtuneError(f"{path}: {what} has {int(bad.sum())} NaN or infinite sample(s), the first at t = "
                               f"{(t_us[np.argmax(bad)] - t0) / 1e6:.3f} s; the sensor data must be finite")
    cols: dict[str, np.ndarray] = {"t": (t_us - t0) / 1e6}
    for j, ax in enumerate("xyz"):
        cols[f"gyro_{ax}"] = np.degrees(gyro[:, j])
    for j, ax in enumerate("xyz"):
        cols[f"acc_{ax}"] = acc[:, j] / G
    for j, ax in enumerate("xyz"):
        cols[f"mag_{ax}"] = mag_rows[:, j]
    meta = {"format": "ULog", "frames": "PX4 body FRD and NED, as yawtune's: no axis turned",
            "t0_us": t0, "gyro_source": f"{GYRO_TOPIC} instance {sc.multi_id}", "mag_source": mag_source,
            "mag_rate": 1e6 / _median_step(t_mag), "warnings": warnings,
            "reference_kind": None, "reference_label": None, "truth_frame": None}
    att = _pick(path, ulog, ATTITUDE_TOPIC, instance)
    q_att = None if att is None else _vector(att.data, "q", 4)
    if q_att is not None:
        t_att, q_att = _increasing(_sample_times(att.data), q_att)
        good = np.all(np.isfinite(q_att), axis=1) & (np.linalg.norm(np.nan_to_num(q_att), axis=1) > 1e-6)
        q = _attitude_at(t_us, t_att[good], q_att[good])
        for j, c in enumerate("wxyz"):
            cols[f"truth_q{c}"] = q[:, j]
        ok = np.all(np.isfinite(q), axis=1)
        euler = np.full((3, len(q)), np.nan)
        if ok.any():
            euler[:, ok] = euler_from_matrix(quat_to_matrix(q[ok]))
        cols.update(truth_yaw=euler[0], truth_pitch=euler[1], truth_roll=euler[2])
        meta.update(reference_kind=REFERENCE_KIND, reference_label=REFERENCE_LABEL,
                    attitude_source=f"{ATTITUDE_TOPIC} instance {att.multi_id}")
        if not ok.any():
            warnings.append(f"{ATTITUDE_TOPIC} covers none of the gyro's samples: no reference")
    else:
        warnings.append(f"no {ATTITUDE_TOPIC}.q in the log: no onboard reference, so scores are against the "
                        "magnetometer")
    if ulog.dropouts:
        lost = sum(d.duration for d in ulog.dropouts)
        warnings.append(f"the PX4 logger lost data {len(ulog.dropouts)} time(s), {lost} ms in total (its dropout "
                        "messages): those spans have no samples")
    if ulog.file_corruption:
        warnings.append("pyulog found corrupt bytes in the file and skipped them")
    return Log(pd.DataFrame(cols), source=str(path), meta=meta).check_sensor_bounds()


_SOURCES = {"gyro": ("gyro_rad", "rad/s", "deg/s", 180.0 / np.pi),
            "acc": ("accelerometer_m_s2", "m/s²", "g", 1.0 / G),
            "mag": ("magnetometer_ga", "G", "G", 1.0)}


def describe_ulog(path: str | Path, *, instance: int | None = None, fix_gaps: bool = False) -> dict:
    """`yawtune columns` of a ULog file: where each column comes from, its unit and scale."""
    log = read_ulog(path, instance=instance, fix_gaps=fix_gaps)
    m = log.meta
    cols = []
    for i, c in enumerate(log.columns):
        kind, _, ax = c.partition("_")
        if c == "t":
            src, unit, scale, how = f"{GYRO_TOPIC}.timestamp", "s", 1e-6, "µs"
        elif kind in _SOURCES:
            field_name, given, unit, scale = _SOURCES[kind]
            topic = m["mag_source"].split(" ")[0].split(".")[0] if kind == "mag" else GYRO_TOPIC
            src = f"{topic}.{field_name}[{'xyz'.index(ax)}]"
            how = "held" if kind == "mag" else given
        elif c.startswith("truth_q"):
            src, unit, scale, how = f"{ATTITUDE_TOPIC}.q[{'wxyz'.index(c[-1])}]", "", 1.0, "nlerp"
        else:
            src, unit, scale, how = f"{ATTITUDE_TOPIC}.q", "deg", 1.0, "of q"
        cols.append({"index": i, "source": src, "name": c, "unit": unit, "scale": scale, "how": how})
    notes = [f"frames: {m['frames']}; time: µs since boot, from the first row (t0 = {m['t0_us']} µs)",
             f"gyro, accelerometer: {m['gyro_source']}; field: {m['mag_source']}, {m['mag_rate']:.1f} Hz, held "
             "onto the gyro's rows"]
    if m.get("reference_kind"):
        notes.append(f"reference: {m['reference_label']} ({m['attitude_source']}); its NED is true north, the "
                     "magnetometer's magnetic north, so it is not declared north-aligned")
    notes.append("no roll/pitch columns: the filters take their tilt from the 6D path (VQF)")
    notes += m["warnings"]
    return {"file": str(path),
            "format": f"PX4 ULog, {len(log)} samples at {log.rate:.1f} Hz, {log.duration:.1f} s",
            "columns": cols, "canonical": log.columns, "notes": notes}
