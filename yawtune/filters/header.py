"""The firmware's ``yaw_filter.h``: a parameter set as C ``#define``s, and back.

The thesis (§4.2.2): "Die Schwellwerte von correct_yaw(), sowie alle anderen
Steuerungselemente des Filters, können in der Headerdatei yaw_filter.h eingestellt
werden", and the filter's sample time is set there too. The names below are yawtune's
(the thesis does not print the header); units are in the comments; the period and the
mean-filter size are in samples of the signal processing (``SAMPLE_TIME`` 10 ms), and
the period is also given in ms (``YAW_FILTER_SAMPLE_TIME``, derived).

Floats are written as the shortest decimal that gives back the same C ``float`` (IEEE 754
single: ``0.0049f``, not the double ``0.004900000000000001f``) with an ``f`` suffix, the float
the firmware runs is the set's value rounded to a ``float``, and :func:`parse_c_header` reads
back a value that rounds to that same ``float``; a value a C ``float`` cannot
hold (beyond ±3.4e38, or nonzero below 1.2e-38) is refused, as is an integer beyond 32 bits
(one beyond 16 bits gets an ``L``: an ``int`` of a small MCU is 16 bits).
"""

from __future__ import annotations

import re

from ..errors import YawtuneError

FIRMWARE_SAMPLE_TIME_MS = 10  # SAMPLE_TIME of the AQopter firmware (design §2.1)
TILT_CODES = {"corrected": 0, "thesis": 1, "off": 2}

# parameter -> (macro, kind, comment)
MACROS: dict[str, tuple[str, str, str]] = {
    "th_gyro": ("YAW_FILTER_TH_GYRO", "float", "deg per filter period: criterion 1, |sum dPsi_gyro| must stay below"),
    "th_norm": ("YAW_FILTER_TH_NORM", "float", "G per filter period: criterion 2, sum |dB| must stay below"),
    "th_diff": ("YAW_FILTER_TH_DIFF", "float",
                "deg per filter period: criterion 3, |dPsi_mag - sum dPsi_gyro| must stay below"),
    "mean_size": ("YAW_FILTER_MEAN_SIZE", "int", "samples: moving average of the magnetic heading (1 = off)"),
    "period": ("YAW_FILTER_PERIOD", "int", "samples between two runs of correct_yaw()"),
    "alpha_max": ("YAW_FILTER_ALPHA_MAX", "float", "-: upper limit of alpha (Glg. 19)"),
    "trust_step": ("YAW_FILTER_TRUST_STEP", "float", "-: trust increment per passed test"),
    "tilt": ("YAW_FILTER_TILT", "enum", "tilt compensation: 0 corrected, 1 thesis Glg. 16/17, 2 off"),
    "heading": ("YAW_FILTER_HEADING_ABSOLUTE", "bool", "0: start at 0 (relative), 1: at the first magnetic heading"),
    "hold": ("YAW_FILTER_HOLD", "bool", "1: hold the heading between periods, 0: propagate with the gyro"),
    # the variants beyond the thesis (design §10; not in the thesis firmware: 0 = the plain filter)
    "bias_estimation": ("YAW_FILTER_BIAS_ESTIMATION", "bool", "1: run-time gyro drift estimate (design §10)"),
    "bias_gain": ("YAW_FILTER_BIAS_GAIN", "float", "- per filter period: low-pass gain of the drift estimate"),
    "bias_max": ("YAW_FILTER_BIAS_MAX", "float", "deg per filter period: bound of the drift estimate"),
    "lag_align": ("YAW_FILTER_LAG_ALIGN", "bool", "1: gyro heading through the same mean filter"),
    "guard": ("YAW_FILTER_GUARD", "bool", "1: worst-case guard on the magnetic correction"),
    "guard_rate": ("YAW_FILTER_GUARD_RATE", "float", "deg per filter period: bound of the guard"),
    "ref_criterion": ("YAW_FILTER_REF_CRITERION", "bool", "1: criterion 4, |B| and dip against a reference"),
    "th_ref_norm": ("YAW_FILTER_TH_REF_NORM", "float", "G: allowed deviation of |B| from the reference"),
    "th_ref_dip": ("YAW_FILTER_TH_REF_DIP", "float", "deg: allowed deviation of the dip angle"),
    "ref_gain": ("YAW_FILTER_REF_GAIN", "float", "- per filter period: low-pass gain of the reference"),
    "ref_timeout": ("YAW_FILTER_REF_TIMEOUT", "int", "filter periods: a lasting deviation becomes the reference"),
    "mean_reset": ("YAW_FILTER_MEAN_RESET", "bool", "1: a failed test empties the mean filter (5.3.1)"),
    "trust_weight": ("YAW_FILTER_TRUST_WEIGHT_MAG", "choice", "0: trust scales alpha (Glg. 18), 1: 1 - alpha"),
    "sum_db": ("YAW_FILTER_SUM_DB_SIGNED", "choice", "0: sum of |dB| (criterion 2), 1: |sum of dB|"),
    "blend": ("YAW_FILTER_BLEND_TC", "choice",
              "0: Glg. 18/19 per period, 1: per sample psi += dpsi_gyro + dt/tau*wrap(psi_mag_raw + offset - psi)"),
    "tau_mag": ("YAW_FILTER_TAU_MAG", "float", "s: time constant of the magnetometer's pull (blend 1)"),
    "gate": ("YAW_FILTER_GATE", "bool", "1: the pull only while the latest test passed (blend 1)"),
}
# codes of the "choice" macros
CHOICES = {"trust_weight": ("gyro", "mag"), "sum_db": ("absolute", "signed"), "blend": ("thesis", "time_constant")}


