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
        ]
        for name, ok, what in checks:
            if not ok:
                raise YawtuneError(f"parameter {name} = {getattr(self, name)!r} is out of range: it must be {what}")
        if self.tilt not in TILT_MODES:
            raise YawtuneError(f"parameter tilt = {self.tilt!r}: choose one of {', '.join(TILT_MODES)}")
        if self.heading not in HEADING_MODES:
            raise YawtuneError(f"parameter heading = {self.heading!r}: choose one of {', '.join(HEADING_MODES)}")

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
_INT_PARAMS = {"mean_size", "period"}
_BOOL_PARAMS = {"hold"}
_STR_PARAMS = {"tilt", "heading", "name"}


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
