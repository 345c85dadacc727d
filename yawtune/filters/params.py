"""Parameters of the Konzept II filter (thesis §3.3, §4.2), with the thesis presets.

Units follow the firmware: every threshold is "per filter period", i.e. a change
accumulated between two runs of ``correct_yaw``, and ``mean_size``/``period`` count samples
— at the log's own rate. With ``timing = "seconds"`` (the rate-aware parameters) they are given in
seconds and per second instead, and :meth:`FilterParams.at_rate` converts such a set for a
log's sample rate into the samples set the kernels run (the rules and their table:
:mod:`yawtune.filters.timing`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from ..errors import YawtuneError, read_toml
from .timing import FIRMWARE_RATE_HZ, IN_SECONDS, TIMINGS, changes_at_rate, changes_in_seconds

TILT_MODES = ("corrected", "thesis", "off")
HEADING_MODES = ("relative", "absolute")
TRUST_WEIGHTS = ("gyro", "mag")
SUM_DB_MODES = ("absolute", "signed")
BLEND_MODES = ("thesis", "time_constant")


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

    Variants beyond the thesis (design §10, docs/variants.md); every default is the plain
    filter of design §3, bit for bit:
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
    blend        thesis|time_constant  the correction: Glg. 18/19 per period (thesis) or, per
                                sample, Ψ ← Ψ + Δψ_gyro − b/period + w·(dt/τ)·wrap(Ψ_mag_raw + offset − Ψ)
                                (the time-constant blend; dt the log's median sample time)
    tau_mag      s              time_constant: the time constant τ of the magnetometer's pull
                                (≥ 0.1 s, and at least the log's sample time: dt/τ ≤ 1)
    gate         bool           time_constant: the plausibility test gates the pull (w = 1 only
                                while the latest test passed; else w = 1 always)
    timing       samples|seconds the units above (samples, the default: the thesis's, at the
                                log's own rate) or seconds and per second, converted for
                                each log's rate by :meth:`at_rate` (the table of units and
                                conversions: :mod:`yawtune.filters.timing`)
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
    # -- variants beyond the thesis (design §10); the defaults are the plain filter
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
    blend: str = "thesis"
    tau_mag: float = 20.0
    gate: bool = False
    # the units of the counts and thresholds (the rate-aware parameters); "samples" is the thesis filter
    timing: str = "samples"
    # Not a filter parameter but part of a set's identity in tables and TOML.
    name: str = field(default="custom", compare=False)

    def __post_init__(self) -> None:
        # the ranges are the catalogue's (PARAMETERS), so `yawtune params` shows what is checked
        specs = PARAMETERS if self.timing != "seconds" else SECONDS_PARAMETERS
        for spec in specs.values():
            spec.check(getattr(self, spec.name))
        if not self.name.isprintable():  # a row label of every table, a line of the TOML
            raise YawtuneError(f"parameter set name {self.name!r} has a line break or another control character: "
                               "give a name on one line")

    @functools.cached_property
    def variants_on(self) -> tuple[str, ...]:
        """The names of the variants (design §10) this set switches on, in :data:`VARIANT_SWITCHES` order
        (worked out once per set: the emulator's firmware asks on every filter period)."""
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
        base = self
        if "timing" in changes:  # a switch of the units keeps the set's meaning at the firmware's 100 Hz
            timing = _coerce("timing", changes.pop("timing"))
            PARAMETERS["timing"].check(timing)
            if timing != self.timing:
                base = self.at_rate(FIRMWARE_RATE_HZ) if timing == "samples" else self.in_seconds()
        if not changes:
            return base
        return dataclasses.replace(base, **{k: _coerce(k, v, base.timing) for k, v in changes.items()})

    # -- timing (the rate-aware parameters) --------------------------------------------
    def at_rate(self, rate_hz: float) -> FilterParams:
        """The samples set the kernels run on a log sampled at ``rate_hz`` Hz: a set with
        ``timing = "seconds"`` converted by :data:`~yawtune.filters.timing.TIMING_RULES`; a
        samples set as it is (the thesis's meaning, per sample and per period at the log's
        own rate, whatever the rate). A count that rounds to 0 samples, or a value out of
        its range once converted, is a YawtuneError naming the parameter and the rate."""
        if self.timing == "samples":
            return self
        changes = changes_at_rate(self, float(rate_hz), PARAMETERS, SECONDS_PARAMETERS)
        try:
            return dataclasses.replace(self, **changes)
        except YawtuneError as exc:
            raise YawtuneError(f"{exc} (converted from seconds at {float(rate_hz):.6g} Hz)") from None

    def in_seconds(self, rate_hz: float = FIRMWARE_RATE_HZ) -> FilterParams:
        """This set with ``timing = "seconds"``, meaning at ``rate_hz`` what it means there in
        samples (the inverse of :meth:`at_rate`, values rounded to 12 significant digits as a
        person writes them): ``PRESETS["tab4"].in_seconds()`` has th_gyro 5 deg/s, mean_size
        1 s, period 0.1 s, and its :meth:`at_rate` (100) is tab4 again, bit for bit."""
        if self.timing == "seconds":
            return self
        return dataclasses.replace(self, **changes_in_seconds(self, float(rate_hz)))

    def for_times(self, t, source: str | None = None) -> FilterParams:
        """The set the kernels run on a log with sample times ``t`` (n,) s: a seconds set
        :meth:`at_rate` the log's rate (:func:`yawtune.geometry.sample_rate`, the median step
        of ``t``); a samples set as it is. Where a set meets a log's sensor steps
        (``filters.run_filter``, ``filters.batch.BatchEvaluator``) it goes through here.
        ``source`` (the log's name) leads a refusal's message."""
        if self.timing == "samples":
            return self
        from ..geometry import sample_rate

        lead = "" if source is None else f"{source}: "
        if len(t) < 2:
            raise YawtuneError(f"{lead}a set in seconds needs the log's sample rate, and a log of fewer than two "
                               "samples has none: use a set in samples (timing = \"samples\")")
        try:
            return self.at_rate(sample_rate(t))
        except YawtuneError as exc:
            raise YawtuneError(f"{lead}{exc}") from None

    def with_settings(self, settings: list[str]) -> FilterParams:
        """Apply ``name=value`` strings (the CLI's ``--set``)."""
        changes: dict[str, Any] = {}
        out = self
        # timing first: the values given beside it are in its units, wherever it stands
        settings = sorted(settings, key=lambda item: item.partition("=")[0].strip() != "timing")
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

    def require_samples(self) -> None:
        """A YawtuneError when this set is in seconds: the kernels count samples, and a set
        in seconds means nothing without a log's rate (convert it with :meth:`for_times`)."""
        if self.timing != "samples":
            raise YawtuneError(f"parameter set {self.name!r} is in seconds (timing = \"seconds\"): convert it for the "
                               "log's sample rate first, with params.for_times(t) or params.at_rate(rate_hz)")

    # -- TOML -------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Every field; ``timing`` only when it is "seconds", so that a samples set (every
        set written before the rate-aware parameters) reads and writes as before, in JSON, TOML and sidecars."""
        return {f.name: getattr(self, f.name) for f in fields(self)
                if not (f.name == "timing" and self.timing == "samples")}

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str = "parameters") -> FilterParams:
        unknown = set(data) - set(PARAM_NAMES) - {"name"}
        if unknown:
            raise YawtuneError(
                f"{source}: unknown parameter {sorted(unknown)[0]!r}; the parameters are {', '.join(PARAM_NAMES)}"
            )
        base = cls.preset(data["preset"]) if "preset" in data else cls()
        return base.replace(**data)

    def to_toml(self, annotated: bool = False) -> str:
        """The set as the ``[filter]`` table that :meth:`from_toml` reads; ``annotated``: each
        parameter with a comment line (unit, valid values, meaning, thesis section), for
        editing by hand."""
        seconds = self.timing == "seconds"
        head = ("# yawtune filter parameters (timing = \"seconds\": mean_size and period in s, thresholds per "
                "second; converted for each log's sample rate)" if seconds else
                "# yawtune filter parameters (thresholds are per filter period)")
        lines = [head, "[filter]"]
        specs = SECONDS_PARAMETERS if seconds else PARAMETERS
        items = self.to_dict()
        if annotated and "timing" not in items:  # shown for editing, where it can be switched
            items = {**{k: v for k, v in items.items() if k != "name"}, "timing": self.timing, "name": self.name}
        for k, v in items.items():
            spec = specs.get(k)
            if annotated and spec is not None:
                lines.append(f"# {k} [{spec.unit}; {spec.valid}]: {spec.meaning}; {spec.source}")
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
        # a table inside [filter] (or, without [filter], any table) holds no parameter: its
        # values would be ignored without a word
        nested = next((k for k, v in table.items() if isinstance(v, dict)), None)
        if nested is not None:
            where = f"[filter.{nested}]" if "filter" in data else f"[{nested}]"
            raise YawtuneError(f"{path}: {where} is a table, not a parameter; write the parameters as keys of "
                               "[filter], e.g. th_gyro = 0.5")
        try:
            params = cls.from_dict(table, source=str(path))
        except YawtuneError as exc:
            msg = str(exc)
            raise YawtuneError(msg if msg.startswith(f"{path}:") else f"{path}: {msg}") from None
        if "name" not in table:
            try:
                params = dataclasses.replace(params, name=path.stem)
            except YawtuneError as exc:
                raise YawtuneError(f"{str(path)!r}: {exc}; rename the file or give name = \"…\" in it") from None
        return params


PARAM_NAMES = tuple(f.name for f in fields(FilterParams) if f.name != "name")


@dataclass(frozen=True)
class ParamSpec:
    """What a person needs to know about one parameter of :class:`FilterParams`.

    unit      the unit ("deg/period": accumulated over one filter period of ``period``
              samples; "-": a plain number; "choice"/"bool" for the settings)
    valid     the valid values as a person reads them ("> 0", "1 … 100000", "0 … 1")
    meaning   one line: what it does
    section   where it comes from in the thesis (or "yawtune" for a yawtune decision)
    low, high the numeric range checked (inclusive unless ``open_low``/``open_high``)
    must      how the range is said in the error message
    choices   the allowed values of a setting
    """

    name: str
    unit: str
    valid: str
    meaning: str
    section: str
    low: float | None = None
    high: float | None = None
    open_low: bool = False
    open_high: bool = False
    must: str = ""
    choices: tuple[str, ...] = ()

    @property
    def source(self) -> str:
        return "a yawtune setting, not in the thesis" if self.section == "yawtune" else f"thesis {self.section}"

    def ok(self, value) -> bool:
        if self.choices:
            return value in self.choices
        if self.low is None:
            return True
        above = value > self.low if self.open_low else value >= self.low
        below = value < self.high if self.open_high else value <= self.high
        return bool(above and below)

    def check(self, value) -> None:
        """Raise the one-line YawtuneError for a value outside the valid range."""
        if self.ok(value):
            return
        if self.choices:
            raise YawtuneError(f"parameter {self.name} = {value!r}: choose one of {', '.join(self.choices)}")
        raise YawtuneError(f"parameter {self.name} = {value!r} is out of range: it must be {self.must}")


#: The shortest tau_mag (s): the pull moves the heading by dt/tau_mag of its distance to the
#: magnetic heading per sample, which overshoots beyond 1 and diverges beyond 2 (a pull of
#: 1e-9 s turned a replay's heading into noise); 0.1 s keeps dt/tau_mag ≤ 1 down to 10 Hz
#: logs, and the filter refuses a log whose sample time is longer than tau_mag.
TAU_MAG_MIN = 0.1


_THRESHOLD = dict(low=0.0, high=math.inf, open_low=True, open_high=True, valid="> 0 (1e9: off)",
                  # finite: an infinite threshold would also make every score table unprintable as JSON
                  must="a finite number > 0 (1e9 disables the criterion)")
#: The parameter catalogue, in the order of :class:`FilterParams`: one source for
#: ``yawtune params``, the ranges :meth:`FilterParams.__post_init__` checks and the tuner's units.
PARAMETERS: dict[str, ParamSpec] = {p.name: p for p in (
    ParamSpec("th_gyro", "deg/period", meaning="criterion 1: the gyro's heading change |ΣΔΨ_gyro| in one period "
              "must stay below it (turning fast: no magnetic correction)", section="§3.3, §4.2.2, Tab. 3",
              **_THRESHOLD),
    ParamSpec("th_norm", "G/period", meaning="criterion 2: the change of the field Σ|ΔB| in one period must stay "
              "below it (a disturbance changes the field)", section="§3.3, §4.2.2, Tab. 3", **_THRESHOLD),
    ParamSpec("th_diff", "deg/period", meaning="criterion 3: the magnetic and the gyro heading change may differ "
              "by less than it, |ΔΨ_mag − ΣΔΨ_gyro|", section="§3.3, §4.2.2, Tab. 3", **_THRESHOLD),
    ParamSpec("mean_size", "samples", "1 … 100000", "length of the moving average of the magnetic heading "
              "(1 = off); the filter is not ready until it has run once through", "§4.2.1, §5.2.1",
              low=1, high=100_000, must="an integer from 1 to 100000"),
    ParamSpec("period", "samples", "1 … 100000", "samples between two runs of correct_yaw(), the filter period "
              "T_f the thresholds are per", "§4.2.2", low=1, high=100_000, must="an integer from 1 to 100000"),
    ParamSpec("alpha_max", "-", "0 … 1", "upper limit of the weight α of the magnetic heading (Glg. 19, the "
              "Schwellwert 0.1)", "§4.2.2", low=0.0, high=1.0, must="between 0 and 1"),
    ParamSpec("trust_step", "-", "(0, 1]", "the trust factor's increment per passed test (0.2: full trust "
              "after five)", "§4.2.2", low=0.0, high=1.0, open_low=True, must="in (0, 1]"),
    ParamSpec("tilt", "choice", " | ".join(TILT_MODES), "tilt compensation of the magnetometer: corrected, "
              "thesis (Glg. 16/17 as printed, roll and pitch exchanged: erratum) or off", "§2.6, §4.2.1",
              choices=TILT_MODES),
    ParamSpec("heading", "choice", " | ".join(HEADING_MODES), "start at 0° as the thesis plots it (relative) "
              "or at the first magnetic heading (absolute)", "yawtune", choices=HEADING_MODES),
    ParamSpec("hold", "bool", "true | false", "between two periods: hold the last period's heading (true) or "
              "propagate it with the gyro (false)", "yawtune"),
    # the variants beyond the thesis (design §10, docs/variants.md); their defaults are the plain filter
    ParamSpec("bias_estimation", "bool", "true | false", "variant: the gyro drift, learned while the test passes, "
              "de-drifts the gyro in the not-ready phases", "§6.2 (yawtune variant)"),
    ParamSpec("bias_gain", "-/period", "(0, 1]", "bias_estimation: low-pass gain of the gyro drift estimate",
              "§6.2 (yawtune variant)", low=0.0, high=1.0, open_low=True, must="in (0, 1]"),
    ParamSpec("bias_max", "deg/period", ">= 0", "bias_estimation: bound of the gyro drift estimate",
              "§6.2 (yawtune variant)", low=0.0, high=math.inf, open_high=True,
              must="a finite number ≥ 0 (deg per period)"),
    ParamSpec("lag_align", "bool", "true | false", "variant: the gyro heading through the same mean filter before "
              "it is compared and before the offset is set", "§5.3.1 (yawtune variant)"),
    ParamSpec("guard", "bool", "true | false", "variant: worst-case guard, bounds the departure from the gyro "
              "heading per period and counts its trips", "§5.4.2 (yawtune variant)"),
    ParamSpec("guard_rate", "deg/period", ">= 0", "guard: largest departure from the unfiltered heading per period",
              "§5.4.2 (yawtune variant)", low=0.0, high=math.inf, open_high=True,
              must="a finite number ≥ 0 (deg per period)"),
    ParamSpec("ref_criterion", "bool", "true | false", "variant: criterion 4, |B| and dip against a reference "
              "learned while undisturbed (as VQF)", "§6.2 (yawtune variant)"),
    ParamSpec("th_ref_norm", "G", "> 0", "ref_criterion: allowed deviation of |B| from its reference",
              "§6.2 (yawtune variant)", low=0.0, high=math.inf, open_low=True, open_high=True,
              must="a finite number > 0 (G)"),
    ParamSpec("th_ref_dip", "deg", "> 0", "ref_criterion: allowed deviation of the dip angle from its reference",
              "§6.2 (yawtune variant)", low=0.0, high=math.inf, open_low=True, open_high=True,
              must="a finite number > 0 (deg)"),
    ParamSpec("ref_gain", "-/period", "0 … 1", "ref_criterion: low-pass gain of the reference while undisturbed",
              "§6.2 (yawtune variant)", low=0.0, high=1.0, must="between 0 and 1"),
    ParamSpec("ref_timeout", "periods", "0 … 10000000", "ref_criterion: a deviation lasting this long becomes the "
              "new reference (0 = never)", "§6.2 (yawtune variant)", low=0, high=10_000_000,
              must="an integer from 0 (never) to 10000000"),
    ParamSpec("mean_reset", "bool", "true | false", "reading of §5.3.1: a failed test empties the mean filter "
              "(the code only waits for N new samples)", "§5.3.1"),
    ParamSpec("trust_weight", "choice", " | ".join(TRUST_WEIGHTS), "which weight of Glg. 18 the trust scales: the "
              "gyro's α (as printed) or the magnetometer's 1 − α (§4.2.2)", "§4.2.2, Glg. 18",
              choices=TRUST_WEIGHTS),
    ParamSpec("sum_db", "choice", " | ".join(SUM_DB_MODES), "criterion 2 sums absolute "
              "(a yawtune decision, design §3) or signed changes of |B|", "§4.2.2", choices=SUM_DB_MODES),
    ParamSpec("blend", "choice", " | ".join(BLEND_MODES), "variant: the correction, Glg. 18/19 every period "
              "(thesis) or a per-sample pull towards the raw magnetic heading with time constant tau_mag "
              "(time_constant)", "Glg. 18/19 (yawtune variant, design §10)", choices=BLEND_MODES),
    ParamSpec("tau_mag", "s", f"≥ {TAU_MAG_MIN:g}", "blend=time_constant: time constant of the magnetometer's "
              "pull on the heading (dt/tau_mag per sample; at least one sample time, else the pull overshoots "
              "and the heading diverges)", "Glg. 18/19 (yawtune variant, design §10)", low=TAU_MAG_MIN,
              high=math.inf, open_high=True,
              must=f"a finite number ≥ {TAU_MAG_MIN:g} s (the sample time of a 10 Hz log: a shorter one "
                   "pulls the heading past the magnetic one every sample, and it diverges)"),
    ParamSpec("gate", "bool", "true | false", "blend=time_constant: the magnetometer pulls only while the "
              "latest plausibility test passed (ignored with blend=thesis)", "§4.2.2 (yawtune variant, design §10)"),
    ParamSpec("timing", "choice", " | ".join(TIMINGS), "units of mean_size, period and the thresholds: samples and "
              "per period at the log's own rate (the thesis), or seconds and per second, converted for each log's "
              "sample rate", "yawtune", choices=TIMINGS),
)}
assert tuple(PARAMETERS) == PARAM_NAMES, "every FilterParams field has its entry in PARAMETERS"


#: The catalogue of a set with ``timing = "seconds"``: the entries whose unit has a time in
#: it in seconds, with their own valid ranges (:data:`~yawtune.filters.timing.IN_SECONDS`).
SECONDS_PARAMETERS: dict[str, ParamSpec] = PARAMETERS | {
    name: dataclasses.replace(PARAMETERS[name], **kw) for name, kw in IN_SECONDS.items()}

_INT_PARAMS = {"mean_size", "period", "ref_timeout"}
_BOOL_PARAMS = {"hold", "bias_estimation", "lag_align", "guard", "ref_criterion", "mean_reset", "gate"}
_STR_PARAMS = {"tilt", "heading", "name", "trust_weight", "sum_db", "blend", "timing"}

# The variants' switches (design §10) and their "off" value (the plain filter of design §3).
VARIANT_SWITCHES: dict[str, Any] = {
    "bias_estimation": False, "lag_align": False, "guard": False, "ref_criterion": False,
    "mean_reset": False, "trust_weight": "gyro", "sum_db": "absolute", "blend": "thesis",
}
# The "on" value of each switch.
VARIANT_ON: dict[str, Any] = {
    "bias_estimation": True, "lag_align": True, "guard": True, "ref_criterion": True,
    "mean_reset": True, "trust_weight": "mag", "sum_db": "signed", "blend": "time_constant",
}
# Each variant's own parameters (tuned with it).
VARIANT_PARAMS: dict[str, tuple[str, ...]] = {
    "bias_estimation": ("bias_gain", "bias_max"), "guard": ("guard_rate",),
    "ref_criterion": ("th_ref_norm", "th_ref_dip", "ref_gain", "ref_timeout"),
    "blend": ("tau_mag", "gate"),
}



#: A number as a person writes it: digits, a point, an exponent; inf and nan (refused by
#: the range checks with their own message). Python's float() also takes "1_0" (10) and
#: "٣" (Arabic-Indic 3), which a user never meant as numbers.
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?(?:inf|infinity|nan)", re.IGNORECASE)
_TRUE, _FALSE = ("1", "true", "yes", "on"), ("0", "false", "no", "off")


def parse_number(text: str) -> float:
    """``text`` as a float, in the plain decimal syntax of :data:`_NUMBER` (ValueError else)."""
    text = text.strip()
    if not _NUMBER.fullmatch(text):
        raise ValueError(text)
    return float(text)


def _is_bool(value: Any) -> bool:
    import numpy as np

    return isinstance(value, (bool, np.bool_))


def _is_number(value: Any) -> bool:
    import numbers

    return isinstance(value, numbers.Real) and not _is_bool(value)


def _coerce(name: str, value: Any, timing: str = "samples") -> Any:
    """``value`` (a string from ``--set``/``--param``, or a TOML or Optuna value) as the type of
    parameter ``name``. A TOML ``true`` is no number and a ``1`` no boolean: each is refused,
    as are an integer parameter beyond what it holds (``inf``, ``1e999``) and a string that
    only Python reads as a number (``1_0``). The counts (mean_size, period, ref_timeout) are
    integers with ``timing = "samples"`` only; in seconds they are numbers."""
    integer = name in _INT_PARAMS and timing != "seconds"
    kind = ("a string" if name in _STR_PARAMS else "true or false" if name in _BOOL_PARAMS
            else "an integer" if integer else "a number")
    given = ("true" if value else "false") if _is_bool(value) else repr(value)  # as TOML writes it
    bad = YawtuneError(f"parameter {name} = {given} is not a valid value: give {kind}")
    if name in _STR_PARAMS:
        if not isinstance(value, str):
            raise bad
        return value
    if name in _BOOL_PARAMS:
        if _is_bool(value):
            return bool(value)
        if isinstance(value, str) and value.strip().lower() in _TRUE + _FALSE:
            return value.strip().lower() in _TRUE
        raise bad
    if isinstance(value, str):
        try:
            value = parse_number(value)
        except ValueError:
            raise bad from None
    elif not _is_number(value):
        raise bad
    if integer:
        f = float(value)
        if not math.isfinite(f):
            raise YawtuneError(f"parameter {name} = {given} is out of range: it must be {PARAMETERS[name].must}")
        if f != int(f):
            raise bad
        return int(f)
    return float(value)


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