#: What a C ``float`` holds (IEEE 754 single): a literal beyond FLT_MAX compiles to inf, one
#: below FLT_MIN (the smallest normal) to a denormal or 0, so the firmware would run another filter.
FLT_MAX = 3.4028234663852886e38
FLT_MIN = 1.1754943508222875e-38
#: The largest integer constant written: a 32-bit ``long`` (an ``int`` of a 16-bit MCU holds
#: 32767 only, so larger ones get an ``L`` suffix); beyond it a constant does not compile everywhere.
INT32_MAX = 2**31 - 1
INT16_MAX = 2**15 - 1


def _float_literal(name: str, v: float) -> str:
    v = float(v)
    if v != 0.0 and not (FLT_MIN <= abs(v) <= FLT_MAX):
        raise YawtuneError(f"parameter {name} = {v!r} does not fit the firmware's float (from {FLT_MIN:.3g} to "
                           f"{FLT_MAX:.3g}): the compiler would make it {'inf' if abs(v) > FLT_MAX else '0'}; "
                           "give a value within that range")
    import numpy as np

    # numpy's str of a float32 is its shortest round-trip repr, always with "." or "e"
    return str(np.float32(v)) + "f"


def _int_literal(name: str, v: int) -> str:
    v = int(v)
    if abs(v) > INT32_MAX:
        raise YawtuneError(f"{name} = {v} does not fit a 32-bit integer constant (at most {INT32_MAX})")
    return f"{v}L" if abs(v) > INT16_MAX else str(v)


def _value(name: str, v) -> str:
    kind = MACROS[name][1]
    if kind == "float":
        return _float_literal(name, v)
    if kind == "int":
        return _int_literal(name, v)
    if kind == "enum":
        return str(TILT_CODES[v])
    if kind == "choice":
        return str(CHOICES[name].index(v))
    if name == "heading":
        return "1" if v == "absolute" else "0"
    return "1" if v else "0"


def c_header(params, sample_time_ms: int = FIRMWARE_SAMPLE_TIME_MS) -> str:
    """The ``yaw_filter.h`` text of a :class:`~yawtune.filters.params.FilterParams`. A set in
    seconds (``timing = "seconds"``) is converted at the header's sample rate
    (1000 / ``sample_time_ms`` Hz), so the firmware's header is always in samples and per
    period; a comment says so."""
    given = params
    params = params.at_rate(1000.0 / sample_time_ms)
    d = params.to_dict()
    width = max(len(m) for m, _, _ in MACROS.values()) + 1
    name = params.name.replace("*/", "* /")  # a set's name must not end the C comment
    lines = ["/* yaw_filter.h: thresholds of the magnetic yaw-drift filter (Konzept II),",
             f" * parameter set \"{name}\", written by yawtune. */"]
    if given.timing == "seconds":
        lines.append(f"/* The set was given in seconds (timing = \"seconds\"): written here converted at SAMPLE_TIME "
                     f"{sample_time_ms} ms ({1000.0 / sample_time_ms:g} Hz), in samples and per filter period. */")
    lines += ["#ifndef YAW_FILTER_H", "#define YAW_FILTER_H", ""]
    for name, (macro, _, comment) in MACROS.items():
        lines.append(f"#define {macro:<{width}} {_value(name, d[name]):<12} /* {comment} */")
    period_ms = int(d["period"]) * sample_time_ms
    if period_ms > INT32_MAX:
        raise YawtuneError(f"YAW_FILTER_SAMPLE_TIME = period {d['period']} x the sample time = {period_ms} ms does "
                           f"not fit a 32-bit integer constant (at most {INT32_MAX})", param="sample_time",
                           value=sample_time_ms)
    period_ms = _int_literal("YAW_FILTER_SAMPLE_TIME", period_ms)
    lines.append(f"#define {'YAW_FILTER_SAMPLE_TIME':<{width}} {period_ms:<12} "
                 f"/* ms: sample time of correct_yaw(), = YAW_FILTER_PERIOD x SAMPLE_TIME {sample_time_ms} ms */")
    lines += ["", "#endif /* YAW_FILTER_H */", ""]
    return "\n".join(lines)


_DEFINE = re.compile(r"^\s*#\s*define\s+(\w+)\s+(.*?)\s*(?:/\*.*\*/\s*|//.*)?$")


def parse_c_header(text: str, source: str = "yaw_filter.h") -> dict:
    """The parameter values (a dict for ``FilterParams.from_dict``) of a ``yaw_filter.h``.

    Reads the ``#define``s of :data:`MACROS`; other lines and macros are ignored. A
    known macro with a value that is not a number is a one-line YawtuneError.
    """
    by_macro = {m: (name, kind) for name, (m, kind, _) in MACROS.items()}
    out: dict = {}
    for lineno, line in enumerate(text.splitlines(), start=1):
        m = _DEFINE.match(line)
        if not m or m.group(1) not in by_macro:
            continue
        name, kind = by_macro[m.group(1)]
        raw = m.group(2).strip().strip("()")
        try:
            if kind == "float":
                out[name] = float(raw[:-1] if raw[-1:] in "fF" else raw)
            else:
                code = int(raw[:-1] if raw[-1:] in "lL" else raw)
                if kind == "int":
                    out[name] = code
                elif kind == "enum":
                    out[name] = {c: t for t, c in TILT_CODES.items()}[code]
                elif kind == "choice":
                    out[name] = CHOICES[name][code]
                elif name == "heading":
                    out[name] = {0: "relative", 1: "absolute"}[code]
                else:
                    out[name] = {0: False, 1: True}[code]
        except (ValueError, KeyError, IndexError):
            raise YawtuneError(f"{source}: line {lineno}: {m.group(1)} = {m.group(2)!r} is not a valid value") from None
    return out
