"""Parameters of the Konzept II filter (thesis §3.3, §4.2), with the thesis presets.

Units follow the firmware: every threshold is "per filter period", i.e. a change
accumulated between two runs of ``correct_yaw``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from ..errors import YawtuneError, read_toml

TILT_MODES = ("corrected", "thesis", "off")
HEADING_MODES = ("relative", "absolute")
TRUST_WEIGHTS = ("gyro", "mag")
SUM_DB_MODES = ("absolute", "signed")


@dataclass(frozen=True)
class FilterParams:
    """Everything that changes what the thesis filter computes.

    th_gyro    deg per period   criterion 1: |ΣΔΨ_gyro| must stay below it
    th_norm    G per period     criterion 2: Σ|ΔB| must stay below it
    th_diff    deg per period   criterion 3: |ΔΨ_mag − ΣΔΨ_gyro| must stay below it
    mean_size  samples          moving-average length of the magnetic heading (1 = off)
    period     samples          samples between two runs of correct_yaw (T_f)
    alpha_max  –                upper limit of α (the *Schwellwert* 0.1 of §4.2.2)
    trust_step –                trust increment per passed test
    tilt       corrected|thesis|off   tilt compensation of the magnetometer (§6)
    heading    relative|absolute      start at 0 (thesis) or at the first magnetic heading
    hold       bool             output the heading of the last period between periods

    Variants beyond the thesis (SPEC §10, docs/variants.md); every default is the plain
    filter of SPEC §3, bit for bit:
    bias_estimation bool        run-time gyro drift b, learned while the test passes:
                                b ← b + bias_gain·((ΣΔΨ_gyro − ΔΨ_mag) − b), |b| ≤ bias_max;
                                the gyro steps become ΣΔΨ_gyro − b (not-ready phases de-drift)
    bias_gain    – per period   low-pass gain of b (time constant ≈ period/bias_gain)
    bias_max     deg per period bound of |b|
    lag_align    bool           the gyro heading G passes the same mean filter: the magnetic
                                heading is taken as Ψ_mag + (G − mean(G)) in criterion 3,
                                Glg. 18 and the offset, so a turn is no disturbance
    guard        bool           worst-case guard: a correction may move Ψ away from the
                                (de-drifted) gyro heading by at most guard_rate per period;
                                each bounded correction is a trip (output guard_trips)
    guard_rate   deg per period the bound (0.05 = 0.5 deg/s at T_f = 100 ms)
    ref_criterion bool          criterion 4: the period's mean |B| and dip angle must stay
                                within th_ref_norm / th_ref_dip of a reference learned while
                                the test passes (VQF's magnetic disturbance test)
    th_ref_norm  G              allowed deviation of |B| from the reference
    th_ref_dip   deg            allowed deviation of the dip angle
    ref_gain     – per period   low-pass gain of the reference while undisturbed
    ref_timeout  periods        a deviation that lasts that long becomes the new reference
                                (0: never)
    mean_reset   bool           §5.3.1: a failed test empties the mean filter
    trust_weight gyro|mag       Glg. 18 scales α (gyro, the default) or, as §4.2.2 says,
                                the magnetometer's weight 1 − α by the trust
    sum_db       absolute|signed criterion 2 on Σ|ΔB| (default) or |ΣΔB| (signed changes)
    """

    th_gyro: float = 0.5
    th_norm: float = 0.1
    th_diff: float = 0.2
    mean_size: int = 100
    period: int = 10
    alpha_max: float = 0.1
    trust_step: float = 0.2
    tilt: str = "corrected"
    heading: str = "relative"
    hold: bool = False
    # -- variants beyond the thesis (SPEC §10); the defaults are the plain filter
    bias_estimation: bool = False
    bias_gain: float = 0.005
    bias_max: float = 0.05
    lag_align: bool = False
    guard: bool = False
    guard_rate: float = 0.05
    ref_criterion: bool = False
    th_ref_norm: float = 0.05
    th_ref_dip: float = 3.0
    ref_gain: float = 0.002
    ref_timeout: int = 0
    mean_reset: bool = False
    trust_weight: str = "gyro"
    sum_db: str = "absolute"
    # Not a filter parameter but part of a set's identity in tables and TOML.
    name: str = field(default="custom", compare=False)

    def __post_init__(self) -> None:
        # finite: an infinite threshold would also make every score table unprintable as JSON
        checks = [
            ("th_gyro", 0 < self.th_gyro < math.inf, "a finite number > 0 (1e9 disables the criterion)"),
            ("th_norm", 0 < self.th_norm < math.inf, "a finite number > 0 (1e9 disables the criterion)"),
            ("th_diff", 0 < self.th_diff < math.inf, "a finite number > 0 (1e9 disables the criterion)"),
            ("mean_size", 1 <= self.mean_size <= 100_000, "an integer from 1 to 100000"),
            ("period", 1 <= self.period <= 100_000, "an integer from 1 to 100000"),
            ("alpha_max", 0 <= self.alpha_max <= 1, "between 0 and 1"),
            ("trust_step", 0 < self.trust_step <= 1, "in (0, 1]"),
            ("bias_gain", 0 < self.bias_gain <= 1, "in (0, 1]"),
            ("bias_max", 0 <= self.bias_max < math.inf, "a finite number ≥ 0 (deg per period)"),
            ("guard_rate", 0 <= self.guard_rate < math.inf, "a finite number ≥ 0 (deg per period)"),
            ("th_ref_norm", 0 < self.th_ref_norm < math.inf, "a finite number > 0 (G)"),
            ("th_ref_dip", 0 < self.th_ref_dip < math.inf, "a finite number > 0 (deg)"),
            ("ref_gain", 0 <= self.ref_gain <= 1, "between 0 and 1"),
            ("ref_timeout", 0 <= self.ref_timeout <= 10_000_000, "an integer from 0 (never) to 10000000"),
        ]
        for name, ok, what in checks:
            if not ok:
                raise YawtuneError(f"parameter {name} = {getattr(self, name)!r} is out of range: it must be {what}")
        if self.tilt not in TILT_MODES:
            raise YawtuneError(f"parameter tilt = {self.tilt!r}: choose one of {', '.join(TILT_MODES)}")
        if self.heading not in HEADING_MODES:
            raise YawtuneError(f"parameter heading = {self.heading!r}: choose one of {', '.join(HEADING_MODES)}")
        if self.trust_weight not in TRUST_WEIGHTS:
            raise YawtuneError(f"parameter trust_weight = {self.trust_weight!r}: choose one of "
                               f"{', '.join(TRUST_WEIGHTS)}")
        if self.sum_db not in SUM_DB_MODES:
            raise YawtuneError(f"parameter sum_db = {self.sum_db!r}: choose one of {', '.join(SUM_DB_MODES)}")

    @property
    def variants_on(self) -> tuple[str, ...]:
        """The names of the variants (SPEC §10) this set switches on, in :data:`VARIANT_SWITCHES` order."""
        return tuple(name for name, off in VARIANT_SWITCHES.items() if getattr(self, name) != off)

    # -- construction -----------------------------------------------------------------
    @classmethod
    def preset(cls, name: str) -> FilterParams:
        try:
            return PRESETS[name]
        except KeyError:
            raise YawtuneError(f"unknown preset {name!r}: choose one of {', '.join(PRESETS)}") from None

    def replace(self, **changes: Any) -> FilterParams:
        unknown = set(changes) - set(PARAM_NAMES) - {"name"}
        if unknown:
            raise YawtuneError(
                f"unknown parameter {sorted(unknown)[0]!r}: the parameters are {', '.join(PARAM_NAMES)}"
            )
        return dataclasses.replace(self, **{k: _coerce(k, v) for k, v in changes.items()})

    def with_settings(self, settings: list[str]) -> FilterParams:
        """Apply ``name=value`` strings (the CLI's ``--set``)."""
        changes: dict[str, Any] = {}
        out = self
        for item in settings:
            name, sep, value = item.partition("=")
            if not sep or not name.strip():
                raise YawtuneError("write it as name=value, e.g. {settings} th_diff=0.3", param="settings",
                                   value=repr(item))
            changes[name.strip()] = value.strip()
            try:  # one at a time, so that the message names the offending setting
                out = out.replace(**{name.strip(): value.strip()})
            except YawtuneError as exc:
                raise YawtuneError(str(exc), param="settings", value=item.strip()) from None
        if not changes:
            return self
        return dataclasses.replace(out, name=f"{self.name}+set" if "name" not in changes else out.name)

    # -- TOML -------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str = "parameters") -> FilterParams:
        unknown = set(data) - set(PARAM_NAMES) - {"name"}
        if unknown:
            raise YawtuneError(
                f"{source}: unknown parameter {sorted(unknown)[0]!r}; the parameters are {', '.join(PARAM_NAMES)}"
            )
        base = cls.preset(data["preset"]) if "preset" in data else cls()
        return base.replace(**data)

    def to_toml(self) -> str:
        lines = ["# yawtune filter parameters (thresholds are per filter period)", "[filter]"]
        for k, v in self.to_dict().items():
            if isinstance(v, bool):
                lines.append(f"{k} = {'true' if v else 'false'}")
            elif isinstance(v, str):
                lines.append(f'{k} = "{v}"')
            else:
                lines.append(f"{k} = {v!r}")
        return "\n".join(lines) + "\n"

    def to_c_header(self, sample_time_ms: int = 10) -> str:
        """The set as the ``#define``s of the firmware's ``yaw_filter.h`` (units in comments,
        period and mean size in samples; see :mod:`yawtune.filters.header`)."""
        from .header import c_header

        return c_header(self, sample_time_ms)

    @classmethod
    def from_toml(cls, path: str | Path) -> FilterParams:
        path = Path(path)
        data = read_toml(path, "parameter")
        table = data.get("filter", data)
        if not isinstance(table, dict):
            raise YawtuneError(f"{path}: expected a [filter] table of parameters")
        table = {k: v for k, v in table.items() if not isinstance(v, dict)}
        try:
            params = cls.from_dict(table, source=str(path))
        except YawtuneError as exc:
            msg = str(exc)
            raise YawtuneError(msg if msg.startswith(f"{path}:") else f"{path}: {msg}") from None
        if "name" not in table:
            params = dataclasses.replace(params, name=path.stem)
        return params


PARAM_NAMES = tuple(f.name for f in fields(FilterParams) if f.name != "name")
_INT_PARAMS = {"mean_size", "period", "ref_timeout"}
_BOOL_PARAMS = {"hold", "bias_estimation", "lag_align", "guard", "ref_criterion", "mean_reset"}
_STR_PARAMS = {"tilt", "heading", "name", "trust_weight", "sum_db"}

# The variants' switches (SPEC §10) and their "off" value (the plain filter of SPEC §3).
VARIANT_SWITCHES: dict[str, Any] = {
    "bias_estimation": False, "lag_align": False, "guard": False, "ref_criterion": False,
    "mean_reset": False, "trust_weight": "gyro", "sum_db": "absolute",
}
# The "on" value of each switch.
VARIANT_ON: dict[str, Any] = {
    "bias_estimation": True, "lag_align": True, "guard": True, "ref_criterion": True,
    "mean_reset": True, "trust_weight": "mag", "sum_db": "signed",
}
# Each variant's own parameters (tuned with it).
VARIANT_PARAMS: dict[str, tuple[str, ...]] = {
    "bias_estimation": ("bias_gain", "bias_max"), "guard": ("guard_rate",),
    "ref_criterion": ("th_ref_norm", "th_ref_dip", "ref_gain", "ref_timeout"),
}

# --- catalogue entries for the variants' fields (for filters/params.py's parameter
# catalogue of the `params` command, when that is merged): unit, range, meaning, section.
VARIANT_CATALOGUE: dict[str, dict[str, str]] = {
    "bias_estimation": {"unit": "bool", "range": "true|false", "section": "SPEC §10, thesis §6.2",
                        "meaning": "run-time gyro drift, learned while the test passes, de-drifts the gyro"},
    "bias_gain": {"unit": "– per period", "range": "(0, 1]", "section": "SPEC §10",
                  "meaning": "low-pass gain of the gyro drift estimate"},
    "bias_max": {"unit": "deg per period", "range": "≥ 0", "section": "SPEC §10",
                 "meaning": "bound of the gyro drift estimate"},
    "lag_align": {"unit": "bool", "range": "true|false", "section": "SPEC §10, thesis §5.3.1",
                  "meaning": "gyro heading through the same mean filter before comparison and offset"},
    "guard": {"unit": "bool", "range": "true|false", "section": "SPEC §10, thesis §5.4.2",
              "meaning": "worst-case guard: bound the magnetic correction per period, count trips"},
    "guard_rate": {"unit": "deg per period", "range": "≥ 0", "section": "SPEC §10",
                   "meaning": "largest departure from the gyro heading per period"},
    "ref_criterion": {"unit": "bool", "range": "true|false", "section": "SPEC §10",
                      "meaning": "criterion 4: |B| and dip against a reference learned while undisturbed"},
    "th_ref_norm": {"unit": "G", "range": "> 0", "section": "SPEC §10",
                    "meaning": "allowed deviation of |B| from its reference"},
    "th_ref_dip": {"unit": "deg", "range": "> 0", "section": "SPEC §10",
                   "meaning": "allowed deviation of the dip angle from its reference"},
    "ref_gain": {"unit": "– per period", "range": "[0, 1]", "section": "SPEC §10",
                 "meaning": "low-pass gain of the reference field while undisturbed"},
    "ref_timeout": {"unit": "periods", "range": "0 (never) … 10000000", "section": "SPEC §10",
                    "meaning": "a deviation lasting this long becomes the new reference"},
    "mean_reset": {"unit": "bool", "range": "true|false", "section": "SPEC §10, thesis §5.3.1",
                   "meaning": "a failed test empties the mean filter"},
    "trust_weight": {"unit": "–", "range": "gyro|mag", "section": "SPEC §10, thesis §4.2.2, Glg. 18",
                     "meaning": "which weight of Glg. 18 the trust scales"},
    "sum_db": {"unit": "–", "range": "absolute|signed", "section": "SPEC §3, §10",
               "meaning": "criterion 2 on the sum of absolute or of signed changes of |B|"},
}


def _coerce(name: str, value: Any) -> Any:
    try:
        if name in _STR_PARAMS:
            return str(value)
        if name in _BOOL_PARAMS:
            if isinstance(value, str):
                if value.lower() in ("1", "true", "yes", "on"):
                    return True
                if value.lower() in ("0", "false", "no", "off"):
                    return False
                raise ValueError(value)
            return bool(value)
        if name in _INT_PARAMS:
            f = float(value)
            if f != int(f):
                raise ValueError(value)
            return int(f)
        return float(value)
    except (TypeError, ValueError):
        raise YawtuneError(f"parameter {name} = {value!r} is not a valid value") from None


# Thesis threshold sets; mean_size 100 as chosen in §5.2.1.
PRESETS: dict[str, FilterParams] = {
    "tab3": FilterParams(th_gyro=0.2, th_norm=0.5, th_diff=0.1, name="tab3"),
    "tab4": FilterParams(th_gyro=0.5, th_norm=0.1, th_diff=0.2, name="tab4"),
    "tab5": FilterParams(th_gyro=0.5, th_norm=0.3, th_diff=1.5, name="tab5"),
    "tab6": FilterParams(th_gyro=0.2, th_norm=0.3, th_diff=0.85, name="tab6"),
}
PRESET_SOURCES = {
    "tab3": "example values, thesis §4.2.2 (Tab. 3)",
    "tab4": "tests without quadrocopter, §5.2 (Tab. 4)",
    "tab5": "restricted quadrocopter operation, §5.3 (Tab. 5)",
    "tab6": "free flight, §5.4 (Tab. 6)",
}
