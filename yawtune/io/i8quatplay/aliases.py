"""Column names: the aliases a header may use (English, German, firmware), the firmware
names and header units the writer uses."""

from __future__ import annotations

import re
import unicodedata

# firmware / export names the writer uses, with the unit spelled in the header
FIRMWARE_NAMES: dict[str, str] = {
    "t": "Zeit", "roll": "roll", "pitch": "pitch",
    "yaw_unfiltered": "yaw_unfiltered", "yaw_filtered": "yaw_filtered", "mag_angle": "winkel_z_mag",
    "filter_mode": "yaw_filter_modi", "trust": "yaw_filter_mag_trust_value",
}
HEADER_UNITS = {"s": "s", "deg/s": "dps", "G": "G", "g": "g", "deg": "deg", "-": "-"}

_AXES = ("x", "y", "z")


def _aliases() -> dict[str, str]:
    a: dict[str, str] = {}

    def add(canonical: str, *names: str) -> None:
        for n in names:
            a[normalise(n)] = canonical

    add("t", "t", "time", "zeit", "timestamp", "time_s", "zeitstempel", "sekunden", "seconds", "sec")
    for ax in _AXES:
        add(f"gyro_{ax}", f"gyro_{ax}", f"gyr_{ax}", f"g{ax}", f"gyroscope_{ax}", f"gyroscope {ax}",
            f"gyro{ax}", f"drehrate_{ax}", f"drehrate {ax}", f"gyro_raw_{ax}", f"omega_{ax}")
        add(f"mag_{ax}", f"mag_{ax}", f"magn_{ax}", f"m{ax}", f"magnetometer_{ax}", f"magnetometer {ax}",
            f"mag{ax}", f"magnet_{ax}", f"magnetfeld_{ax}", f"compass_{ax}", f"mag_raw_{ax}")
        add(f"acc_{ax}", f"acc_{ax}", f"accel_{ax}", f"a{ax}", f"accelerometer_{ax}", f"accelerometer {ax}",
            f"acc{ax}", f"beschleunigung_{ax}", f"beschleunigung {ax}", f"acc_raw_{ax}",
            f"acceleration_{ax}", f"acceleration {ax}")
        # the group names of a header of several lines, flattened ("Gyroscope X")
        add(f"gyro_{ax}", f"gyro {ax}", f"angular velocity {ax}", f"angular rate {ax}")
        add(f"mag_{ax}", f"mag {ax}", f"magnetic field {ax}", f"magnetic {ax}")
        add(f"acc_{ax}", f"acc {ax}", f"accel {ax}", f"acceleration {ax}")
    add("roll", "roll", "roll_angle", "rollwinkel", "winkel_x", "phi", "angle_x", "roll_winkel")
    add("pitch", "pitch", "pitch_angle", "nick", "nickwinkel", "nick_winkel", "winkel_y", "theta", "angle_y")
    add("yaw_unfiltered", "yaw_unfiltered", "yaw_gyro", "gier_ungefiltert", "gierwinkel_ungefiltert",
        "yaw_raw", "unfiltered_yaw")
    add("yaw_filtered", "yaw_filtered", "gier_gefiltert", "gierwinkel_gefiltert", "filtered_yaw", "yaw")
    add("mag_angle", "winkel_z_mag", "mag_angle", "magnetfeld_winkel", "magnetfeldwinkel", "mag_heading",
        "magnetic_heading", "heading_mag")
    add("filter_mode", "yaw_filter_modi", "filter_mode", "modi", "mode", "filter_status", "filterstatus")
    add("trust", "yaw_filter_mag_trust_value", "trust", "vertrauen", "vertrauensfaktor")
    add("truth_yaw", "truth_yaw", "true_yaw", "gt_yaw", "ground_truth_yaw")
    add("truth_pitch", "truth_pitch", "true_pitch", "gt_pitch")
    add("truth_roll", "truth_roll", "true_roll", "gt_roll")
    add("truth_disturbed", "truth_disturbed", "disturbed", "gt_disturbed")
    for c in "wxyz":
        add(f"truth_q{c}", f"truth_q{c}", f"true_q{c}", f"gt_q{c}")
    return a


def normalise(name: str) -> str:
    """Lower case, umlauts spelled out, anything else than letters and digits as '_'."""
    s = name.strip().lower()
    for k, v in (("ä", "ae"), ("ö", "oe"), ("ü", "ue"), ("ß", "ss")):
        s = s.replace(k, v)
    s = unicodedata.normalize("NFKD", s)
    s = re.sub(r"[^a-z0-9]+", "_", s)
    return s.strip("_")


ALIASES = _aliases()

# a sensor's name before a flattened group name ("IMU Gyroscope X", "Sensor 2 Acc X")
_SENSOR_PREFIX = re.compile(r"^(imu|sensor|sens)(_?\d+)?_")


def alias_of(key: str) -> str | None:
    """The canonical column a normalised header name stands for, else None; a leading
    sensor name (``imu_``, ``sensor_2_``) is tried without it."""
    if key in ALIASES:
        return ALIASES[key]
    short = _SENSOR_PREFIX.sub("", key, count=1)
    return ALIASES.get(short) if short != key else None
UNIT_RE = re.compile(r"^(?P<name>.*?)\s*[\[(](?P<unit>[^\])]*)[\])]\s*$")
