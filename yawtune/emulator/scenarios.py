"""The catalogue: one scenario per experiment of the thesis (§5, plus Abb. 8 and 12/13).

Each :class:`Scenario` names its figure and section, what happens, its duration, the
firmware preset the thesis used (Tab. 4 for §5.2, Tab. 5 for §5.3, Tab. 6 for §5.4),
which yaw the vehicle's controller holds, and the numbers the thesis reports — so that a
report can set the emulated results beside them. Its ``build`` function lays out the
physical run (a :class:`Setup`) on the log's time grid: the vehicle, the true attitude,
the hand's or the pilot's motion, the throttle, the magnets and tools.

What the thesis does not say (where a magnet came from, how far a turn went) is an
assumption, drawn per seed around a plausible layout; what it does say (5 cm, 16–18 s,
≈240 s for 20 s, landing at 230 s …) is kept.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import YawtuneError
from . import builders as B
from .builders import FLIGHT_DRAG, FLIGHT_HEIGHT, Setup
from .fields import PLIERS, SMALL_MAGNET_MOMENT

#: The layout assumptions of the scenarios (value, unit, source), for the sidecar.
ASSUMPTIONS = {
    "magnet_moment": (SMALL_MAGNET_MOMENT, "A·m²", "assumption: N35 disc 5 mm × 2 mm (\"small commercial "
                                                  "permanent magnet\", §2.8.1/§5.2.3)"),
    "magnet_distance": (0.05, "m", "thesis §5.2.3/§5.2.5: ≈5 cm (±10 % per visit, assumption)"),
    "magnet_far": (1.5, "m", "assumption: where the magnet comes from and goes to"),
    "pliers": (PLIERS, "-", "assumption: 150 g steel pliers, 160 mm (demagnetising factors of an elongated "
                            "body); held broadside at 6 cm ± 15 %"),
    "flight_height": (FLIGHT_HEIGHT, "m", "assumption: indoor flight height"),
    "flight_drag": (FLIGHT_DRAG, "1/s", "assumption: linear drag of a small quadrocopter"),
    "flight_hops": ("0.5–2.5 m in 3–6 s, hold 0.5–4 s", "-", "assumption: gentle indoor flight, tilt ≤ ≈10°"),
    "hall_floor": ("10 dipoles, 0.1–0.3 m deep, 0.05–0.3 A·m²", "-",
                   "assumption: floor reinforcement of the flight hall (fixed layout)"),
    "hand_alignment_error": (0.2, "deg", "assumption: aligning by eye at 245 s (§5.4.2: magnetic angle 0.2°)"),
    "calibration_creep": (2.0, "deg", "assumption: the board turned 1.5–2.5° (uniform, either way) during the "
                                      "20 s bias measurement (static_strong_drift, §5.2.2: a 0.075–0.125 °/s bias "
                                      "error, so the drift is strong — several times Abb. 31's 5° — in every seed)"),
    "dcm_magnet_distance": (0.10, "m", "thesis §2.8.1: magnet placed at ≈10 cm (±10 % per seed, assumption)"),
    "screwdriver_distance": (0.03, "m", "assumption: steel screwdriver held broadside at 3 cm ± 15 % "
                                        "(the thesis gives no distance)"),
    "bench_field_step": ("15.5–18.5° at 180 ± 4 s", "-",
                         "assumption (quad_unfiltered_control, §5.3.1): something magnetised is put down beside "
                         "the tethered quadrocopter and stays; the thesis sees the magnetic angle rise faster "
                         "near 180 s and the test trip once, which with Tab. 5 (th_diff 1.5° per 0.1 s) and the "
                         "1 s mean filter needs a heading change of ≳15° within ≲1 s"),
}



@dataclass(frozen=True, eq=False)
class Scenario:
    name: str
    figure: str
    section: str
    description: str
    duration: float          # s, as in the thesis
    short_duration: float    # s, for the shipped logs/ (shows the experiment, smaller file)
    preset: str              # firmware thresholds (thesis table)
    vehicle: str
    control_yaw: str | None  # 'filtered', 'unfiltered' or None (no yaw control)
    thesis: dict
    build: Callable[[np.ndarray, np.random.Generator, float], Setup]

    def summary(self) -> dict:
        return {"name": self.name, "figure": self.figure, "section": self.section,
                "description": self.description, "duration": self.duration,
                "short_duration": self.short_duration, "preset": self.preset, "vehicle": self.vehicle,
                "control_yaw": self.control_yaw, "thesis": self.thesis}



# ---- the catalogue -----------------------------------------------------------------------
_BENCH = "test board on the desk (§4.3), Tab. 4 thresholds"

SCENARIOS: dict[str, Scenario] = {}


def _add(**kw) -> None:
    SCENARIOS[kw["name"]] = Scenario(**kw)


_add(name="gyro_drift", figure="Abb. 8", section="§2.4.2",
     description="test board at rest, no disturbance: the unfiltered (gyro-integrated) yaw drifts",
     duration=300.0, short_duration=30.0, preset="tab4", vehicle="test_board", control_yaw=None,
     thesis={"unfiltered_drift_deg_300s": 5.0, "note": "over 5° after 300 s, about 1°/min"},
     build=B.build_rest)
_add(name="motor_noise", figure="Abb. 12/13", section="§2.7.3",
     description="quadrocopter clamped on the bench, motors off, switched on at 40 s: the magnetometer "
                 "noise rises",
     duration=80.0, short_duration=60.0, preset="tab5", vehicle="quad_test", control_yaw=None,
     thesis={"noise_increase_percent": [20, 30], "note": "motors switched on at the red line of Abb. 12"},
     build=B.build_motor_noise)
_add(name="dcm_static", figure="Abb. 15", section="§2.8.1",
     description="the Pololu MinIMU-9 AHRS (DCM, replay with --filter dcm) on a board at rest, no magnetic "
                 "disturbance",
     duration=300.0, short_duration=20.0, preset="tab4", vehicle="test_board", control_yaw=None,
     thesis={"dcm_fluctuation_deg": 0.5, "note": "fluctuates by about 0.5°, no noticeable drift after 300 s"},
     build=B.build_rest)
_add(name="dcm_magnet", figure="Abb. 16", section="§2.8.1",
     description="the Pololu DCM at rest: a small magnet at ≈10 cm (15–35 s), then a steel screwdriver "
                 "(50–70 s); both intervals in truth_disturbed and the sidecar events",
     duration=90.0, short_duration=80.0, preset="tab4", vehicle="test_board", control_yaw=None,
     thesis={"magnet_distance_m": 0.10, "note": "considerable deviation: DCM cannot compensate hard/soft-iron "
                                                "disturbances (no number given)"},
     build=B.build_dcm_magnet)
_add(name="noise_mean_filter", figure="Abb. 30", section="§5.2.1",
     description="test board at rest: raw magnetic heading noise, and the mean filter of 1, 50, 100 samples "
                 "(replay with mean_size 1/50/100)",
     duration=60.0, short_duration=30.0, preset="tab4", vehicle="test_board", control_yaw=None,
     thesis={"mean_sizes": [1, 50, 100], "chosen_mean_size": 100,
             "note": "without the mean filter the noise is far above the gyro drift; 50 still shows outliers"},
     build=B.build_rest)
_add(name="static", figure="Abb. 31", section="§5.2.2",
     description="test board at rest after calibration, no disturbance",
     duration=300.0, short_duration=60.0, preset="tab4", vehicle="test_board", control_yaw=None,
     thesis={"unfiltered_drift_deg_300s": 5.0, "filtered_drift_deg_300s": 0.5},
     build=B.build_rest)
_add(name="static_strong_drift", figure="Abb. 32", section="§5.2.2",
     description="test board at rest, but it moved slightly during the gyro calibration: a wrong bias and a "
                 "strong unfiltered drift",
     duration=300.0, short_duration=30.0, preset="tab4", vehicle="test_board", control_yaw=None,
     thesis={"note": "strong gyro drift, probably a faulty calibration (vibration during the bias "
                     "measurement); not reproducible; no number given"},
     build=B.build_strong_drift)
_add(name="static_magnet", figure="Abb. 33", section="§5.2.3",
     description="test board at rest; a magnet is brought to 5 cm and taken away several times, and held at "
                 "5 cm from ≈240 s for 20 s",
     duration=300.0, short_duration=265.0, preset="tab4", vehicle="test_board", control_yaw=None,
     thesis={"filtered_drift_deg_300s": 0.9, "reduction_vs_unfiltered_deg": 4.2, "magnet_distance_m": 0.05,
             "magnet_held_s": [240, 260]},
     build=B.build_static_magnet)
_add(name="rotations", figure="Abb. 34", section="§5.2.4",
     description="test board turned several times about z by hand and brought back to the start orientation",
     duration=80.0, short_duration=80.0, preset="tab4", vehicle="test_board", control_yaw=None,
     thesis={"note": "the turns are not affected by the drift compensation"},
     build=B.build_rotations)
_add(name="rotations_magnet", figure="Abb. 35", section="§5.2.5",
     description="test board turned by hand while a magnet is moved around it at ≈5 cm; at ≈34 s the "
                 "magnetic angle moves against the turning direction",
     duration=60.0, short_duration=60.0, preset="tab4", vehicle="test_board", control_yaw=None,
     thesis={"mean_filter_delay_s": 1.0, "opposite_magnetic_change_s": 34.0,
             "note": "strong disturbances do not affect the orientation much"},
     build=B.build_rotations_magnet)
_add(name="quad_unfiltered_control", figure="Abb. 37", section="§5.3.1",
     description="tethered quadrocopter, motors on, DEBUG mode: the yaw control holds the unfiltered yaw, so "
                 "the vehicle turns with the gyro drift (the filter still runs)",
     duration=300.0, short_duration=60.0, preset="tab5", vehicle="quad_test", control_yaw="unfiltered",
     thesis={"vehicle_turn_deg_300s": 90.0, "detection_at_s": 180.0, "mag_minus_filtered_after_deg": [10, 15]},
     build=B.build_quad_unfiltered_control)
_add(name="quad_static", figure="Abb. 38", section="§5.3.2",
     description="tethered quadrocopter, motors on, the yaw control holds the filtered yaw; no disturbance",
     duration=300.0, short_duration=60.0, preset="tab5", vehicle="quad_test", control_yaw="filtered",
     thesis={"note": "orientation held over a long time; drift very small compared with the unfiltered yaw "
                     "(not measured)"},
     build=B.build_quad_static)
_add(name="quad_tools", figure="Abb. 39", section="§5.3.3",
     description="tethered quadrocopter, filtered control; pliers brought in 16–18 s, a magnet 21–23 s and "
                 "50–52 s",
     duration=80.0, short_duration=60.0, preset="tab5", vehicle="quad_test", control_yaw="filtered",
     thesis={"pliers_s": [16, 18], "magnet_s": [[21, 23], [50, 52]],
             "note": "disturbances detected and compensated; small drift compared with the unfiltered yaw"},
     build=B.build_quad_tools)
_add(name="quad_external_turns", figure="Abb. 40", section="§5.3.4",
     description="tethered quadrocopter, filtered control; turned (and tilted up to ±25°) by hand several "
                 "times, the control turns it back",
     duration=120.0, short_duration=60.0, preset="tab5", vehicle="quad_test", control_yaw="filtered",
     thesis={"note": "the filter does not disturb the attitude control when the vehicle is turned from "
                     "outside"},
     build=B.build_quad_external_turns)
_add(name="quad_calibration", figure="Abb. 41/42", section="§5.3.5",
     description="quadrocopter, motors off, turned in various directions by hand; the firmware uses the old "
                 "calibration of §5.2 (Abb. 41); the current one is in the sidecar for a replay (Abb. 42)",
     duration=90.0, short_duration=60.0, preset="tab5", vehicle="quad_test", control_yaw=None,
     thesis={"max_deviation_current_deg": 20.0, "max_deviation_old_deg_over": 50.0,
             "note": "deviation of the magnetic angle from the unfiltered yaw"},
     build=B.build_quad_calibration)
_add(name="flight_static", figure="Abb. 44", section="§5.4.1",
     description="flight quadrocopter on the floor of the hall, motors off, at rest",
     duration=300.0, short_duration=30.0, preset="tab6", vehicle="flight_quad", control_yaw=None,
     thesis={"unfiltered_drift_deg_300s": 1.1},
     build=B.build_flight_static)
_add(name="flight", figure="Abb. 45/46", section="§5.4.2",
     description="free flight in the hall with roll/pitch set points only (yaw held by the filtered "
                 "control), landing at 230 s, aligned to the start orientation at 245 s, then standing",
     duration=300.0, short_duration=250.0, preset="tab6", vehicle="flight_quad", control_yaw="filtered",
     thesis={"landing_s": 230.0, "checkpoint_s": 245.0, "checkpoint_heading_deg": 0.0,
             "filtered_error_deg": 2.5, "unfiltered_error_deg": 2.0, "mag_angle_error_deg": 0.2,
             "mag_angle_drift_after_landing_deg": 0.6},
     build=B.build_flight)


def list_scenarios() -> list[Scenario]:
    """The scenarios in catalogue order."""
    return list(SCENARIOS.values())


def get_scenario(name: str) -> Scenario:
    try:
        return SCENARIOS[name]
    except KeyError:
        raise YawtuneError(f"unknown scenario {name!r}: choose one of {', '.join(SCENARIOS)} "
                           "(see `yawtune scenarios`)") from None
