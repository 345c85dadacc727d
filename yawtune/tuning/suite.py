"""The emulated suite the tuner trains and is held out on by default."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..errors import YawtuneError

if TYPE_CHECKING:  # pandas: not for `yawtune study list`
    from ..log import Log


SPLIT_TRAIN = "train"
SPLIT_HELDOUT_SEEDS = "held-out seeds"
SPLIT_HELDOUT_SCENARIOS = "held-out scenarios"
SPLIT_HELDOUT = "held-out"


@dataclass(frozen=True)
class SuiteDefinition:
    """An emulated suite: every scenario × every seed, split for generalisation.

    scenarios          emulator scenario names (``yawtune scenarios``)
    train_seeds        seeds the study is tuned on
    heldout_seeds      seeds of the same scenarios the study never sees
    holdout_scenarios  scenarios held out entirely (all their seeds, train and held-out)
    duration           s per log; None = each scenario's own duration
    """

    name: str
    scenarios: tuple[str, ...]
    train_seeds: tuple[int, ...]
    heldout_seeds: tuple[int, ...]
    holdout_scenarios: tuple[str, ...] = ()
    duration: float | None = None

    def members(self) -> list[tuple[str, int, str]]:
        """[(scenario, seed, split)] in a fixed order."""
        out = []
        for sc in self.scenarios:
            if sc in self.holdout_scenarios:
                out += [(sc, s, SPLIT_HELDOUT_SCENARIOS) for s in self.train_seeds + self.heldout_seeds]
            else:
                out += [(sc, s, SPLIT_TRAIN) for s in self.train_seeds]
                out += [(sc, s, SPLIT_HELDOUT_SEEDS) for s in self.heldout_seeds]
        return out

    def to_json(self) -> dict:
        return {"name": self.name, "scenarios": list(self.scenarios), "train_seeds": list(self.train_seeds),
                "heldout_seeds": list(self.heldout_seeds), "holdout_scenarios": list(self.holdout_scenarios),
                "duration_s": self.duration}

    def describe(self) -> str:
        train_sc = [s for s in self.scenarios if s not in self.holdout_scenarios]
        dur = "each scenario's own duration" if self.duration is None else f"{self.duration:g} s each"
        lines = [f"suite {self.name!r}: {len(train_sc)} scenarios × train seeds {_seq(self.train_seeds)}, "
                 f"held out: seeds {_seq(self.heldout_seeds)}"
                 + (f" and scenarios {', '.join(self.holdout_scenarios)}" if self.holdout_scenarios else "")
                 + f"; {dur}",
                 "  scenarios: " + ", ".join(train_sc)]
        return "\n".join(lines)

    def with_changes(self, *, scenarios=None, train_seeds=None, heldout_seeds=None, holdout=None,
                     duration=None) -> SuiteDefinition:
        s = self
        if scenarios:
            s = dataclasses.replace(s, scenarios=tuple(scenarios))
        if train_seeds is not None:
            s = dataclasses.replace(s, train_seeds=tuple(train_seeds))
        if heldout_seeds is not None:
            s = dataclasses.replace(s, heldout_seeds=tuple(heldout_seeds))
        if holdout:
            s = dataclasses.replace(s, holdout_scenarios=tuple(holdout))
        if duration is not None:
            if not (duration > 0 and math.isfinite(duration)):
                raise YawtuneError("must be a positive number of seconds", param="duration", value=duration)
            s = dataclasses.replace(s, duration=float(duration))
        s.check()
        return s

    def check(self) -> None:
        if not self.scenarios:
            raise YawtuneError(f"suite {self.name!r} has no scenarios")
        for param, seeds in (("train_seeds", self.train_seeds), ("heldout_seeds", self.heldout_seeds)):
            bad = next((x for x in seeds if isinstance(x, bool) or not isinstance(x, int) or x < 0), None)
            if bad is not None:  # here, under the option's own name, not as the emulator's --seed later
                raise YawtuneError("a seed must be a non-negative integer", param=param, value=repr(bad))
        # a scenario or seed given twice is one log counted twice in the mean (and one fold of the CV)
        for param, values in (("scenarios", self.scenarios), ("train_seeds", self.train_seeds),
                              ("heldout_seeds", self.heldout_seeds), ("holdout", self.holdout_scenarios)):
            twice = next((v for k, v in enumerate(values) if v in values[:k]), None)
            if twice is not None:
                raise YawtuneError("is given twice; each log counts once: give it once", param=param,
                                   value=repr(twice) if isinstance(twice, str) else twice)
        if not self.train_seeds:
            raise YawtuneError(f"suite {self.name!r}: give at least one training seed")
        both = set(self.train_seeds) & set(self.heldout_seeds)
        if both:
            raise YawtuneError(f"suite {self.name!r}: seed {sorted(both)[0]} is both a training and a held-out seed")
        unknown = [s for s in self.holdout_scenarios if s not in self.scenarios]
        if unknown:
            raise YawtuneError(f"not a scenario of the suite; it has {', '.join(self.scenarios)}",
                               param="holdout", value=repr(unknown[0]))
        if len(self.holdout_scenarios) >= len(set(self.scenarios)):
            raise YawtuneError("{holdout} names every scenario: nothing would be left to train on", param="holdout")


def _seq(xs) -> str:
    return ",".join(str(x) for x in xs) if xs else "none"


#: The default suite: every experiment of the thesis (design §8) as emulated, three
#: training seeds and two held-out seeds, each scenario at its own duration.
THESIS_SUITE = SuiteDefinition(
    name="thesis",
    scenarios=("noise_mean_filter", "static", "static_strong_drift", "static_magnet", "rotations",
               "rotations_magnet", "quad_unfiltered_control", "quad_static", "quad_tools",
               "quad_external_turns", "quad_calibration", "flight_static", "flight", "gyro_drift",
               "motor_noise"),
    train_seeds=(1, 2, 3),
    heldout_seeds=(101, 102),
)
SUITES = {"thesis": THESIS_SUITE}


def get_suite(name: str) -> SuiteDefinition:
    try:
        return SUITES[name]
    except KeyError:
        raise YawtuneError(f"unknown suite {name!r}: choose {', '.join(SUITES)}") from None


_EMULATED: dict[tuple, Log] = {}


def emulated_log(scenario: str, seed: int, duration: float | None) -> Log:
    """The emulated log of one scenario and seed, built once per process (cached).

    Emulating in memory (rather than reading ``logs/``) keeps the suite exactly
    reproducible from its definition, needs no files, and the default suite's logs
    take a fraction of a second each; worker processes inherit them from the parent
    (fork) or emulate them once at start (spawn)."""
    return emulated_logs([(scenario, seed, duration)])[0]


def emulated_logs(members, on_log=None) -> list[Log]:
    """The emulated logs of ``members`` [(scenario, seed, duration)], in their order: those
    not built yet in this process are emulated side by side on every core
    (:func:`~yawtune.emulator.many.emulate_many`) and cached. ``on_log(k)`` after each of
    the k logs built (a cached one counts at once)."""
    try:
        from ..emulator.many import EmulationSpec, emulate_many
        from ..emulator.scenarios import SCENARIOS
    except ImportError as exc:
        raise YawtuneError(f"the emulator is not available ({exc}); give log files instead of {{suite}}",
                           param="suite") from None
    keys = [(sc, int(seed), None if duration is None else float(duration)) for sc, seed, duration in members]
    for sc, _seed, _duration in keys:
        if sc not in SCENARIOS:
            raise YawtuneError(f"unknown scenario {sc!r}: the emulator has {', '.join(SCENARIOS)}")
    missing = list(dict.fromkeys(k for k in keys if k not in _EMULATED))
    cached = len(keys) - len(missing)
    if on_log and cached:
        on_log(cached)
    built = emulate_many([EmulationSpec(*k) for k in missing],
                         on_log=None if on_log is None else (lambda k: on_log(cached + k)))
    _EMULATED.update(zip(missing, built, strict=True))
    return [_EMULATED[k] for k in keys]


def cores() -> int:
    """The cores this process may run on (:func:`yawtune.emulator.many.default_processes`,
    which shares a suite's logs out among them)."""
    from ..emulator.many import default_processes

    return default_processes()
