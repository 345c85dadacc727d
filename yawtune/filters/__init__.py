"""Heading filters behind one interface: ``run_filter(name, prepared, params)``.

Each returns a dict of per-sample (n,) arrays with at least ``yaw`` (deg, continuous)
and ``ready`` (bool); the thesis variants add ``mag_angle``, ``offset``, ``alpha``,
``trust``, ``passed`` and ``failed`` (see :func:`yawtune.filters.thesis.filter_steps`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import YawtuneError
from .params import FilterParams
from .thesis import VARIANTS, filter_steps


@dataclass(frozen=True)
class FilterInfo:
    name: str
    description: str
    uses_params: bool


FILTERS: dict[str, FilterInfo] = {
    "gyro": FilterInfo("gyro", "gyro integration only (the unfiltered yaw)", False),
    "concept1": FilterInfo("concept1", "Konzept I (§3.2): magnetic change unless it exceeds the gyro change", True),
    "reject": FilterInfo("reject", "detection without compensation (§2.8.2): a failed test ignores the "
                                   "magnetometer, the offset never changes", True),
    "thesis": FilterInfo("thesis", "Konzept II (§3.3, §4.2): plausibility test, exponential filter, offset", True),
    "dcm": FilterInfo("dcm", "Pololu MinIMU-9 AHRS (§2.8.1): DCM at 50 Hz, compass every 6th loop, no "
                             "disturbance rejection", False),
}
DEFAULT_FILTERS = ("gyro", "concept1", "reject", "thesis")


def check_filter_names(names) -> list[str]:
    names = list(names)
    for n in names:
        if n not in FILTERS:
            raise YawtuneError(f"unknown filter {n!r}: choose from {', '.join(FILTERS)}")
    return names


def run_filter(name: str, prepared, params: FilterParams) -> dict[str, np.ndarray]:
    """Run filter ``name`` over a :class:`yawtune.replay.PreparedLog`."""
    steps = prepared.steps(params.tilt)
    if name in VARIANTS:
        return filter_steps(steps, params, name)
    if name == "gyro":
        out = filter_steps(steps, params, "thesis")
        return {"yaw": out["yaw_gyro"], "ready": np.ones(len(steps), dtype=bool)}
    if name == "dcm":
        from .dcm import dcm_filter

        return dcm_filter(prepared, params)
    raise YawtuneError(f"unknown filter {name!r}: choose from {', '.join(FILTERS)}")
