"""Heading filters behind one interface: ``run_filter(name, prepared, params)``.

Each returns a dict of per-sample (n,) arrays with at least ``yaw`` (deg, continuous)
and ``ready`` (bool); the peers (:mod:`yawtune.filters.peers`) add the full orientation
body → NED as ``quat_w`` … ``quat_z``; the thesis variants add ``mag_angle``, ``offset``, ``alpha``,
``trust``, ``passed`` and ``failed`` (see :func:`yawtune.filters.thesis.filter_steps`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..errors import YawtuneError

if TYPE_CHECKING:  # the kernels (numba) load with the first filter run, not with the catalogue
    import numpy as np

    from .params import FilterParams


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
    "vqf": FilterInfo("vqf", "VQF 2.x (Laidig & Seel 2023), defaults, 9D", False),
    "fusion": FilterInfo("fusion", "x-io Fusion (imufusion) with acceleration and magnetic rejection", False),
    "madgwick": FilterInfo("madgwick", "Madgwick MARG filter (ahrs package)", False),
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


def _on_6d(prepared, out: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """On the 6D path (design §6.1) the kernel's heading is gimbal-free (the integral of the
    vertical rate), which is not the Euler yaw once the body rolls at a high pitch. The
    heading is composed with the 6D orientation (``quat_w`` … ``quat_z``, body → NED),
    ``yaw`` becomes that orientation's Euler yaw (unwrapped: comparable to a logged Euler
    truth), and the kernel's own heading is kept as ``heading_6d``."""
    if getattr(prepared, "sixd", None) is None:
        return out
    import numpy as np

    from ..geometry import yaw_of

    q = prepared.orientation(out["yaw"])
    out["heading_6d"] = out["yaw"]
    out["yaw"] = np.unwrap(yaw_of(q), period=360.0)
    out.update({k: np.ascontiguousarray(q[:, j]) for j, k in enumerate(("quat_w", "quat_x", "quat_y", "quat_z"))})
    return out


def run_filter(name: str, prepared, params: FilterParams, *, workspace=None) -> dict[str, np.ndarray]:
    """Run filter ``name`` over a :class:`yawtune.replay.PreparedLog`; a ``params`` set in
    seconds runs converted for the log's sample rate (:meth:`FilterParams.for_times`). A
    :class:`~yawtune.filters.thesis.Workspace` holds the thesis kernels' outputs (views,
    valid until its next use) for a caller that runs many; the other filters ignore it."""
    import numpy as np

    from .peers import PEERS, run_peer
    from .thesis import VARIANTS, filter_steps

    if name in PEERS:
        return run_peer(name, prepared)
    # where a set meets a log's sensor steps: a set in seconds becomes the log's samples set
    if params.timing != "samples":
        params = params.for_times(prepared.t, getattr(getattr(prepared, "log", None), "source", None))
    steps = prepared.steps(params.tilt)
    if name in VARIANTS:
        return _on_6d(prepared, filter_steps(steps, params, name, workspace=workspace))
    if name == "gyro":
        out = filter_steps(steps, params, "thesis", workspace=workspace)
        return _on_6d(prepared, {"yaw": out["yaw_gyro"], "ready": np.ones(len(steps), dtype=bool)})
    if name == "dcm":
        from .dcm import dcm_filter

        return dcm_filter(prepared, params)
    raise YawtuneError(f"unknown filter {name!r}: choose from {', '.join(FILTERS)}")
